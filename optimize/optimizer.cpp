#include "optimize/optimizer.h"

#include <fmt/format.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <numbers>

#include "sim/response.h"
#include "sim/state.h"
#include "sim/stats.h"

namespace pdamp::opt {
namespace {

using Clock = std::chrono::steady_clock;

constexpr double kGap = 1e-3;  // d < dx is enforced as dx >= d (1 + kGap)
constexpr double kRes = 1e-6;  // lengths are searched on a 1 micrometre grid (objective.h)

double cavity_volume_at(const Design& d, double dx) {
  const ContainerSpec& c = d.container;
  if (c.shape == ContainerShape::cylinder) return std::numbers::pi * 0.25 * dx * dx * c.height;
  return dx * c.width * c.height;
}

double filling_at(const Design& d, double dx, int n, double dp) {
  return n * std::numbers::pi / 6 * dp * dp * dp / cavity_volume_at(d, dx);
}

// Smallest dx at which n particles of dp stay under the filling limit.
double length_for_filling(const Design& d, int n, double dp, double fmax) {
  const double v = n * std::numbers::pi / 6 * dp * dp * dp / fmax;
  const ContainerSpec& c = d.container;
  if (c.shape == ContainerShape::cylinder) return std::sqrt(4 * v / (std::numbers::pi * c.height));
  return v / (c.width * c.height);
}

double ceil_res(double x) {
  return std::ceil(x / kRes - 1e-9) * kRes;
}
double floor_res(double x) {
  return std::floor(x / kRes + 1e-9) * kRes;
}

// The phase of the first evaluation of p ("search" where the history does not have it).
std::string phase_of(const std::vector<HistoryEntry>& history, const DesignPoint& p) {
  for (const HistoryEntry& h : history)
    if (h.point == p) return h.phase;
  return "search";
}

// Whether n particles of dp can be placed in the cavity of length dx (the start's lattice).
bool holds(const Design& d, double dx, int n, double dp) {
  const ContainerSpec& c = d.container;
  const double dy = c.shape == ContainerShape::cylinder ? dx : c.width;
  return lattice_capacity(c.shape, dx, dy, c.height, 0.5 * dp) >= n;
}

// The smallest dx in [lo, hi] (on the search's grid) whose cavity holds n particles of dp; the
// capacity grows with dx, so by bisection. +inf when even hi does not hold them.
double length_to_hold(const Design& d, int n, double dp, double lo, double hi) {
  if (holds(d, lo, n, dp)) return lo;
  if (!(lo <= hi) || !holds(d, hi, n, dp)) return std::numeric_limits<double>::infinity();
  while (hi - lo > kRes) {
    const double mid = 0.5 * (lo + hi);
    (holds(d, mid, n, dp) ? hi : lo) = mid;
  }
  return ceil_res(hi);
}

}  // namespace

std::vector<std::string> violations(const Design& d, const SearchSpec& s, const DesignPoint& p) {
  std::vector<std::string> v;
  const ContainerSpec& c = d.container;
  const double width = c.shape == ContainerShape::cylinder ? p.length : c.width;
  if (!(p.diameter < p.length))
    v.push_back(fmt::format("d = {:.6g} m is not less than dx = {:.6g} m", p.diameter, p.length));
  if (!(p.diameter < width))
    v.push_back(fmt::format("d = {:.6g} m is not less than dy = {:.6g} m", p.diameter, width));
  if (!(p.diameter < c.height))
    v.push_back(fmt::format("d = {:.6g} m is not less than dz = {:.6g} m", p.diameter, c.height));
  const double phi = filling_at(d, p.length, p.count, p.diameter);
  if (phi > s.filling_max * (1 + 1e-9))
    v.push_back(fmt::format("filling ratio {:.4f} above {}", phi, s.filling_max));
  if (p.density < s.density.lo * (1 - 1e-9) || p.density > s.density.hi * (1 + 1e-9))
    v.push_back(fmt::format("density {:.6g} outside [{}, {}] kg/m^3", p.density, s.density.lo, s.density.hi));
  const double mu = p.count * d.container.units * p.density * std::numbers::pi / 6 * std::pow(p.diameter, 3) /
                    d.structure.mass;
  if (std::fabs(mu - s.mass_ratio) > 1e-6 * s.mass_ratio)
    v.push_back(fmt::format("mass ratio {:.6g} differs from {:.6g}", mu, s.mass_ratio));
  if (std::find(s.counts.begin(), s.counts.end(), p.count) == s.counts.end())
    v.push_back(fmt::format("count {} is not a candidate", p.count));
  if (p.length < s.length.lo * (1 - 1e-9) || p.length > s.length.hi * (1 + 1e-9))
    v.push_back(fmt::format("dx = {:.6g} m outside [{}, {}] m", p.length, s.length.lo, s.length.hi));
  return v;
}

const Evaluation* lower_than(const std::vector<const Evaluation*>& all, const Evaluation& current,
                             double noise_factor, const std::function<bool(const Evaluation&)>& eligible) {
  const Evaluation* best = nullptr;
  for (const Evaluation* e : all)
    if (!(e->point == current.point) && eligible(*e) &&
        e->ratio + 2 * noise_factor * std::hypot(e->ratio_stderr, current.ratio_stderr) < current.ratio &&
        (!best || e->ratio < best->ratio))
      best = e;
  return best;
}

namespace {

// One optimisation: the phases of optimize_design, each a method over the state they share.
class OptimizeRun {
 public:
  OptimizeRun(const Design& d0_, const SearchSpec& s_, const RunOptions& o_)
      : t0(Clock::now()),
        d0(d0_),
        s(s_),
        o(o_),
        res(start(d0_, s_)),
        d(res.design),
        a(d.excitation.amplitude),
        sigma0(res.sigma_x0_max),
        obj(d, objective_options(s_, o_)),
        mu(s_.mass_ratio),
        len_tol(s_.length_tolerance > 0 ? s_.length_tolerance : 0.05 * sigma0),
        c0(o_.start_clearance.value_or(d0_.container.length - d0_.particles.diameter)) {
    res.seeds = obj.seeds(std::max(d.simulation.replicates, s.peak.vertex_replicates) + s.confirm_replicates);
  }

