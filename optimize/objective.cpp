#include "optimize/objective.h"

#include <fmt/format.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <thread>

#include "optimize/peak_model.h"
#include "sim/response.h"
#include "sim/state.h"

namespace pdamp::opt {

std::vector<PeakPoint> peak_points(const std::vector<FrequencyResult>& samples, size_t replicates) {
  std::vector<PeakPoint> pts;
  for (const FrequencyResult& s : samples)
    if (replicates == 0 || s.replicates.size() == replicates)
      pts.push_back({s.frequency, s.sigma_x, s.sigma_x_stderr});
  return pts;
}

namespace {

int argmax(const std::vector<FrequencyResult>& s) {
  int best = 0;
  for (int i = 1; i < static_cast<int>(s.size()); ++i)
    if (s[i].sigma_x > s[best].sigma_x) best = i;
  return best;
}

// A bed (PeakSpec::bed_particles): warm starts, flanks at a guard's precision, the vertex.
bool is_bed(const Design& d, const PeakSpec& ps) {
  return d.particles.count >= ps.bed_particles;
}

// A large bed (PeakSpec::window_particles): its vertex from rest over the whole window, screened
// from rest, its vertex placed from a step either side (PeakSpec::vertex_screen).
bool is_large_bed(const Design& d, const PeakSpec& ps) {
  return ps.window_particles > 0 && d.particles.count >= ps.window_particles;
}

// A bed whose last sample is at the vertex, where R is read (PeakSpec::vertex_replicates).
bool reads_vertex(const Design& d, const PeakSpec& ps) {
  return ps.vertex_replicates > 0 && is_bed(d, ps);
}

// The sample at frequency x (within the cache's rounding), or -1.
int sample_at(const std::vector<FrequencyResult>& s, double x, double eps) {
  for (int k = 0; k < static_cast<int>(s.size()); ++k)
    if (std::fabs(s[k].frequency - x) <= eps) return k;
  return -1;
}

// The sample at a bed's vertex (the largest one should it be missing).
int vertex_index(const Evaluation& e) {
  for (int k = 0; k < static_cast<int>(e.samples.size()); ++k)
    if (e.samples[k].frequency == e.vertex) return k;
  return argmax(e.samples);
}

// Whether the samples (ascending in frequency) show one peak: no other local maximum stands
// above the valley between it and the global maximum by more than z combined standard errors.
bool single_peaked(const std::vector<FrequencyResult>& s, double z) {
  const int n = static_cast<int>(s.size());
  if (n < 3) return true;
  const int g = argmax(s);
  for (int m = 0; m < n; ++m) {
    if (m == g) continue;
    const bool up_left = m == 0 || s[m].sigma_x > s[m - 1].sigma_x;
    const bool up_right = m == n - 1 || s[m].sigma_x > s[m + 1].sigma_x;
    if (!up_left || !up_right) continue;
    double valley = s[m].sigma_x, valley_se = s[m].sigma_x_stderr;
    for (int k = std::min(m, g) + 1; k < std::max(m, g); ++k)
      if (s[k].sigma_x < valley) valley = s[k].sigma_x, valley_se = s[k].sigma_x_stderr;
    const double se = std::hypot(s[m].sigma_x_stderr, valley_se);
    if (s[m].sigma_x - valley > z * se && s[m].sigma_x - valley > 0.02 * s[g].sigma_x) return false;
  }
  return true;
}

// simulation.orbit_damping_ratio's largest (sim/design.cpp): a response barely above the rigid
// body's far from resonance has an equivalent damping ratio without bound.
constexpr double kMaxOrbitDamping = 10;

// Where the parabola through three samples (ascending, the middle one the largest) peaks; not
// finite when they are collinear.
double vertex_of(const FrequencyResult& L, const FrequencyResult& C, const FrequencyResult& R) {
  const double wl = C.frequency - L.frequency, wr = R.frequency - C.frequency;
  const double a = wl * (C.sigma_x - R.sigma_x), b = wr * (C.sigma_x - L.sigma_x);
  return C.frequency - 0.5 * (wl * a - wr * b) / (a + b);
}

// That vertex for a refinement step, kept at least 20 % of its side away from either end.
double parabolic_vertex(const FrequencyResult& L, const FrequencyResult& C, const FrequencyResult& R) {
  const double wl = C.frequency - L.frequency, wr = R.frequency - C.frequency;
  double v = vertex_of(L, C, R);
  if (!std::isfinite(v) || v <= L.frequency || v >= R.frequency)
    v = wl > wr ? C.frequency - 0.5 * wl : C.frequency + 0.5 * wr;
  if (v < C.frequency) return std::clamp(v, L.frequency + 0.2 * wl, C.frequency - 0.2 * wl);
  return std::clamp(v, C.frequency + 0.2 * wr, R.frequency - 0.2 * wr);
}

// The vertex for a bed's last sample: anywhere from 20 % of a side inside the ends, but at least
// 5 % of a side from the middle one, so that it is a frequency of its own (fresh runs, not the
// middle one's) where the curvature costs under 0.1 % (baseline-16).
double bed_vertex_at(const FrequencyResult& L, const FrequencyResult& C, const FrequencyResult& R) {
  const double wl = C.frequency - L.frequency, wr = R.frequency - C.frequency;
  double v = vertex_of(L, C, R);
  if (!std::isfinite(v)) v = C.frequency;
  v = std::clamp(v, L.frequency + 0.2 * wl, R.frequency - 0.2 * wr);
  if (v < C.frequency) return std::min(v, C.frequency - 0.05 * wl);
  return std::max(v, C.frequency + 0.05 * wr);
}

}  // namespace

void pool(FrequencyResult& into, const FrequencyResult& more) {
  const double n1 = static_cast<double>(into.replicates.size()),
               n2 = static_cast<double>(more.replicates.size());
  if (n2 == 0) return;
  into.eme = (into.eme * n1 + more.eme * n2) / (n1 + n2);
  into.impacts += more.impacts;
  into.energy_balance_error = std::max(into.energy_balance_error, more.energy_balance_error);
  into.max_overlap = std::max(into.max_overlap, more.max_overlap);
  into.unsettled += more.unsettled;
  for (const RunResult& r : more.replicates) into.replicates.push_back(r);
  set_sigma_from_replicates(into);
}

double seed_spread(const std::vector<FrequencyResult>& samples) {
  double ss = 0;
  int dof = 0;
  for (const FrequencyResult& s : samples) {
    const int n = static_cast<int>(s.replicates.size());
    if (n < 2 || !(s.sigma_x > 0)) continue;
    for (const RunResult& r : s.replicates) ss += (r.sigma_x / s.sigma_x - 1) * (r.sigma_x / s.sigma_x - 1);
    dof += n - 1;
  }
  return dof > 0 ? std::sqrt(ss / dof) : 0.0;
}

double seed_se(const FrequencyResult& s, double spread) {
  const double n = static_cast<double>(std::max<size_t>(1, s.replicates.size()));
  return std::max(s.sigma_x_stderr, spread * s.sigma_x / std::sqrt(n));
}

Objective::Objective(Design base, ObjectiveOptions opt) : base_(std::move(base)), opt_(std::move(opt)) {
  if (opt_.runner) {
    runner_ = opt_.runner;
  } else {
    own_runner_ = local_runner(opt_.threads);
    runner_ = own_runner_.get();
  }
}

DesignPoint Objective::rounded(DesignPoint p) const {
  const double res = opt_.resolution;
  if (res > 0) p.length = std::round(p.length / res) * res;
  if (p.amplitude <= 0) p.amplitude = base_.excitation.amplitude;
  return p;
}

Design Objective::design_at(const DesignPoint& p) const {
  Design d = base_;
  d.container.length = p.length;
  if (d.container.shape == ContainerShape::cylinder) d.container.width = p.length;
  d.particles.count = p.count;
  d.particles.diameter = p.diameter;
  d.particles.density = p.density;
  d.excitation.amplitude = p.amplitude > 0 ? p.amplitude : base_.excitation.amplitude;
  if (!placeable(p))
    throw DesignError(fmt::format("{}: design point dx = {:.6g} m, N = {}, d = {:.6g} m cannot be placed",
                                  base_.source, p.length, p.count, p.diameter));
  return d;
}

bool Objective::placeable(const DesignPoint& p) const {
  if (!(p.count >= 1) || !(p.diameter > 0) || !(p.density > 0)) return false;
  Design d = base_;
  d.container.length = p.length;
  if (d.container.shape == ContainerShape::cylinder) d.container.width = p.length;
  d.particles.count = p.count;
  d.particles.diameter = p.diameter;
  const ContainerSpec& c = d.container;
  return p.diameter < c.length && p.diameter < c.width && p.diameter < c.height && filling_ratio(d) <= 0.5 &&
         lattice_capacity(c.shape, c.length, c.width, c.height, 0.5 * p.diameter) >= p.count;
}

const Evaluation* Objective::find(const DesignPoint& p) const {
  auto it = cache_.find(rounded(p));
  return it == cache_.end() ? nullptr : it->second.get();
}

Design guard_design(const Design& d) {
  Design g = d;
  g.simulation.target_stderr = kGuardStderr;
  g.simulation.min_batches = kGuardBatches;
  return g;
}

Design screen_design(const Design& d, const PeakSpec& ps) {
  Design g = guard_design(d);
  if (is_bed(d, ps) && ps.screen_steps_per_contact > 0 && d.simulation.time_step == 0)
    g.simulation.steps_per_contact = std::min(resolved_steps_per_contact(d), ps.screen_steps_per_contact);
  return g;
}

namespace {

// The design a warm start at damping ratio z runs: on the equivalent orbit, with the shorter
// transient and the same window.
Design warm_design(const Design& d, double z, double warm_transient) {
  Design w = d;
  w.simulation.start = Start::orbit;
  w.simulation.orbit_damping_ratio = z;
  w.simulation.periods -= d.simulation.transient_periods - warm_transient;
  w.simulation.transient_periods = warm_transient;
  return w;
}

}  // namespace

void Objective::simulate(const DesignPoint& p, const Design& d, const std::vector<Job>& jobs) {
  std::vector<RunTask> tasks;
  std::vector<int> job_of;
  const Design dg = screen_design(d, opt_.peak);
  Design whole = d;  // a large bed's vertex: the design's window, no early stop
  whole.simulation.target_stderr = 0;
  std::vector<Design> warm;  // one per warm job, before any pointer into it is taken
  std::vector<const Design*> design_of(jobs.size());
  warm.reserve(jobs.size());
  for (size_t j = 0; j < jobs.size(); ++j) {
    const bool coarse = jobs[j].guard || coarse_.count({p, jobs[j].frequency});
    design_of[j] = coarse ? &dg : &d;
    if (!jobs[j].guard && whole_window_.count({p, jobs[j].frequency})) {
      design_of[j] = &whole;  // from rest, whatever a top-up asks
      continue;
    }
    const auto& zetas = jobs[j].guard ? guard_zeta_ : warm_zeta_;
    if (auto z = zetas.find({p, jobs[j].frequency}); z != zetas.end()) {
      warm.push_back(warm_design(coarse ? dg : d, z->second, opt_.peak.warm_transient));
      design_of[j] = &warm.back();
    }
  }
  for (size_t j = 0; j < jobs.size(); ++j) {
    const Design& dj = *design_of[j];
    compile_model(dj, jobs[j].frequency);  // a design error before any work
    for (int r = jobs[j].first; r < jobs[j].first + jobs[j].count; ++r) {
      tasks.push_back({&dj, jobs[j].frequency, r});
      job_of.push_back(static_cast<int>(j));
    }
  }
  const int n = static_cast<int>(tasks.size());
  if (n == 0) return;
  std::vector<RunResult> results = runner_->run(tasks, opt_.stop);
  runs_ += n;
  // Pool in replicate order, so the numbers do not depend on the thread count.
  for (size_t j = 0, t = 0; j < jobs.size(); ++j) {
    std::vector<RunResult> reps;
    for (; t < static_cast<size_t>(n) && job_of[t] == static_cast<int>(j); ++t)
      reps.push_back(std::move(results[t]));
    if (reps.empty()) continue;
    const FrequencyResult more = frequency_result(*design_of[j], jobs[j].frequency, std::move(reps));
    FrequencyResult& into = (jobs[j].guard ? guard_cache_ : freq_cache_)[{p, jobs[j].frequency}];
    if (into.replicates.empty())
      into = more;
    else
      pool(into, more);
  }
}

bool Objective::warm_zeta_possible(const Design& d) const {
  const SimulationSpec& s = d.simulation;
  return opt_.peak.warm_transient > 0 && s.start == Start::rest &&
         opt_.peak.warm_transient < s.transient_periods && is_bed(d, opt_.peak) && !d.structure.fixed &&
         !is_large_bed(d, opt_.peak);
}

double Objective::warm_zeta(const Evaluation& e, const Design& d, double x) const {
  if (!warm_zeta_possible(d)) return 0;
  std::vector<std::pair<double, double>> z;  // (frequency, equivalent damping ratio), ascending
  for (const auto* set : {&e.samples, &e.guards})
    for (const FrequencyResult& r : *set) {
      const double zr = equivalent_damping_ratio(r.frequency, d.structure.natural_frequency,
                                                 d.excitation.amplitude, r.sigma_x);
      if (zr > 0) z.emplace_back(r.frequency, zr);
    }
  if (z.empty()) return 0;
  std::sort(z.begin(), z.end());
  double zeta;
  if (x <= z.front().first) {
    zeta = z.front().second;
  } else if (x >= z.back().first) {
    zeta = z.back().second;
  } else {
    size_t i = 1;
    while (z[i].first < x) ++i;
    const double w = (x - z[i - 1].first) / (z[i].first - z[i - 1].first);
    zeta = (1 - w) * z[i - 1].second + w * z[i].second;
  }
  return std::min(kMaxOrbitDamping, zeta);
}

void Objective::refresh(Evaluation& e) const {
  for (FrequencyResult& s : e.samples) s = freq_cache_.at({e.point, s.frequency});
}

namespace {

// The frequencies of f, clamped to [lo, hi], that neither `have` nor an earlier one of f holds.
std::vector<double> new_frequencies(const std::vector<double>& f, const std::vector<FrequencyResult>& have,
                                    double lo, double hi) {
  const double eps = 1e-9 * hi;
  std::vector<double> out;
  for (double x : f) {
    x = std::clamp(x, lo, hi);
    bool seen = sample_at(have, x, eps) >= 0;
    for (double y : out) seen |= std::fabs(y - x) <= eps;
    if (!seen) out.push_back(x);
  }
  return out;
}

}  // namespace

void Objective::sample(Evaluation& e, const Design& d, std::vector<double> f,
                       const std::vector<double>& guards, bool warm, int replicates) {
  const double lo = d.excitation.band_lo, hi = d.excitation.band_hi;
  const int reps = d.simulation.replicates;
  const int screen = replicates > 0         ? replicates
                     : opt_.peak.screen > 0 ? std::min(opt_.peak.screen, reps)
                                            : reps;
  std::vector<Job> jobs;
  const std::vector<double> fresh = new_frequencies(f, e.samples, lo, hi);
  // A large bed's samples only place its vertex, where R is read: screening runs (coarse_). The
  // vertex itself is whole_window_'s; settle() runs them again in full if no vertex is read.
  const bool placing =
      opt_.peak.method == PeakMethod::bracket && is_large_bed(d, opt_.peak) && reads_vertex(d, opt_.peak);
  for (double x : fresh) {
    if (placing && !freq_cache_.count({e.point, x}) && !whole_window_.count({e.point, x}))
      coarse_.insert({e.point, x});
    if (warm && !warm_zeta_.count({e.point, x}) && !freq_cache_.count({e.point, x}))
      if (const double z = warm_zeta(e, d, x); z > 0) warm_zeta_[{e.point, x}] = z;
    auto it = freq_cache_.find({e.point, x});
    const int got = it == freq_cache_.end() ? 0 : static_cast<int>(it->second.replicates.size());
    if (got < screen)
      jobs.push_back({x, got, screen - got});
    else
      ++hits_;
  }
  // Samples it already has come up to `screen` seeds under their own keys, in the same round.
  bool topped = false;
  for (const FrequencyResult& s : e.samples) {
    bool asked = false;
    for (double x : f) asked |= std::fabs(s.frequency - std::clamp(x, lo, hi)) <= 1e-9 * hi;
    if (const int got = static_cast<int>(s.replicates.size()); asked && got < screen) {
      jobs.push_back({s.frequency, got, screen - got});
      topped = true;
    }
  }
  const std::vector<double> fresh_guards = new_frequencies(guards, e.guards, lo, hi);
  for (double x : fresh_guards) {
    if (guard_cache_.count({e.point, x})) {
      ++hits_;
      continue;
    }
    if (warm && !guard_zeta_.count({e.point, x}))
      if (const double z = warm_zeta(e, d, x); z > 0) guard_zeta_[{e.point, x}] = z;
    jobs.push_back({x, 0, 1, true});
  }
  if (fresh.empty() && fresh_guards.empty() && !topped) return;
  const int before = runs_;
  simulate(e.point, d, jobs);
  e.runs += runs_ - before;
  if (topped) refresh(e);
  const auto ascending = [](const FrequencyResult& a, const FrequencyResult& b) {
    return a.frequency < b.frequency;
  };
  for (double x : fresh) e.samples.push_back(freq_cache_.at({e.point, x}));
  std::sort(e.samples.begin(), e.samples.end(), ascending);
  for (double x : fresh_guards) e.guards.push_back(guard_cache_.at({e.point, x}));
  std::sort(e.guards.begin(), e.guards.end(), ascending);
}

void Objective::settle(Evaluation& e, const Design& d) {
  const int reps = d.simulation.replicates;
  const double z = 2 * std::max(1.0, opt_.peak.flat);
  if (e.vertex > 0) {  // R is read at the vertex: it alone gets the design's replicates
    const FrequencyResult& s = e.samples[vertex_index(e)];
    const int got = static_cast<int>(s.replicates.size());
    if (got < reps) {
      const int before = runs_;
      simulate(e.point, d, {{s.frequency, got, reps - got}});
      e.runs += runs_ - before;
      refresh(e);
    }
    return;
  }
  // No vertex was read (the top at the band's edge, or the grid): R is the largest sample, so a
  // flank that was run only to place the vertex (a screening run, coarse_) is run again in full
  // under its own key before it can be picked.
  std::vector<Job> redo;
  for (const FrequencyResult& s : e.samples)
    if (coarse_.erase({e.point, s.frequency})) {
      redo.push_back({s.frequency, 0, static_cast<int>(s.replicates.size())});
      freq_cache_.erase({e.point, s.frequency});
    }
  if (!redo.empty()) {
    const int before = runs_;
    simulate(e.point, d, redo);
    e.runs += runs_ - before;
    refresh(e);
  }
  for (;;) {
    // The best fully replicated sample; every screened one that could beat it within the noise
    // (the seeds' spread included: seed_se) gets the rest of the replicates.
    const double spread = seed_spread(e.samples);
    double top = -1, top_se = 0;
    for (const FrequencyResult& s : e.samples)
      if (static_cast<int>(s.replicates.size()) >= reps && s.sigma_x > top)
        top = s.sigma_x, top_se = seed_se(s, spread);
    if (top < 0) {
      const int i = argmax(e.samples);
      top = e.samples[i].sigma_x;
      top_se = seed_se(e.samples[i], spread);
    }
    std::vector<Job> jobs;
    for (const FrequencyResult& s : e.samples) {
      const int got = static_cast<int>(s.replicates.size());
      if (got < reps && s.sigma_x >= top - z * std::hypot(seed_se(s, spread), top_se))
        jobs.push_back({s.frequency, got, reps - got});
    }
    if (jobs.empty()) return;
    const int before = runs_;
    simulate(e.point, d, jobs);
    e.runs += runs_ - before;
    refresh(e);
  }
}

void Objective::finish(Evaluation& e) const {
  // R: the largest sample among those with the most replicates the point has (after settle(),
  // every sample that could be the maximum has them).
  // A bed's: the vertex sample (not the fit either: it would take the vertex alone).
  size_t most = 0;
  for (const FrequencyResult& s : e.samples) most = std::max(most, s.replicates.size());
  int i = -1;
  if (e.vertex > 0)
    i = vertex_index(e);
  else
    for (int k = 0; k < static_cast<int>(e.samples.size()); ++k)
      if (e.samples[k].replicates.size() == most && (i < 0 || e.samples[k].sigma_x > e.samples[i].sigma_x))
        i = k;
  const FrequencyResult& s = e.samples[i];
  e.ratio = s.sigma_x / e.sigma_x0_max;
  e.ratio_stderr = s.sigma_x_stderr / e.sigma_x0_max;
  e.peak_frequency = s.frequency;
  e.replicates = static_cast<int>(s.replicates.size());
  e.peak_fitted = false;
  if (opt_.peak.estimate == PeakEstimate::fit && e.vertex <= 0) {
    const PeakFit fit =
        fit_peak(peak_points(e.samples, most), opt_.peak.step * base_.structure.natural_frequency);
    if (fit.used) {
      e.ratio = fit.value / e.sigma_x0_max;
      e.ratio_stderr = fit.se / e.sigma_x0_max;
      e.peak_frequency = fit.frequency;
      e.peak_fitted = true;
    }
  }
  const double lo = base_.excitation.band_lo, hi = base_.excitation.band_hi;
  e.peak_at_band_edge = std::fabs(s.frequency - lo) <= 1e-9 * hi || std::fabs(s.frequency - hi) <= 1e-9 * hi;
}

const Evaluation& Objective::evaluate(const DesignPoint& p0, double hint) {
  const DesignPoint p = rounded(p0);
  if (auto it = cache_.find(p); it != cache_.end()) {
    ++hits_;
    return *it->second;
  }
  const auto t0 = std::chrono::steady_clock::now();
  auto ev = std::make_unique<Evaluation>();
  Evaluation& e = *ev;
  e.point = p;
  const Design d = design_at(p);
  const double fn = d.structure.natural_frequency, lo = d.excitation.band_lo, hi = d.excitation.band_hi;
  const BandPeak bare = sigma_x0_band_max(lo, hi, fn, d.structure.damping_ratio, d.excitation.amplitude);
  e.sigma_x0_max = bare.sigma;
  const PeakSpec& ps = opt_.peak;
  const double h = ps.step * fn, eps = 1e-9 * hi;
  const double z = 2 * std::max(1.0, ps.flat);
  const double fc = std::clamp(hint > 0 ? hint : bare.frequency, lo, hi);
  const int budget = std::max(1, ps.max_points);
  const bool bed_vertex = ps.method == PeakMethod::bracket && reads_vertex(d, ps);
  if (ps.method == PeakMethod::model) {
    model_search(e, d, fc);
    return keep(std::move(ev), t0);
  }

  // 1. Three frequencies around the hint, and the guards around it in the same round (step 3
  //    uses them when the bracket keeps the top at the hint, as it usually does).
  const bool guarded = ps.guard > 0 && budget >= 3;
  const double g = ps.guard * fn;
  if (budget >= 3) {
    std::vector<double> first_guards;  // those beyond the three (a hint near the band's edge clamps)
    for (double x : {fc - g, fc + g}) {
      x = std::clamp(x, lo, hi);
      if (guarded && (x < std::clamp(fc - h, lo, hi) - eps || x > std::clamp(fc + h, lo, hi) + eps))
        first_guards.push_back(x);
    }
    if (warm_zeta_possible(d)) {
      // The hint alone from rest; the flanks and the guards a round later, warm on its
      // equivalent orbit (from rest beside it, the two guards would be most of a bed's wall time). With
      // the vertex on, where R is read, they only place it: a guard's precision will do
      // (a 2.5 % error on a flank moves baseline-16's vertex by about 0.003 Hz, 0.07 % in R).
      // A flank clamped onto the hint (a hint at the band's edge) is the hint, run in full; a
      // frequency already run in full stays so (its top-ups must pool with the same runs).
      if (bed_vertex)
        for (double x : {fc - h, fc + h}) {
          x = std::clamp(x, lo, hi);
          if (std::fabs(x - fc) > eps && !freq_cache_.count({p, x})) coarse_.insert({p, x});
        }
      sample(e, d, {fc});
      sample(e, d, {fc - h, fc + h}, first_guards);
    } else {
      sample(e, d, {fc - h, fc, fc + h}, first_guards);
    }
  } else {
    sample(e, d, {fc});
  }

  // 2. Bracket: while the largest sample is at an end of the samples (and not at the band's
  //    edge), step outward, doubling the step. The bracket is not bounded by max_points (an
  //    unbracketed maximum would bias R low); the doubling reaches the band's edge in a few
  //    steps. After a wide bracket, two refinements. Where the largest is the edge sample with
  //    its neighbour more than a first step in, the doubling may have leapt over a top just
  //    inside the edge (a top of fig9-200's shape 0.2 Hz inside it would be read at the edge, 9 %
  //    low): that gap is halved until it is within the step; a curve that keeps rising to the
  //    edge costs a few samples, one that turns is bracketed.
  double reach = h;
  bool extended = false;
  for (int steps = 0; steps < 16 && budget >= 3; ++steps) {
    const int i = argmax(e.samples), n = static_cast<int>(e.samples.size());
    const bool at_lo = i == 0 && e.samples.front().frequency <= lo + eps;
    const bool at_hi = i == n - 1 && e.samples.back().frequency >= hi - eps;
    const double edge = e.samples[i].frequency,
                 inner = n >= 2 ? e.samples[at_lo ? 1 : n - 2].frequency : edge;
    if (i == 0 && !at_lo) {
      reach *= 2;
      sample(e, d, {e.samples.front().frequency - reach});
    } else if (i == n - 1 && !at_hi) {
      reach *= 2;
      sample(e, d, {e.samples.back().frequency + reach});
    } else if ((at_lo || at_hi) && std::fabs(inner - edge) > h * (1 + 1e-9)) {
      sample(e, d, {0.5 * (edge + inner)});
    } else {
      break;
    }
    extended = true;
  }

  // 3. Guards beyond the bracket: a plateau flanked by humps looks single-peaked from inside.
  //    A guard run that could be above the top (its error at least kGuardStderr) is measured
  //    again as a sample, and the sample decides.
  bool guard_higher = false;
  std::vector<double> at, again;
  std::vector<FrequencyResult> clear;  // guard runs clearly below the top
  if (guarded) {
    const FrequencyResult top = e.samples[argmax(e.samples)];
    for (double x : {top.frequency - g, top.frequency + g}) {
      x = std::clamp(x, lo, hi);
      if (x < e.samples.front().frequency - eps || x > e.samples.back().frequency + eps) at.push_back(x);
    }
    sample(e, d, {}, at);
    for (const FrequencyResult& r : e.guards) {
      bool wanted = false;
      for (double x : at) wanted |= std::fabs(r.frequency - x) <= eps;
      if (!wanted) continue;
      const double se = std::hypot(std::max(r.sigma_x_stderr, kGuardStderr * r.sigma_x), top.sigma_x_stderr);
      if (r.sigma_x + z * se >= top.sigma_x) {
        again.push_back(r.frequency);
      } else {
        clear.push_back(r);  // into the peak test with the error a guard run is good for
        clear.back().sigma_x_stderr = std::max(r.sigma_x_stderr, kGuardStderr * r.sigma_x);
      }
    }
    sample(e, d, again);
    for (const FrequencyResult& r : e.samples)
      guard_higher |= r.sigma_x > top.sigma_x + z * std::hypot(r.sigma_x_stderr, top.sigma_x_stderr);
  }
  std::vector<FrequencyResult> seen = e.samples;  // with the clear guards, for the peak test
  seen.insert(seen.end(), clear.begin(), clear.end());
  std::sort(seen.begin(), seen.end(),
            [](const FrequencyResult& a, const FrequencyResult& b) { return a.frequency < b.frequency; });

  // 4. Not single-peaked: a coarse grid over the band, then refine around its maximum. The
  //    refinement's share counts each guard as a sample (once, also where it was measured again
  //    as one), and the guards do not take from it.
  const int counted = static_cast<int>(e.samples.size() - again.size() + at.size());
  int refinements = std::max(budget, counted + (extended ? 2 : 0)) - counted;
  if (guard_higher || !single_peaked(seen, z)) {
    e.grid_fallback = true;
    std::vector<double> grid(ps.grid);
    for (int k = 0; k < ps.grid; ++k) grid[k] = lo + (hi - lo) * k / (ps.grid - 1);
    sample(e, d, grid, {}, false);
    refinements = std::max(2, budget / 2);
  }
  if (guarded) refinements += 2;
  const int limit = static_cast<int>(e.samples.size()) + refinements;

  // 5. Refine inside the bracket until it is narrow or the top is flat within the noise. A bed
  //    ends it at the vertex through the top three once they are within the first step's
  //    spacing, measured with fresh seeds (PeakSpec::vertex_replicates).
  // Whether the top three around sample i are within the first step's spacing.
  const auto top_three_close = [&](int i) {
    return e.samples[i + 1].frequency - e.samples[i - 1].frequency <= 2 * h * (1 + 1e-9);
  };
  const bool whole_window = is_large_bed(d, ps);
  // Whether the flanks are near enough the top for the parabola (PeakSpec::vertex_flank). Only
  // where a refinement halves the spacing (refine 2): one parabolic point at a time keeps the
  // far flank in the top three, and would spend the budget without bringing it closer.
  const bool two_at_once = ps.refine >= 2;
  const auto near_top = [&](const FrequencyResult& L, const FrequencyResult& C, const FrequencyResult& R) {
    return !whole_window || !two_at_once || std::min(L.sigma_x, R.sigma_x) >= ps.vertex_flank * C.sigma_x;
  };
  // A large bed's vertex: the parabola through the top sample and the samples a first step either
  // side, each brought to vertex_screen seeds (sample() tops up the ones it has). While a neighbour comes out
  // above the centre, the centre moves to it (three times at most: a flat top does not walk far); while a
  // neighbour is below vertex_flank of the centre, the spacing halves (a sharp peak: the parabola holds only
  // near its top), down to an eighth of the step or the resolution. Where the three leave the band, the top
  // three as found.
  const auto placed_vertex = [&](int i) {
    const int n = ps.vertex_screen;
    double c = e.samples[i].frequency, w = h;
    for (int moves = 0;;) {
      if (c - w < lo - eps || c + w > hi + eps) {  // the centre's neighbours, kept inside the samples
        const int k = std::clamp(sample_at(e.samples, c, eps), 1, static_cast<int>(e.samples.size()) - 2);
        return bed_vertex_at(e.samples[k - 1], e.samples[k], e.samples[k + 1]);
      }
      sample(e, d, {c - w, c, c + w}, {}, true, n);
      const FrequencyResult &L = e.samples[sample_at(e.samples, c - w, eps)],
                            &C = e.samples[sample_at(e.samples, c, eps)],
                            &R = e.samples[sample_at(e.samples, c + w, eps)];
      if (moves < 3 && std::max(L.sigma_x, R.sigma_x) > C.sigma_x) {
        c = L.sigma_x > R.sigma_x ? L.frequency : R.frequency;
        ++moves;
        continue;
      }
      const double narrowest = std::max(h / 8, ps.resolution * fn) * (1 + 1e-9);
      if (std::min(L.sigma_x, R.sigma_x) < ps.vertex_flank * C.sigma_x && w / 2 >= narrowest) {
        w /= 2;
        continue;
      }
      return bed_vertex_at(L, C, R);
    }
  };
  const auto read_at_vertex = [&](int i) {
    const double v = whole_window && ps.vertex_screen > 1
                         ? placed_vertex(i)
                         : bed_vertex_at(e.samples[i - 1], e.samples[i], e.samples[i + 1]);
    if (whole_window) whole_window_.insert({p, v});
    sample(e, d, {v}, {}, !whole_window, ps.vertex_replicates);
    e.vertex = v;
  };
  // A few balls' refinement is not cut by the budget while its top is sharp (PeakSpec::sharp_points):
  // by the samples, a neighbour below the top beyond z of their errors; and by the equivalent
  // linear structure (damping ratio zeta / R, the warm starts' model), whose top midway across the
  // wider side would lose more than kSharpLoss. The second keeps a chaotic top's scatter from
  // being chased (a run's batch error understates its spread over seeds): a broad top (zeta 0.05
  // and R 0.46 lose 0.4 % at 0.23 Hz spacing) is not sharp whatever its samples read.
  const int cap = limit + ps.sharp_budget(d.particles.count);
  const auto sharp_top = [&](const FrequencyResult& L, const FrequencyResult& C, const FrequencyResult& R,
                             double se) {
    if (C.sigma_x - std::min(L.sigma_x, R.sigma_x) <= z * se) return false;
    const double half_width = d.structure.damping_ratio / std::max(C.sigma_x / e.sigma_x0_max, 1e-12) * fn;
    const double offset = 0.5 * std::max(C.frequency - L.frequency, R.frequency - C.frequency);
    return 1 - 1 / std::hypot(1.0, offset / half_width) > kSharpLoss;
  };
  while (static_cast<int>(e.samples.size()) < cap) {
    const int i = argmax(e.samples), n = static_cast<int>(e.samples.size());
    if (i == 0 || i == n - 1) break;  // the maximum is at the band's edge
    const FrequencyResult &L = e.samples[i - 1], &C = e.samples[i], &R = e.samples[i + 1];
    if (bed_vertex && top_three_close(i) && near_top(L, C, R)) {
      read_at_vertex(i);
      break;
    }
    // A sharp top goes on to a quarter of the resolution: at the resolution it can still lose more
    // than kSharpLoss (single-nograv's, 1 % at 0.014 Hz spacing).
    const double se = std::hypot(C.sigma_x_stderr, std::max(L.sigma_x_stderr, R.sigma_x_stderr));
    const bool sharp = cap > limit && sharp_top(L, C, R, se);
    const double res = (sharp ? 0.25 : 1.0) * ps.resolution * fn;
    if (R.frequency - L.frequency <= 2 * res) break;
    if (n >= limit && !sharp) break;  // past the budget a few balls refine only a sharp top
    if (C.sigma_x - L.sigma_x <= ps.flat * se && C.sigma_x - R.sigma_x <= ps.flat * se) break;
    const double wl = C.frequency - L.frequency, wr = R.frequency - C.frequency;
    std::vector<double> next;
    if (two_at_once && n + 2 <= cap) {
      if (wl > res) next.push_back(C.frequency - 0.5 * wl);
      if (wr > res) next.push_back(C.frequency + 0.5 * wr);
    } else {
      next.push_back(parabolic_vertex(L, C, R));
    }
    if (next.empty()) break;
    sample(e, d, next);
  }
  // A bed whose bracket took the refinement's share still ends at the vertex: it is where R is
  // read, not one more refinement.
  if (bed_vertex && e.vertex <= 0) {
    const int i = argmax(e.samples), n = static_cast<int>(e.samples.size());
    if (i > 0 && i < n - 1 && top_three_close(i)) read_at_vertex(i);
  }

  return keep(std::move(ev), t0);
}

const Evaluation& Objective::keep(std::unique_ptr<Evaluation> ev, std::chrono::steady_clock::time_point t0) {
  // The samples that could be the maximum get every replicate; R is measured on them.
  Evaluation& e = *ev;
  const Design d = design_at(e.point);
  settle(e, d);
  finish(e);
  e.wall_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  e.index = evals_++;
  eval_seconds_ += e.wall_seconds;
  const Evaluation& out = *ev;
  cache_.emplace(e.point, std::move(ev));
  return out;
}

void Objective::model_search(Evaluation& e, const Design& d, double hint) {
  const double lo = d.excitation.band_lo, hi = d.excitation.band_hi, fn = d.structure.natural_frequency;
  const PeakSpec& ps = opt_.peak;
  std::vector<double> first(ps.grid);
  for (int k = 0; k < ps.grid; ++k) first[k] = lo + (hi - lo) * k / (ps.grid - 1);
  const double cell = std::max(ps.resolution * fn, 1e-6 * fn);
  bool on_grid = false;
  for (double x : first) on_grid |= std::fabs(x - hint) < cell;
  if (!on_grid) first.push_back(hint);
  sample(e, d, first, {}, false);
  // The narrowest top the structure can have is the bare one's (half-power half-width zeta fn);
  // the broadest is the equivalent linear structure's at the grid's R (damping ratio zeta / R).
  const double zeta = std::max(d.structure.damping_ratio, 1e-3);
  const double narrowest = 0.5 * zeta * fn;
  double grid_top = 0;
  for (const FrequencyResult& s : e.samples) grid_top = std::max(grid_top, s.sigma_x);
  const double broadest =
      std::clamp(zeta / std::max(grid_top / std::max(e.sigma_x0_max, 1e-300), 1e-3) * fn, narrowest, hi - lo);
  const size_t cap = e.samples.size() + static_cast<size_t>(ps.max_points);
  const int cells = static_cast<int>(std::ceil((hi - lo) / cell));
  // Where the model's upper bound is highest, and its highest mean; `away` from these frequencies.
  struct Pick {
    double best = -1, bound = -1, at = 0;
  };
  const auto pick = [&](const PeakModel& m, const std::vector<double>& away) {
    Pick p;
    p.at = lo;
    for (int k = 0; k <= cells; ++k) {
      const double f = std::min(hi, lo + k * cell);
      const double mu = m.mean(f), up = mu + kModelZ * m.sd(f);
      p.best = std::max(p.best, mu);
      bool taken = false;
      for (double x : away) taken |= std::fabs(f - x) < 0.5 * cell;
      if (!taken && up > p.bound) p.bound = up, p.at = f;
    }
    return p;
  };
  while (e.samples.size() < cap) {
    std::vector<ModelSample> ms;
    const double spread = seed_spread(e.samples);
    for (const FrequencyResult& s : e.samples) ms.push_back({s.frequency, s.sigma_x, seed_se(s, spread)});
    const PeakModel m(ms, narrowest, broadest);
    const Pick first = pick(m, {});
    if (first.bound - first.best <= kModelAccuracy * first.best) break;
    if (sample_at(e.samples, first.at, 0.5 * cell) >= 0) break;  // only more seeds would help there
    // Two a round, so the round's runs share the cores whatever their count (a fixed two, so the
    // samples do not depend on the threads): the second where the bound is highest once the
    // first is taken as read at the model's mean there.
    std::vector<double> next = {first.at};
    if (e.samples.size() + 2 <= cap) {
      ms.push_back({first.at, m.mean(first.at), 0});
      std::vector<double> away = {first.at};
      for (const FrequencyResult& s : e.samples) away.push_back(s.frequency);
      const Pick second = pick(PeakModel(ms, narrowest, broadest), away);
      if (second.bound - second.best > kModelAccuracy * second.best) next.push_back(second.at);
    }
    sample(e, d, next);
  }
}

std::vector<FrequencyResult> Objective::at_frequencies(const DesignPoint& p0, const std::vector<double>& f,
                                                       int replicates) {
  const DesignPoint p = rounded(p0);
  const Design d = design_at(p);
  const int want = replicates > 0 ? replicates : d.simulation.replicates;
  std::vector<Job> jobs;
  for (double x : f) {
    auto it = freq_cache_.find({p, x});
    const int got = it == freq_cache_.end() ? 0 : static_cast<int>(it->second.replicates.size());
    bool dup = false;
    for (const Job& j : jobs) dup |= j.frequency == x;
    if (dup) continue;
    if (got < want)
      jobs.push_back({x, got, want - got});
    else
      ++hits_;
  }
  simulate(p, d, jobs);
  std::vector<FrequencyResult> out;
  for (double x : f) out.push_back(freq_cache_.at({p, x}));
  if (auto it = cache_.find(p); it != cache_.end()) refresh(*it->second);
  return out;
}

const FrequencyResult* deciding_sample(const Evaluation& e) {
  const FrequencyResult* top = nullptr;
  for (const FrequencyResult& f : e.samples)
    if (f.frequency == e.peak_frequency && (!top || f.replicates.size() > top->replicates.size())) top = &f;
  return top;
}

std::vector<std::uint64_t> Objective::seeds(int n) const {
  std::vector<std::uint64_t> s;
  for (int r = 0; r < n; ++r) s.push_back(replicate_seed(base_.simulation.seed, r));
  return s;
}

int Objective::top_up(const DesignPoint& p0, int extra) {
  const DesignPoint p = rounded(p0);
  auto it = cache_.find(p);
  if (it == cache_.end() || extra <= 0) return 0;
  Evaluation& e = *it->second;
  const FrequencyResult top = e.samples[argmax(e.samples)];
  const double z = std::max(1.0, opt_.peak.flat);
  std::vector<Job> jobs;
  for (const FrequencyResult& s : e.samples)
    if (e.vertex > 0 ? s.frequency == e.vertex
                     : top.sigma_x - s.sigma_x <= z * std::hypot(top.sigma_x_stderr, s.sigma_x_stderr))
      jobs.push_back({s.frequency, static_cast<int>(s.replicates.size()), extra});
  const int before = runs_;
  simulate(p, design_at(p), jobs);
  const int cost = runs_ - before;
  e.runs += cost;
  refresh(e);
  finish(e);
  return cost;
}

std::vector<const Evaluation*> Objective::evaluations() const {
  std::vector<const Evaluation*> v;
  for (const auto& [k, e] : cache_) v.push_back(e.get());
  std::sort(v.begin(), v.end(), [](const Evaluation* a, const Evaluation* b) { return a->index < b->index; });
  return v;
}

double Objective::mean_evaluation_seconds() const {
  return evals_ ? eval_seconds_ / evals_ : 0;
}

}  // namespace pdamp::opt
