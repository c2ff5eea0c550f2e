#include "bench/evaluate.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <tuple>

#include "bench/common.h"
#include "optimize/objective.h"
#include "sim/model.h"
#include "sim/parallel.h"
#include "sim/response.h"
#include "sim/run.h"

namespace pdamp::bench {

using nlohmann::json;
using namespace detail;

double detail::seconds_per_particle_step(const Design& d, double frequency) {
  Model m = compile_model(d, frequency);
  const std::int64_t steps =
      std::clamp<std::int64_t>(static_cast<std::int64_t>(2e6 / std::max(1, m.n)), 200, 200000);
  m.total_steps = steps;
  m.transient_steps = 0;
  const RunResult r = run_one(m, d.simulation.seed);
  return r.wall_seconds / (static_cast<double>(steps) * std::max(1, m.n));
}

namespace {

struct Sample {
  std::vector<Evaluation::Point> points;
  double ratio = nan, ratio_stderr = nan, peak_frequency = nan;
  double ratio_fit = nan, ratio_fit_stderr = nan;
  double vertex = 0;  // > 0: R read at a bed's vertex, at this frequency (no parabola fitted)
  double work = 0, flown = 0, coarse = 0;
  int runs = 0, frequencies = 0;
  double window = 0, energy = 0, overlap = 0;
};

// A guard run (sample = false) counts in the work, windows and runs, not as a sample.
void account(Sample& s, const FrequencyResult& f, const Model& m, bool sample = true) {
  Evaluation::Point pt{f.frequency, f.sigma_x, f.sigma_x_stderr, 0, static_cast<int>(f.replicates.size())};
  for (const RunResult& r : f.replicates) pt.window_periods += r.window_periods / f.replicates.size();
  if (sample) s.points.push_back(pt);
  for (const RunResult& r : f.replicates) {
    s.work += static_cast<double>(r.steps) * m.n;
    s.flown += static_cast<double>(r.flown_steps) * m.n;
    s.coarse += static_cast<double>(r.coarse_steps) * m.n;
    s.window += r.window_periods;
    s.energy = std::max(s.energy, r.energy.closing_error());
    s.overlap = std::max(s.overlap, r.max_overlap);
    ++s.runs;
  }
  if (sample) ++s.frequencies;
}

// R of a configured design, the solver's way.
Sample solve(const Design& d, const Solver& s, int threads, const std::atomic<bool>* stop) {
  Sample out;
  if (s.method == Method::sweep) {
    ParallelOptions po;
    po.threads = threads;
    po.stop = stop;
    const SweepResult sw = sweep(d, d.simulation.points, po);
    for (const FrequencyResult& f : sw.points) account(out, f, compile_model(d, f.frequency));
    out.ratio = sw.ratio;
    out.ratio_stderr = sw.ratio_stderr;
    out.peak_frequency = sw.peak_frequency;
    // The sweep's neighbours, one each side.
    const double spacing = sw.points.size() > 1 ? sw.points[1].frequency - sw.points[0].frequency : 0;
    const opt::PeakFit fit = opt::fit_peak(opt::peak_points(sw.points), 1.01 * spacing, 1);
    if (fit.used && sw.sigma_x0_max > 0) {
      out.ratio_fit = fit.value / sw.sigma_x0_max;
      out.ratio_fit_stderr = fit.se / sw.sigma_x0_max;
    }
  } else {
    opt::ObjectiveOptions oo;
    oo.threads = threads;
    oo.stop = stop;
    if (s.bracket) oo.peak.method = opt::PeakMethod::bracket;
    if (s.fit) oo.peak.estimate = opt::PeakEstimate::fit;
    if (s.cold) oo.peak.warm_transient = 0;
    if (s.largest) oo.peak.vertex_replicates = 0;
    if (s.fine) oo.peak.screen_steps_per_contact = 0;
    if (s.window_particles >= 0) oo.peak.window_particles = s.window_particles;
    if (s.vertex_flank >= 0) oo.peak.vertex_flank = s.vertex_flank;
    if (s.vertex_screen >= 0) oo.peak.vertex_screen = s.vertex_screen;
    if (s.sharp_points >= 0) oo.peak.sharp_points = s.sharp_points;
    opt::Objective obj(d, oo);
    opt::DesignPoint p{d.container.length, d.particles.count, d.particles.diameter, d.particles.density,
                       d.excitation.amplitude};
    const opt::Evaluation& e = obj.evaluate(p);
    const Design de = obj.design_at(obj.rounded(p));
    for (const FrequencyResult& f : e.samples) account(out, f, compile_model(de, f.frequency));
    const Design dg = opt::screen_design(de, oo.peak);
    for (const FrequencyResult& f : e.guards) account(out, f, compile_model(dg, f.frequency), false);
    // Every run the Objective makes is a sample's or a guard's; should one ever be neither, it
    // counts at the mean work of those kept rather than not at all.
    if (e.runs > out.runs && out.runs > 0) {
      out.work *= static_cast<double>(e.runs) / out.runs;
      out.window *= static_cast<double>(e.runs) / out.runs;
      out.runs = e.runs;
    }
    out.ratio = e.ratio;
    out.ratio_stderr = e.ratio_stderr;
    out.peak_frequency = e.peak_frequency;
    out.vertex = e.vertex;
    const opt::PeakFit fit = opt::fit_peak(opt::peak_points(e.samples, static_cast<size_t>(e.replicates)),
                                           oo.peak.step * d.structure.natural_frequency);
    if (fit.used) {
      out.ratio_fit = fit.value / e.sigma_x0_max;
      out.ratio_fit_stderr = fit.se / e.sigma_x0_max;
    }
  }
  if (out.runs > 0) out.window /= out.runs;
  return out;
}

// Particle-steps of a fixed-window evaluation, known before it runs; for a peak search, an
// estimate (the usual 6 frequencies); for an early stop, its cap.
double planned_work(const Design& d, const Solver& s, double f_hint) {
  if (s.method == Method::sweep) {
    double w = 0;
    for (double f : band_frequencies(d, d.simulation.points)) {
      const Model m = compile_model(d, f);
      w += static_cast<double>(m.total_steps) * m.n;
    }
    return w;
  }
  const Model m = compile_model(d, f_hint);
  return 6.0 * static_cast<double>(m.total_steps) * m.n;
}

// The reference's measured point at `frequency` (where an evaluation's sigma_x at the resonance
// was run), or null.
const ReferencePoint* reference_point_at(const Reference& ref, double frequency) {
  for (const ReferencePoint& p : ref.points)
    if (std::fabs(p.frequency - frequency) <= 1e-9 * std::fabs(frequency)) return &p;
  return nullptr;
}

}  // namespace

bool detail::timed_at(const Evaluation& e, int threads) {
  return threads <= 0 || e.threads == threads;
}

void detail::summarize(Row& row, const SceneResult& res, double target, int timing_threads) {
  if (row.status != "ok" || row.evals.empty()) return;
  std::vector<double> r, rf, sg, pf, work, wall, cpu, win;
  double best = std::numeric_limits<double>::infinity();
  row.energy_error = 0;
  row.max_overlap = 0;
  for (const Evaluation& e : row.evals) {
    r.push_back(e.ratio);
    if (std::isfinite(e.ratio_fit)) rf.push_back(e.ratio_fit);
    if (std::isfinite(e.peak_frequency)) pf.push_back(e.peak_frequency);
    work.push_back(e.particle_steps);
    cpu.push_back(e.cpu_seconds);
    win.push_back(e.window_periods);
    if (timed_at(e, timing_threads)) {
      wall.push_back(e.wall_seconds);
      if (e.particle_steps > 0) best = std::min(best, e.wall_seconds / e.particle_steps);
    }
    row.energy_error = std::max(row.energy_error, e.energy_error);
    row.max_overlap = std::max(row.max_overlap, e.max_overlap);
  }
  row.ratio = stat_of(r);
  if (rf.size() == r.size()) row.ratio_fit = stat_of(rf);
  // sigma_x compares with the reference at one frequency. Evaluations pooled from runs against
  // different references may have run it at different ones: the largest group at a frequency the
  // reference measured (the earliest such frequency on a tie) stands for the row.
  std::map<double, int> at;
  for (const Evaluation& e : row.evals)
    if (std::isfinite(e.sigma_res_frequency) &&
        (!res.have_reference || reference_point_at(res.reference, e.sigma_res_frequency)))
      ++at[e.sigma_res_frequency];
  if (!at.empty()) {
    auto most = std::max_element(at.begin(), at.end(), [](auto& a, auto& b) { return a.second < b.second; });
    row.sigma_frequency = most->first;
    for (const Evaluation& e : row.evals)
      if (e.sigma_res_frequency == row.sigma_frequency) sg.push_back(e.sigma_res);
  }
  row.sigma_seeds = static_cast<int>(sg.size());
  row.sigma_res = stat_of(sg);
  row.peak_frequency = stat_of(pf);
  if (row.peak_frequency.n >= 2)
    row.peak_frequency_sd = row.peak_frequency.stderr_ * std::sqrt(row.peak_frequency.n);
  row.work = stat_of(work).mean;  // over every seed: the work does not depend on the threads
  row.seconds = std::isfinite(best) ? row.work * best : nan;
  row.rate = std::isfinite(best) ? 1 / best : nan;
  row.seconds_mean = stat_of(wall).mean;
  row.cpu_seconds = stat_of(cpu).mean;
  row.window_periods = stat_of(win).mean;
  if (res.have_reference) {
    row.ratio_error = error_of(row.ratio, res.reference.ratio, res.reference.ratio_stderr, target);
    if (const ReferencePoint* p =
            row.sigma_seeds > 0 ? reference_point_at(res.reference, row.sigma_frequency) : nullptr)
      row.sigma_error = error_of(row.sigma_res, p->sigma_x, p->sigma_x_stderr, target);
    if (row.ratio_fit.n > 0)
      row.ratio_fit_error = error_of(row.ratio_fit, res.reference.ratio, res.reference.ratio_stderr, target);
  }
}

namespace {

// (integrator, dt, pair search, wall early-out, rotation, coarse steps) -> seconds per
// particle-step, one thread: the skip rows run the same step at another cost.
using CostKey = std::tuple<int, double, int, bool, bool, int>;
CostKey cost_key(const Solver& s, const Model& m) {
  return CostKey(static_cast<int>(s.integrator), m.dt, static_cast<int>(m.pairs), m.skip_walls, m.friction,
                 m.rest_steps);
}

// One scene's set-up: the seeds, every configuration's design for each (errors surface before
// any work), the cost of a particle-step per CostKey, and the resonance sigma_x is run at.
struct ScenePlan {
  std::vector<std::uint64_t> seeds;
  std::vector<std::vector<Design>> designs;  // [configuration][seed]
  std::map<CostKey, double> sps;
  double f_res = nan;
};

// The scene's rows, one per configuration, each "ok", "scaled" (fixed work estimated beyond
// opt.max_seconds) or "skipped" (beyond it, without an early stop to cut it short).
void plan_rows(SceneResult& res, ScenePlan& plan, const std::vector<const Solver*>& list, const Options& opt,
               int threads) {
  const Design& d = res.scene.design;
  for (int k = 0; k < opt.seeds; ++k) plan.seeds.push_back(opt.seed_base + static_cast<std::uint64_t>(k));
  plan.designs.resize(list.size());
  for (size_t c = 0; c < list.size(); ++c) {
    const Solver& s = *list[c];
    Row row;
    row.scene = res.scene.name;
    row.solver = s.name;
    row.particles = d.particles.count * d.container.units;
    for (std::uint64_t seed : plan.seeds) plan.designs[c].push_back(configure(d, s, seed));
    if (s.target_stderr > 0 && !early_stop_available())
      row.note =
          "early stop unavailable in this build (the design reader does not know "
          "simulation.target_stderr): "
          "fixed window";
    const Design& d0 = plan.designs[c][0];
    const Model m0 = compile_model(d0, plan.f_res);
    const CostKey key = cost_key(s, m0);
    if (!plan.sps.count(key)) plan.sps[key] = seconds_per_particle_step(d0, plan.f_res);
    const int parallel = std::min(threads, s.method == Method::sweep ? d0.simulation.points : 2);
    const double est = planned_work(d0, s, plan.f_res) * plan.sps[key] / parallel;
    const bool fixed_work = s.method == Method::sweep && !(s.target_stderr > 0 && early_stop_available());
    if (est > opt.max_seconds) {
      if (fixed_work) {
        row.status = "scaled";
      } else if (!(s.target_stderr > 0 && early_stop_available())) {
        row.status = "skipped";
        row.note = fmt::format("skipped: one evaluation estimated at {:.0f} s > --max-seconds {:.0f}", est,
                               opt.max_seconds);
      }
    }
    res.rows.push_back(row);
  }
}

// A scaled configuration: a few frequencies, a few periods, the cost scaled linearly.
void measure_scaled(Row& row, const Solver& s, const Design& full, const ScenePlan& plan, const Options& opt,
                    int threads) {
  const double work_full = planned_work(full, s, plan.f_res);
  const Model m0 = compile_model(full, plan.f_res);
  const double per_period =
      static_cast<double>(m0.steps_per_period) * m0.n;  // particle-steps per period, one run
  const double sp = plan.sps.at(cost_key(s, m0));
  // About a minute of measurement (at most max_seconds / 4) on `threads` frequencies at once.
  const double periods =
      std::clamp(std::floor(std::min(60.0, opt.max_seconds / 4) / (sp * per_period)), 1.0, s.periods / 2);
  json j = full.raw;
  j["simulation"]["periods"] = periods;
  j["simulation"]["transient_periods"] = std::floor(periods / 2);
  const Design small = design_from_json(j, full.source);
  std::vector<double> fs = band_frequencies(full, full.simulation.points);
  fs.resize(std::min<size_t>(fs.size(), static_cast<size_t>(threads)));
  ParallelOptions po;
  po.threads = threads;
  po.stop = opt.log.stop;
  const double w0 = wall_now(), c0 = cpu_now();
  const auto got = run_frequencies(small, fs, po);
  const double wall = wall_now() - w0, cpu = cpu_now() - c0;
  Sample smp;
  for (const FrequencyResult& f : got) account(smp, f, compile_model(small, f.frequency));
  row.work = work_full;
  row.rate = smp.work / wall;
  row.seconds = work_full / row.rate;
  row.seconds_mean = row.seconds;
  row.cpu_seconds = cpu / smp.work * work_full;
  row.window_periods = s.periods - s.transient_periods;
  row.note = fmt::format(
      "scaled: measured on {} frequencies x {} periods ({:.3g} particle-steps, {:.1f} s) and "
      "scaled linearly to {} x {} periods; no error measured",
      fs.size(), periods, smp.work, wall, full.simulation.points, s.periods);
  say(opt.log, fmt::format("{} / {}: {}", row.scene, s.name, row.note));
}

// One seed of one configuration, timed, and sigma_x at the resonance f_res: one more run with
// the same settings, not part of the time.
Evaluation evaluate(const Design& dk, const Solver& s, std::uint64_t seed, double f_res, const Options& opt,
                    int threads, const std::string& scene) {
  Evaluation ev;
  ev.seed = seed;
  const double w0 = wall_now(), c0 = cpu_now();
  const Sample smp = solve(dk, s, threads, opt.log.stop);
  ev.wall_seconds = wall_now() - w0;
  ev.cpu_seconds = cpu_now() - c0;
  ev.threads = threads;
  ev.ratio = smp.ratio;
  ev.ratio_stderr = smp.ratio_stderr;
  ev.ratio_fit = smp.ratio_fit;
  ev.ratio_fit_stderr = smp.ratio_fit_stderr;
  ev.peak_frequency = smp.peak_frequency;
  ev.particle_steps = smp.work;
  ev.flown_steps = smp.flown;
  ev.coarse_steps = smp.coarse;
  ev.runs = smp.runs;
  ev.frequencies = smp.frequencies;
  ev.window_periods = smp.window;
  ev.samples = smp.points;
  ev.energy_error = smp.energy;
  ev.max_overlap = smp.overlap;
  ParallelOptions po;
  po.threads = threads;
  po.stop = opt.log.stop;
  const FrequencyResult fr = run_frequencies(dk, {f_res}, po)[0];
  ev.sigma_res = fr.sigma_x;
  ev.sigma_res_stderr = fr.sigma_x_stderr;
  ev.sigma_res_frequency = f_res;
  say(opt.log, fmt::format("{} / {} seed {}: R = {:.4f} ({}), {:.1f} s, {} runs at {} frequencies{}{}", scene,
                           s.name, ev.seed, ev.ratio,
                           smp.vertex > 0 ? fmt::format("read at the vertex, {:.4f} Hz", smp.vertex)
                                          : fmt::format("parabola through the top: {:.4f}", ev.ratio_fit),
                           ev.wall_seconds, ev.runs, ev.frequencies,
                           ev.flown_steps > 0 ? fmt::format(", {:.1f} % of the steps flown",
                                                            100 * ev.flown_steps / ev.particle_steps)
                                              : "",
                           ev.coarse_steps > 0 ? fmt::format(", {:.1f} % of the steps in coarse steps",
                                                             100 * ev.coarse_steps / ev.particle_steps)
                                               : ""));
  return ev;
}

// A stop keeps what finished: a scaled row without its measurement and a row without a seed
// are skipped, the others say how many of their seeds ran.
void mark_stopped(SceneResult& res, size_t seeds) {
  res.stopped = true;
  for (Row& row : res.rows)
    if (row.status == "scaled" && !(row.rate > 0)) {
      row.status = "skipped";
      row.note = "stopped before its scaled measurement finished";
    } else if (row.status == "ok" && row.evals.empty()) {
      row.status = "skipped";
      row.note = "stopped before its first seed finished";
    } else if (row.status == "ok") {  // the rows of one scene can differ by a seed
      row.note += fmt::format("{}stopped after {} of {} seeds", row.note.empty() ? "" : "; ",
                              row.evals.size(), seeds);
    }
}

}  // namespace

std::vector<SceneResult> run_bench(const std::vector<Scene>& scenes, const std::vector<const Solver*>& list,
                                   const Options& opt) {
  const int threads = opt.threads > 0 ? opt.threads : default_threads();
  std::vector<SceneResult> out;
  for (const Scene& sc : scenes) {
    SceneResult res;
    res.scene = sc;
    res.have_reference = load_reference(opt.reference_dir, sc, res.reference, res.reference_note);
    const Design& d = sc.design;
    const BandPeak bare =
        sigma_x0_band_max(d.excitation.band_lo, d.excitation.band_hi, d.structure.natural_frequency,
                          d.structure.damping_ratio, d.excitation.amplitude);
    ScenePlan plan;
    plan.f_res = res.have_reference ? res.reference.resonance_frequency : bare.frequency;
    if (!res.have_reference)
      say(opt.log, fmt::format("{}: {}; errors not measured", sc.name, res.reference_note));
    plan_rows(res, plan, list, opt, threads);

    // A stop (SIGINT, SIGTERM) keeps what finished: the rows hold the seeds done, the scene is
    // marked, and later scenes are not started.
    try {
      for (size_t c = 0; c < list.size(); ++c)
        if (res.rows[c].status == "scaled") {
          check_stop(opt.log);
          measure_scaled(res.rows[c], *list[c], plan.designs[c][0], plan, opt, threads);
        }
      // Full configurations, interleaved: for each seed, every configuration once.
      for (size_t k = 0; k < plan.seeds.size(); ++k)
        for (size_t c = 0; c < list.size(); ++c) {
          if (res.rows[c].status != "ok") continue;
          check_stop(opt.log);
          res.rows[c].evals.push_back(
              evaluate(plan.designs[c][k], *list[c], plan.seeds[k], plan.f_res, opt, threads, sc.name));
        }
    } catch (const StopRequested&) {  // a real SimulationError goes on up
      if (!(opt.log.stop && opt.log.stop->load())) throw;
      mark_stopped(res, plan.seeds.size());
    }

    for (Row& row : res.rows) summarize(row, res, opt.target);
    const bool stopped = res.stopped;
    out.push_back(std::move(res));
    if (stopped) break;
  }
  return out;
}

}  // namespace pdamp::bench