  OptimizeResult run() {
    search();  // (spec) => a search per count: res.counts, count_bounds, the history
    const Evaluation* best = best_of_search();
    if (!best) {
      res.found = false;
      res.wall_seconds = seconds();
      res.evaluations = static_cast<int>(obj.evaluations().size());
      res.simulations = obj.simulations();
      return res;
    }
    res.found = true;
    if (stopped()) res.notes.push_back("stopped by signal: the answer is the best found so far");
    opt_point = confirm(best)->point;  // (candidates within the noise) => more seeds, the best of them
    robustness();                      // (opt_point) => res.clearance, res.amplitude
    keep_best();                       // (every evaluation) => opt_point, its margins rescanned
    response_curve();                  // (opt_point) => res.response
    finish();                          // (opt_point) => res.best, flags, counts
    return res;
  }

 private:
  static OptimizeResult start(const Design& d0, const SearchSpec& s) {
    OptimizeResult r;
    r.spec = s;
    r.design = search_design(d0, s);
    const Design& d = r.design;
    r.sigma_x0_max =
        sigma_x0_band_max(d.excitation.band_lo, d.excitation.band_hi, d.structure.natural_frequency,
                          d.structure.damping_ratio, d.excitation.amplitude)
            .sigma;
    return r;
  }
  static ObjectiveOptions objective_options(const SearchSpec& s, const RunOptions& o) {
    ObjectiveOptions oo;
    oo.peak = s.peak;
    oo.threads = o.threads;
    oo.stop = o.stop;
    oo.runner = o.runner;
    oo.resolution = kRes;
    return oo;
  }

  Clock::time_point phase_end(double fraction) const {
    if (!(s.time_limit > 0)) return Clock::time_point::max();
    return t0 + std::chrono::duration_cast<Clock::duration>(
                    std::chrono::duration<double>(fraction * s.time_limit));
  }
  double seconds() const { return std::chrono::duration<double>(Clock::now() - t0).count(); }
  bool stopped() const { return o.stop && o.stop->load(); }
  // Whether one more evaluation of the mean length still ends before `end`.
  bool fits(Clock::time_point end) const {
    return Clock::now() + std::chrono::duration<double>(obj.mean_evaluation_seconds()) <= end;
  }
  // Runs one phase. A run abandoned on the stop flag (SIGINT) ends the phase, not the command:
  // the answer is then the best found so far, and says so.
  template <class Phase>
  bool guarded(Phase&& phase) {
    try {
      phase();
      return true;
    } catch (const SimulationError&) {
      if (!stopped()) throw;
      return false;
    }
  }
  void record(const Evaluation& e, const char* phase) {
    HistoryEntry h;
    h.index = static_cast<int>(res.history.size());
    h.phase = phase;
    h.point = e.point;
    h.ratio = e.ratio;
    h.ratio_stderr = e.ratio_stderr;
    h.peak_frequency = e.peak_frequency;
    if (std::string(phase) == "search") best_so_far = std::min(best_so_far, e.ratio);
    h.best_so_far = best_so_far;
    h.runs = e.runs;
    h.grid_fallback = e.grid_fallback;
    h.seconds = seconds();
    res.history.push_back(h);
    if (o.on_eval) o.on_eval(h, res);
  }

  // The search: an outer loop over candidate counts.
  void search() {
    int evals_left = s.max_evals;
    const double rho_fixed = s.density.lo;
    const ContainerSpec& box = d.container;
    int remaining = static_cast<int>(s.counts.size());
    for (int n : s.counts) {
      CountSearch cs;
      cs.count = n;
      const int share = std::max(1, evals_left / std::max(1, remaining--));
      Problem pb;
      double dx_lo = 0, dx_hi = floor_res(s.length.hi);
      double d_lo = 0, d_hi = 0;
      if (s.material == Material::fixed) {
        const double dp = diameter_for(d, mu, n, rho_fixed);
        cs.diameter = dp;
        cs.density = rho_fixed;
        if (box.shape == ContainerShape::box && !(dp < box.width))
          cs.note = fmt::format("d = {:.4g} mm does not fit the width {:.4g} mm", 1e3 * dp, 1e3 * box.width);
        else if (!(dp < box.height))
          cs.note =
              fmt::format("d = {:.4g} mm does not fit the height {:.4g} mm", 1e3 * dp, 1e3 * box.height);
        dx_lo =
            ceil_res(std::max({s.length.lo, dp * (1 + kGap), length_for_filling(d, n, dp, s.filling_max)}));
        if (cs.note.empty() && dx_lo <= dx_hi) {
          const double hold = length_to_hold(d, n, dp, dx_lo, dx_hi);
          if (hold > dx_lo) {
            res.notes.push_back(
                fmt::format("N = {}: the lower bound on dx is raised from {:.4g} to {:.4g} mm, the "
                            "shortest cavity that holds {} particles of {:.4g} mm",
                            n, 1e3 * dx_lo, 1e3 * hold, n, 1e3 * dp));
            cs.clamped_from = dx_lo;
            dx_lo = hold;  // +inf: the count is skipped below
          }
        }
        pb.lower = {dx_lo};
        pb.upper = {dx_hi};
        pb.start = {std::clamp(dp + c0, dx_lo, std::max(dx_lo, dx_hi))};
        pb.xtol = {len_tol};
        pb.buildable = [this, n, dp, rho_fixed](const std::vector<double>& x) {
          return obj.placeable(obj.rounded(DesignPoint{x[0], n, dp, rho_fixed, a}));
        };
        pb.f = [&, n, dp](const std::vector<double>& x) {
          const DesignPoint p{x[0], n, dp, rho_fixed, a};
          const bool fresh = !obj.cached(p);
          const Evaluation& e = obj.evaluate(p);
          if (fresh) record(e, "search");
          return Sample{e.ratio, e.ratio_stderr, fresh};
        };
        pb.constraints.push_back(
            [this, dp](const std::vector<double>& x) { return (dp * (1 + kGap) - x[0]) / sigma0; });
        pb.constraints.push_back([this, n, dp](const std::vector<double>& x) {
          return (filling_at(d, x[0], n, dp) - s.filling_max) / s.filling_max;
        });
      } else {
        d_lo = std::max(s.diameter.lo, diameter_for(d, mu, n, s.density.hi));
        d_hi = std::min(s.diameter.hi, diameter_for(d, mu, n, s.density.lo));
        if (box.shape == ContainerShape::box) d_hi = std::min(d_hi, box.width * (1 - kGap));
        d_hi = std::min(d_hi, box.height * (1 - kGap));
        if (d_lo > d_hi) cs.note = "no diameter in range gives a density in range and fits the container";
        dx_lo = ceil_res(std::max(s.length.lo, d_lo * (1 + kGap)));
        const double dp0 = std::clamp(d0.particles.diameter, d_lo, std::max(d_lo, d_hi));
        pb.lower = {dx_lo, d_lo};
        pb.upper = {dx_hi, std::max(d_lo, d_hi)};
        pb.start = {std::clamp(dp0 + c0, dx_lo, std::max(dx_lo, dx_hi)), dp0};
        pb.xtol = {len_tol, s.diameter_tolerance > 0 ? s.diameter_tolerance : 0.02 * dp0};
        pb.buildable = [this, n, d_lo, d_hi](const std::vector<double>& x) {
          const double dp = std::clamp(std::round(x[1] / kRes) * kRes, d_lo, d_hi);
          return obj.placeable(obj.rounded(DesignPoint{x[0], n, dp, density_for(d, mu, n, dp), a}));
        };
        pb.f = [&, n, d_lo, d_hi](const std::vector<double>& x) {
          const double dp = std::clamp(std::round(x[1] / kRes) * kRes, d_lo, d_hi);
          const DesignPoint p{x[0], n, dp, density_for(d, mu, n, dp), a};
          const bool fresh = !obj.cached(p);
          const Evaluation& e = obj.evaluate(p);
          if (fresh) record(e, "search");
          return Sample{e.ratio, e.ratio_stderr, fresh};
        };
        pb.constraints.push_back(
            [this](const std::vector<double>& x) { return (x[1] * (1 + kGap) - x[0]) / sigma0; });
        pb.constraints.push_back([this, n](const std::vector<double>& x) {
          return (filling_at(d, x[0], n, x[1]) - s.filling_max) / s.filling_max;
        });
      }
      if (cs.note.empty() && !std::isfinite(dx_lo))
        cs.note = fmt::format("no dx up to the bound {:.4g} mm holds {} particles of {:.4g} mm",
                              1e3 * s.length.hi, n, 1e3 * cs.diameter);
      else if (cs.note.empty() && dx_lo > dx_hi)
        cs.note = fmt::format("needs dx >= {:.4g} mm (d < dx, filling <= {}), above the bound {:.4g} mm",
                              1e3 * dx_lo, s.filling_max, 1e3 * s.length.hi);
      count_bounds.push_back({dx_lo, dx_hi});
      if (!cs.note.empty()) {
        res.notes.push_back(fmt::format("N = {} skipped: {}", n, cs.note));
        res.counts.push_back(std::move(cs));
        continue;
      }
      cs.feasible = true;
      Limits lim;
      lim.max_evals = share;
      lim.stop = o.stop;
      lim.noise_factor = s.noise_factor;
      lim.stall = s.stall;
      // The coarse start only where it leaves the local search at least two evaluations.
      lim.presample = share >= s.presample + 2 ? s.presample : 0;
      const auto end = phase_end(0.55);
      lim.deadline = end == Clock::time_point::max()
                         ? end
                         : end - std::chrono::duration_cast<Clock::duration>(
                                     std::chrono::duration<double>(obj.mean_evaluation_seconds()));
      if (!guarded([&] { cs.outcome = minimize(pb, s.algorithm, lim); }))
        cs.outcome.stop_reason = "stopped by signal";
      evals_left -= cs.outcome.evaluations;
      res.stop_reason = cs.outcome.stop_reason;
      res.counts.push_back(std::move(cs));
      if (stopped()) break;
    }
  }

  // The best feasible point of the search, by our own bookkeeping; null when none.
  const Evaluation* best_of_search() const {
    const Evaluation* best = nullptr;
    for (const Evaluation* e : obj.evaluations())
      if (violations(d, s, e->point).empty() && (!best || e->ratio < best->ratio)) best = e;
    return best;
  }

  const Evaluation* confirm(const Evaluation* best) {
    // Confirmation: the candidates within the noise of the best get extra replicates on a
    //    second seed set, and the best is chosen again on the pooled seeds, by ranking().
    if (s.confirm_replicates > 0 && !stopped()) {
      std::vector<const Evaluation*> cand;
      for (const Evaluation* e : obj.evaluations())
        if (violations(d, s, e->point).empty() &&
            e->ratio <= best->ratio + 2 * s.noise_factor * std::hypot(e->ratio_stderr, best->ratio_stderr))
          cand.push_back(e);
      std::sort(cand.begin(), cand.end(), [](auto* x, auto* y) { return x->ratio < y->ratio; });
      if (static_cast<int>(cand.size()) > s.confirm_candidates) cand.resize(s.confirm_candidates);
      int confirmed = 0;
      for (const Evaluation* e : cand) {
        if (!fits(phase_end(0.85))) {
          res.notes.push_back("confirmation cut short by the time limit");
          res.confirmation_cut = true;
          break;
        }
        Confirmation c{e->point, e->ratio, e->ratio_stderr, e->replicates};
        if (!guarded([&] { obj.top_up(e->point, s.confirm_replicates); })) break;
        // top_up pools the new replicates into the cached evaluation that e points to.
        c.ratio = e->ratio;
        c.ratio_stderr = e->ratio_stderr;
        c.peak_frequency = e->peak_frequency;
        c.replicates = e->replicates;
        res.confirmations.push_back(c);
        ++confirmed;
      }
      // A candidate that was not topped up competes on fewer seeds: only the confirmed ones may win.
      if (confirmed > 0) {
        int chosen = 0;
        for (int i = 1; i < confirmed; ++i)
          if (ranking(cand[i]->ratio, cand[i]->ratio_stderr) <
              ranking(cand[chosen]->ratio, cand[chosen]->ratio_stderr))
            chosen = i;
        best = cand[chosen];
        res.confirmations[chosen].chosen = true;
      }
    }
    return best;
  }

  // Robustness: clearance, then amplitude, around the optimum.
  void robustness() {
    // 3. Robustness: clearance, then amplitude, around the optimum.
    size_t count_index = 0;
    for (size_t k = 0; k < s.counts.size(); ++k)
      if (s.counts[k] == opt_point.count) count_index = k;
    if (o.clearance && !stopped()) {
      ScanLimits sl;
      sl.max_evals = s.robustness.max_evals;
      sl.deadline = phase_end(0.85);
      sl.on_eval = [this](const Evaluation& e, const char* phase) { record(e, phase); };
      const double step = s.robustness.clearance_step > 0 ? s.robustness.clearance_step : 0.5 * sigma0;
      const double lo = s.material == Material::fixed
                            ? count_bounds[count_index].first
                            : ceil_res(std::max(s.length.lo, opt_point.diameter * (1 + kGap)));
      if (!guarded([&] {
            res.clearance = clearance_margin(obj, *obj.find(opt_point), lo, count_bounds[count_index].second,
                                             s.robustness.tolerance, step, 2 * len_tol, sl);
          }))
        res.notes.push_back("clearance scan interrupted: no margin");
      if (res.clearance.truncated) res.notes.push_back("clearance scan cut short by the time limit");
    }
    if (s.robustness.amplitude && o.amplitude && !stopped()) {
      ScanLimits sl;
      sl.max_evals = s.robustness.amplitude_evals;
      sl.deadline = phase_end(0.95);
      sl.on_eval = [this](const Evaluation& e, const char* phase) { record(e, phase); };
      res.have_amplitude = guarded([&] {
        res.amplitude = amplitude_margin(obj, *obj.find(opt_point), s.robustness.tolerance,
                                         s.robustness.amplitude_factor, sl);
      });
      if (res.amplitude.truncated) res.notes.push_back("amplitude scan cut short by the time limit");
    }
  }

  // Every evaluation at the design's amplitude is a candidate, whichever phase made it (a
  //     robustness scan can step onto a better design than the search's). One that reads lower
  //     than the optimum by more than the noise is confirmed with more seeds; if it still reads
  //     lower it becomes the optimum and the margins are scanned again around it.
  void keep_best() {
    for (int round = 0; round < std::max(1, s.confirm_candidates) && !stopped(); ++round) {
      const Evaluation& cur = *obj.find(opt_point);
      const Evaluation* challenger = lower_than(
          obj.evaluations(), cur, s.noise_factor,
          [&](const Evaluation& e) { return e.point.amplitude == a && violations(d, s, e.point).empty(); });
      if (!challenger) break;
      if (!fits(phase_end(0.9))) {
        res.notes.push_back(
            fmt::format("an evaluation reads lower than the optimum (R = {:.4f} at dx = {:.6g} mm) but "
                        "the time limit leaves no room to confirm it",
                        challenger->ratio, 1e3 * challenger->point.length));
        break;
      }
      const DesignPoint cp = challenger->point;
      Confirmation c{cp, challenger->ratio, challenger->ratio_stderr, challenger->replicates};
      const int extra = std::max(1, s.confirm_replicates);
      if (!guarded([&] {
            if (cur.replicates < challenger->replicates + extra) obj.top_up(opt_point, extra);
            obj.top_up(cp, extra);
          }))
        break;
      const Evaluation& ce = *obj.find(cp);
      c.ratio = ce.ratio;
      c.ratio_stderr = ce.ratio_stderr;
      c.peak_frequency = ce.peak_frequency;
      c.replicates = ce.replicates;
      const Evaluation& now = *obj.find(opt_point);
      const bool holds_up = ranking(ce.ratio, ce.ratio_stderr) < ranking(now.ratio, now.ratio_stderr);
      c.chosen = holds_up;
      if (holds_up) {
        for (Confirmation& q : res.confirmations) q.chosen = false;
        res.notes.push_back(
            fmt::format("the {} phase found a better design than the search (R = {:.4f} against {:.4f} "
                        "on pooled seeds): it is the optimum, its margins scanned around it",
                        phase_of(res.history, cp), ce.ratio, obj.find(opt_point)->ratio));
        opt_point = cp;
        robustness();
      }
      res.confirmations.push_back(c);
    }
    res.best.found_in = phase_of(res.history, opt_point);
  }

  // The optimum's response over the band, for the report.
  void response_curve() {
    const Evaluation& be = *obj.find(opt_point);
    res.response = be.samples;
    if (o.curve && s.curve_points > 0 && !stopped()) {
      const double per_freq = be.samples.empty() ? 0 : obj.mean_evaluation_seconds() / be.samples.size();
      if (Clock::now() + std::chrono::duration<double>(per_freq * s.curve_points) <= phase_end(1.0)) {
        guarded([&] {
          // Off the peak the curve is for the eye: screened with the screening replicates only.
          const int screen =
              s.peak.screen > 0 ? std::min(s.peak.screen, d.simulation.replicates) : d.simulation.replicates;
          for (FrequencyResult& r :
               obj.at_frequencies(opt_point, band_frequencies(d, s.curve_points), screen)) {
            bool have = false;
            for (const FrequencyResult& q : res.response) have |= q.frequency == r.frequency;
            if (!have) res.response.push_back(std::move(r));
          }
        });
        std::sort(
            res.response.begin(), res.response.end(),
            [](const FrequencyResult& x, const FrequencyResult& y) { return x.frequency < y.frequency; });
      } else {
        res.notes.push_back("response curve over the band skipped: the time limit leaves no room");
      }
    }
    double top = 0, top_se = 0;
    for (const FrequencyResult& r : res.response)
      if (r.sigma_x > top) top = r.sigma_x, top_se = r.sigma_x_stderr;
    res.response_max_ratio = top / be.sigma_x0_max;
    if (top - be.ratio * be.sigma_x0_max > 2 * std::hypot(top_se, be.ratio_stderr * be.sigma_x0_max))
      res.notes.push_back(
          fmt::format("the band grid found a sample above the peak search's maximum: R is at least {:.4f}",
                      res.response_max_ratio));
    if (be.peak_at_band_edge) res.notes.push_back("the optimum's response peaks at the band's edge");
  }

  void finish() {
    const Evaluation& be = *obj.find(opt_point);
    // R from the seeds that did not choose the optimum: those its confirmation added.
    for (const Confirmation& c : res.confirmations)
      if (c.point == opt_point && c.replicates > c.replicates_before)
        if (const FrequencyResult* top = deciding_sample(be);
            top && static_cast<int>(top->replicates.size()) > c.replicates_before + 1) {
          const RunResult* fresh = top->replicates.data() + c.replicates_before;
          const SampleMean m = sample_mean(fresh, top->replicates.size() - c.replicates_before,
                                           [](const RunResult& r) { return r.sigma_x; });
          res.best.fresh_ratio = m.mean / be.sigma_x0_max;
          res.best.fresh_ratio_stderr = m.stderr_ / be.sigma_x0_max;
          res.best.fresh_seeds = m.n;
        }
    res.best.eval = be;
    if (const FrequencyResult* top = deciding_sample(be); top && top->unsettled > 0) {
      res.best.settled = false;
      res.notes.push_back(
          fmt::format("NOT SETTLED: {} of the optimum's {} runs at its peak still trend at the end of "
                      "the settling budget (simulation.settle_periods): R is not of the steady state",
                      top->unsettled, top->replicates.size()));
    }
    const DesignPoint& p = be.point;
    res.best.gap_clearance = p.clearance();
    res.best.gap_clearance_normalized = p.clearance() / be.sigma_x0_max;
    res.best.filling_ratio = filling_at(d, p.length, p.count, p.diameter);
    res.best.mass_ratio = p.count * d.container.units * p.density * std::numbers::pi / 6 *
                          std::pow(p.diameter, 3) / d.structure.mass;
    res.best.violations = violations(d, s, p);
    res.best.feasible = res.best.violations.empty();
    // On a bound the designer set: within the search's length tolerance of search.length's ends
    // (where those are the bound, not a physical limit), or at the first or last candidate count.
    {
      size_t ci = 0;
      for (size_t k = 0; k < s.counts.size(); ++k)
        if (s.counts[k] == p.count) ci = k;
      const double lo = count_bounds[ci].first, hi = count_bounds[ci].second;
      if (p.length - lo <= len_tol && lo <= ceil_res(s.length.lo) + kRes)
        res.best.on_bound.push_back(fmt::format("search.length lower bound {:.4g} mm", 1e3 * s.length.lo));
      if (hi - p.length <= len_tol)
        res.best.on_bound.push_back(fmt::format("search.length upper bound {:.4g} mm", 1e3 * s.length.hi));
      int feasible_counts = 0, first = -1, last = -1;
      for (const CountSearch& cs : res.counts)
        if (cs.feasible) {
          ++feasible_counts;
          if (first < 0) first = cs.count;
          last = cs.count;
        }
      if (feasible_counts > 1 && p.count == last && last == s.counts.back())
        res.best.on_bound.push_back(fmt::format("search.counts largest count {}", last));
      if (feasible_counts > 1 && p.count == first && first == s.counts.front() && first > 1)
        res.best.on_bound.push_back(fmt::format("search.counts smallest count {}", first));
    }
    for (const Evaluation* e : obj.evaluations())
      if (e->point.count == p.count && e->point.diameter == p.diameter && e->point.density == p.density &&
          e->point.amplitude == p.amplitude)
        res.line.push_back(*e);
    std::sort(res.line.begin(), res.line.end(),
              [](const Evaluation& x, const Evaluation& y) { return x.point.length < y.point.length; });
    res.evaluations = static_cast<int>(obj.evaluations().size());
    res.simulations = obj.simulations();
    res.cache_hits = obj.cache_hits();
    res.wall_seconds = seconds();
  }

  const Clock::time_point t0;
  const Design& d0;
  const SearchSpec& s;
  const RunOptions& o;
  OptimizeResult res;
  const Design& d;  // res.design: search.simulation applied
  const double a, sigma0;
  Objective obj;
  const double mu, len_tol, c0;
  double best_so_far = std::numeric_limits<double>::infinity();
  std::vector<std::pair<double, double>> count_bounds;  // dx bounds per count
  DesignPoint opt_point;
};

}  // namespace

OptimizeResult optimize_design(const Design& d0, const SearchSpec& s, const RunOptions& o) {
  return OptimizeRun(d0, s, o).run();
}

}  // namespace pdamp::opt
