// pdamp simulate / pdamp sweep: thin drivers over sim/run.h.
#include "app/cli_sim.h"

#include <fmt/format.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <exception>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <memory>
#include <mutex>
#include <nlohmann/json.hpp>
#include <optional>
#include <thread>

#include "app/cli_common.h"
#include "exec/hash.h"
#include "exec/limits.h"
#include "exec/output.h"
#include "exec/runner.h"
#include "report/states.h"
#include "report/vtk.h"
#include "sim/response.h"
#include "sim/run.h"

namespace pdamp::cli {
namespace {

// One run's +- is its batch means (5-period or window/10 batches), which do not see the regimes
// of tens of periods that separate seeds: measured 3 x too small on baseline-16 and 9 x on
// fig9-200 (docs/benchmarks.md). Said wherever such an error is printed.
constexpr const char* kOneRunCaveat =
    "  (+- is the batch-means error of one run, which can be several times smaller than the spread over "
    "seeds; simulation.replicates >= 2 gives an error that includes it)\n";

std::string stderr_basis(int replicates) {
  return replicates > 1 ? "spread over seeds (never below the batch means)" : "batch means of one run";
}

using nlohmann::json;

json impacts_json(const ImpactTally& t) {
  return {{"useful", t.useful},
          {"harmful", t.harmful},
          {"other_wall", t.other_wall},
          {"particle", t.particle},
          {"total", t.total()},
          {"useful_ratio", t.total() ? double(t.useful) / t.total() : 0.0},
          {"harmful_ratio", t.total() ? double(t.harmful) / t.total() : 0.0}};
}

// sigma_x / sigma_x0, or null when the bare response is zero (no excitation): R is then
// undefined, and 0 would read as a perfect damper.
json ratio_json(double sigma, double sigma0) {
  return sigma0 > 0 ? json(sigma / sigma0) : json(nullptr);
}
std::string ratio_text(double sigma, double sigma0, const char* format) {
  return sigma0 > 0 ? fmt::format(fmt::runtime(format), sigma / sigma0) : std::string("n/a");
}

json design_facts(const Design& d, double sigma0_max) {
  const double gap = d.container.length - d.particles.diameter;
  return {{"mass_ratio", mass_ratio(d)},
          {"filling_ratio", filling_ratio(d)},
          {"gap_clearance", gap},
          {"gap_clearance_normalized", sigma0_max > 0 ? gap / sigma0_max : 0.0},
          {"particles", d.particles.count * d.container.units}};
}

struct SimArgs {
  Common common;
  std::optional<double> frequency;
  std::string trace, dump, vtk;
  long trace_every = 0, dump_every = 0, vtk_every = 0;  // 0: the default; the option itself takes >= 1 only
};

struct SweepArgs {
  Common common;
  std::optional<int> points;  // absent: simulation.points; given, it must be in range (0 is no default)
  std::string csv;
  bool resume = false;  // continue from the checkpoint beside --csv
};

// Why a command stopped before it finished, and the exit code that says so.
struct Stopped {
  std::string why;
  int code;
};
Stopped stop_reason(const Deadline& deadline) {
  if (deadline.reached())
    return {fmt::format("--time-limit {} s reached", deadline.seconds()), exit_time_limit};
  return {"interrupted (SIGINT or SIGTERM)", exit_signal};
}

void progress_line(double fraction, const char* what) {
  progress(fmt::format("{} {:5.1f} %", what, 100 * fraction));
}

// The steps of a frequency's runs, summed over its replicates.
struct Steps {
  std::int64_t run = 0, flown = 0, coarse = 0, coarse_rejected = 0;
  double window_periods = 0;  // the replicates' mean
};
Steps steps_of(const FrequencyResult& fr) {
  Steps st;
  for (const RunResult& r : fr.replicates) {
    st.run += r.steps;
    st.flown += r.flown_steps;
    st.coarse += r.coarse_steps;
    st.coarse_rejected += r.coarse_rejected;
    st.window_periods += r.window_periods / static_cast<double>(fr.replicates.size());
  }
  return st;
}

int run_simulate(SimArgs& a) {
  const double time_limit = time_limit_seconds(a.common);
  Design d = load(a.common);
  const double fn = d.structure.natural_frequency;
  const double f = simulate_frequency(d, a.frequency);
  // Output paths are checked before any file is opened, so a bad second path leaves no first file.
  check_outputs(a.common.design_path, {{"--trace", a.trace}, {"--dump", a.dump}});
  check_output_folder("--vtk", a.vtk, {{"--trace", a.trace}, {"--dump", a.dump}});
  check_limits(a.common, d, {f});  // before compile_model allocates anything
  const Model m = naming_design(d, [&] { return compile_model(d, f); });

  std::unique_ptr<AtomicFile> trace, dump;
  std::unique_ptr<opt::VtkSeries> vtk;
  RunControl ctl;
  ctl.stop = &stop_flag();
  if (!a.trace.empty()) {
    trace = std::make_unique<AtomicFile>(a.trace);
    trace->stream() << "t,x,u,F_x\n";
    const long every = a.trace_every > 0 ? a.trace_every : std::max<long>(1, m.steps_per_period / 100);
    ctl.watchers.push_back({every, [&t = *trace](const Model& mm, const State& s) {
                              t.stream() << fmt::format("{:.9g},{:.9g},{:.9g},{:.9g}\n", s.t, s.x,
                                                        mm.a * std::sin(mm.omega * s.t), s.fx);
                            }});
  }
  if (!a.dump.empty()) {
    dump = std::make_unique<AtomicFile>(a.dump);
    const long every = a.dump_every > 0 ? a.dump_every : std::max<long>(1, m.steps_per_period / 20);
    ctl.watchers.push_back(
        {every, [&o = dump->stream()](const Model& mm, const State& s) {
           // LAMMPS text dump: OVITO reads it as is.
           o << "ITEM: TIMESTEP\n" << s.step << "\nITEM: NUMBER OF ATOMS\n" << mm.n << "\n";
           o << "ITEM: BOX BOUNDS ff ff ff\n"
             << fmt::format("{:.9g} {:.9g}\n0 {:.9g}\n0 {:.9g}\n", s.x, s.x + mm.dx, mm.dy, mm.dz);
           o << "ITEM: ATOMS id type x y z vx vy vz radius\n";
           for (int i = 0; i < mm.n; ++i)
             o << fmt::format("{} {} {:.9g} {:.9g} {:.9g} {:.6g} {:.6g} {:.6g} {:.6g}\n", i + 1,
                              mm.unit[i] + 1, s.p[i].x(), s.p[i].y(), s.p[i].z(), s.vel[i].x(), s.vel[i].y(),
                              s.vel[i].z(), mm.radius[i]);
         }});
  }
  if (!a.vtk.empty()) {
    vtk = std::make_unique<opt::VtkSeries>(a.vtk);
    const long every = a.vtk_every > 0 ? a.vtk_every : std::max<long>(1, m.steps_per_period / 20);
    ctl.watchers.push_back({every, [&v = *vtk](const Model& mm, const State& s) { v.frame(mm, s); }});
  }
  ctl.progress = [](double x) { progress_line(x, "simulate"); };

  const int nrep = d.simulation.replicates;
  ParallelOptions po;
  po.threads = a.common.threads;
  po.stop = &stop_flag();
  po.first = &ctl;  // trace, dump and VTK frames follow the first replicate
  std::atomic<int> finished{0};
  po.progress = [&finished](int done, int) { finished.store(done); };
  const Deadline deadline(time_limit, stop_flag());
  std::optional<FrequencyResult> result;
  try {
    result = naming_design(d, [&] { return run_frequencies(d, {f}, po)[0]; });
  } catch (const SimulationError&) {
    if (!stop_flag().load()) throw;
  }
  end_progress();
  if (!result) {
    // The trace and dump temporaries go with their AtomicFiles, the VTK frames with their
    // folder: nothing is written.
    const Stopped st = stop_reason(deadline);
    fmt::print(stderr, "pdamp: simulate {}: {} of {} replicate run(s) finished; nothing written\n", st.why,
               std::min(finished.load(), nrep), nrep);
    return st.code;
  }
  const FrequencyResult& fr = *result;
  if (vtk) vtk->commit();  // first: the one rename that can be refused (files put in the folder meanwhile)
  if (trace) trace->commit();
  if (dump) dump->commit();
  const Steps st = steps_of(fr);
  const std::int64_t steps_run = st.run, steps_flown = st.flown, steps_coarse = st.coarse,
                     coarse_rejected = st.coarse_rejected;
  const double s0 = sigma_x0(f, fn, d.structure.damping_ratio, d.excitation.amplitude);
  std::string outputs = output_flags({{"--trace", a.trace}, {"--dump", a.dump}, {"--vtk", a.vtk}});
  if (a.trace_every > 0 && !a.trace.empty()) outputs += fmt::format(" --trace-every {}", a.trace_every);
  if (a.dump_every > 0 && !a.dump.empty()) outputs += fmt::format(" --dump-every {}", a.dump_every);
  if (a.vtk_every > 0 && !a.vtk.empty()) outputs += fmt::format(" --vtk-every {}", a.vtk_every);
  const std::string repro = reproduce_line("simulate", a.common, fmt::format("--frequency {}{}", f, outputs));
  if (a.common.json) {
    print_json(simulate_json(d, m, fr, repro));
  } else {
    fmt::print("{} at {:.4g} Hz ({} replicate{}, dt {:.3g} s, {} steps each)\n", d.name, f, nrep,
               nrep > 1 ? "s" : "", m.dt, m.total_steps);
    fmt::print("  sigma_x   {:.4e} m  +- {:.2e}\n", fr.sigma_x, fr.sigma_x_stderr);
    if (nrep == 1) fmt::print("{}", kOneRunCaveat);
    fmt::print("  sigma_x0  {:.4e} m  (bare structure, closed form)\n", s0);
    fmt::print("  ratio     {}\n", ratio_text(fr.sigma_x, s0, "{:.4f}"));
    fmt::print("  EME       {:.4f}\n", fr.eme);
    if (const std::string st = states_text(seed_states(fr.replicates)); !st.empty()) fmt::print("{}", st);
    if (fr.unsettled > 0)
      fmt::print(
          "  NOT SETTLED: {} of {} runs still trend at the end of the settling budget "
          "(simulation.settle_periods); sigma_x is not of the steady state\n",
          fr.unsettled, nrep);
    fmt::print("  impacts   {} useful, {} harmful, {} total\n", fr.impacts.useful, fr.impacts.harmful,
               fr.impacts.total());
    fmt::print("  energy ledger closing error {:.2e}\n", fr.energy_balance_error);
    if (m.free_flight)
      fmt::print(
          "  free flight {:.1f} % of the steps (the structure alone)\n",
          steps_run > 0 ? 100.0 * static_cast<double>(steps_flown) / static_cast<double>(steps_run) : 0.0);
    if (m.rest_steps > 1)
      fmt::print(
          "  resting contacts: {:.1f} % of the steps in coarse steps of {} ({} taken back)\n",
          steps_run > 0 ? 100.0 * static_cast<double>(steps_coarse) / static_cast<double>(steps_run) : 0.0,
          m.rest_steps, coarse_rejected);
    fmt::print("  mass ratio {:.4f}, filling ratio {:.4f}, gap clearance {:.4g} mm\n", mass_ratio(d),
               filling_ratio(d), 1e3 * (d.container.length - d.particles.diameter));
    fmt::print("  reproduce: {}\n", repro);
  }
  for (const std::string& f : {a.trace, a.dump, a.vtk})
    if (!f.empty()) fmt::print(a.common.json ? stderr : stdout, "  wrote {}\n", f);
  return 0;
}

// The sweep's identity for its checkpoint (beside --csv): the design as run (the JSON after
// --set and --seed) and the point count, so a checkpoint of another design or another --points
// is refused, not mixed in.
std::string sweep_identity(const Design& d, int points) {
  return fmt::format("sweep\n{}\n{}", d.raw.dump(), points);
}

int run_sweep(SweepArgs& a) {
  const double time_limit = time_limit_seconds(a.common);
  Design d = load(a.common);
  const int points = sweep_points(d, a.points);
  if (a.resume && a.csv.empty())
    throw UsageError("--resume: needs --csv FILE; the checkpoint is kept beside it");
  const std::string ckpt = a.csv.empty() ? "" : a.csv + ".checkpoint";
  check_outputs(a.common.design_path, {{"--csv", a.csv}, {"--csv's checkpoint", ckpt}});
  const std::vector<double> freqs = band_frequencies(d, points);
  check_limits(a.common, d, freqs);
  // Every model compiles before any work, so a design error comes first (as in run_frequencies).
  naming_design(d, [&] {
    for (double f : freqs) (void)compile_model(d, f);
    return 0;
  });

  std::vector<std::optional<FrequencyResult>> done(points);
  int finished = 0;
  if (a.resume && !std::filesystem::exists(ckpt))
    fmt::print(stderr, "pdamp: --resume: no checkpoint {}; the sweep starts from the beginning\n",
               one_line(ckpt));

  // Every (frequency, replicate) goes to the runner (this process's threads, or the MPI ranks)
  // as one batch, behind the checkpoint that answers the runs a stopped sweep finished; a
  // frequency is reduced (frequency_result, in replicate order) once its last replicate is in,
  // so its numbers depend on neither the schedule nor the runner nor a resume.
  std::vector<int> todo(points);
  for (int i = 0; i < points; ++i) todo[i] = i;
  const int reps = d.simulation.replicates;
  std::vector<opt::RunTask> tasks;
  for (int i : todo)
    for (int r = 0; r < reps; ++r) tasks.push_back({&d, freqs[i], r});
  std::vector<std::vector<RunResult>> runs(points, std::vector<RunResult>(reps));
  std::vector<int> have(points, 0);
  const auto t0 = std::chrono::steady_clock::now();
  const Deadline deadline(time_limit, stop_flag());
  std::unique_ptr<opt::Runner> runner = make_runner(a.common);
  opt::JournalInfo info;
  if (!ckpt.empty()) {
    try {
      runner = opt::with_journal(std::move(runner), ckpt, sweep_identity(d, points), a.resume, &info);
    } catch (const std::runtime_error& e) {
      throw UsageError(one_line(fmt::format("{}; delete it to start over", e.what())));
    }
    if (info.held > 0)
      fmt::print(stderr, "pdamp: --resume: {} of {} simulations from {}\n", info.held, tasks.size(),
                 one_line(ckpt));
  }
  try {
    naming_design(d, [&] {
      return runner->run(tasks, &stop_flag(), [&](size_t t, const RunResult& r) {
        const int i = todo[t / reps];
        runs[i][t % reps] = r;
        if (++have[i] < reps) return;
        done[i] = frequency_result(d, freqs[i], std::move(runs[i]));
        ++finished;
        progress_line(double(finished) / points, "sweep");
      });
    });
  } catch (const SimulationError&) {
    // A stop abandons the runs in flight (StoppedError); any other error is the sweep's.
    if (!stop_flag().load()) throw;
  }
  const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  runner.reset();  // closes the checkpoint
  end_progress();
  const bool kept = info.reused + info.appended > 0;
  if (!ckpt.empty() && !kept) std::remove(ckpt.c_str());  // it holds no run

  if (finished < points) {
    const Stopped st = stop_reason(deadline);
    end_progress();
    fmt::print(stderr, "pdamp: sweep {} after {:.1f} s: {} of {} frequencies finished; {}\n", st.why, wall,
               finished, points,
               ckpt.empty() ? std::string("nothing written (give --csv FILE to keep a checkpoint)")
               : kept
                   ? one_line(fmt::format("their simulations are kept in {}; the same command with --resume "
                                          "continues",
                                          ckpt))
                   : std::string("nothing written"));
    return st.code;
  }
  std::vector<FrequencyResult> results;
  results.reserve(points);
  for (auto& p : done) results.push_back(std::move(*p));
  SweepResult s = summarize(d, std::move(results));
  s.wall_seconds = wall;
  const std::string repro = reproduce_line(
      "sweep", a.common, fmt::format("--points {}{}", points, output_flags({{"--csv", a.csv}})));
  if (!a.csv.empty()) {
    std::string out = "frequency_hz,sigma_x_m,sigma_x_stderr_m,sigma_x0_m,ratio,eme,useful,harmful,total\n";
    for (const FrequencyResult& p : s.points)
      out += fmt::format("{:.9g},{:.9g},{:.9g},{:.9g},{},{:.9g},{},{},{}\n", p.frequency, p.sigma_x,
                         p.sigma_x_stderr, p.sigma_x0,
                         p.sigma_x0 > 0 ? fmt::format("{:.9g}", p.sigma_x / p.sigma_x0) : "", p.eme,
                         p.impacts.useful, p.impacts.harmful, p.impacts.total());
    write_file_atomic(a.csv, out);
    std::remove(ckpt.c_str());  // the answer is in place; the checkpoint has served
  }
  int unsettled = 0;
  for (const FrequencyResult& p : s.points) unsettled += p.unsettled;
  if (a.common.json) {
    print_json(sweep_json(d, s, repro));
  } else {
    fmt::print("{}: sweep of {} points over [{:.4g}, {:.4g}] Hz, {} replicate(s) each\n", d.name, points,
               d.excitation.band_lo, d.excitation.band_hi, d.simulation.replicates);
    fmt::print("  {:>10} {:>12} {:>10} {:>12} {:>8} {:>8}\n", "f [Hz]", "sigma_x [m]", "+-", "sigma_x0 [m]",
               "ratio", "EME");
    for (const FrequencyResult& p : s.points)
      fmt::print("  {:>10.4f} {:>12.4e} {:>10.2e} {:>12.4e} {:>8} {:>8.4f}\n", p.frequency, p.sigma_x,
                 p.sigma_x_stderr, p.sigma_x0, ratio_text(p.sigma_x, p.sigma_x0, "{:.4f}"), p.eme);
    if (s.sigma_x0_max > 0)
      fmt::print(
          "  R = max sigma_x / max sigma_x0 = {:.4f} +- {:.4f} (peak at {:.4g} Hz; bare peak {:.4e} m at "
          "{:.4g} Hz)\n",
          s.ratio, s.ratio_stderr, s.peak_frequency, s.sigma_x0_max, s.sigma_x0_peak_frequency);
    else
      fmt::print("  R undefined: the bare structure does not move (excitation.amplitude = 0)\n");
    if (d.simulation.replicates == 1) fmt::print("{}", kOneRunCaveat);
    if (unsettled > 0)
      fmt::print(
          "  NOT SETTLED: {} run(s) still trend at the end of the settling budget "
          "(simulation.settle_periods)\n",
          unsettled);
    fmt::print("  wall time {:.2f} s; reproduce: {}\n", s.wall_seconds, repro);
  }
  if (!a.csv.empty()) fmt::print(a.common.json ? stderr : stdout, "  wrote {}\n", a.csv);
  return 0;
}

}  // namespace

double simulate_frequency(const Design& d, std::optional<double> frequency) {
  const BandPeak peak =
      sigma_x0_band_max(d.excitation.band_lo, d.excitation.band_hi, d.structure.natural_frequency,
                        d.structure.damping_ratio, d.excitation.amplitude);
  const double f = frequency.value_or(peak.frequency);
  if (!std::isfinite(f) || f <= 0)
    throw UsageError(fmt::format("--frequency: must be a positive frequency in Hz (got {})", f));
  if (f < d.excitation.band_lo * (1 - 1e-12) || f > d.excitation.band_hi * (1 + 1e-12))
    throw UsageError(fmt::format("--frequency: must lie in the design's band [{:.6g}, {:.6g}] Hz (got {})",
                                 d.excitation.band_lo, d.excitation.band_hi, f));
  return f;
}

int sweep_points(const Design& d, std::optional<int> points) {
  const int n = points.value_or(d.simulation.points);
  if (n < 1 || n > 10000) throw UsageError(fmt::format("--points: must be in [1, 10000] (got {})", n));
  return n;
}

json simulate_json(const Design& d, const Model& m, const FrequencyResult& fr, const std::string& repro) {
  const double f = fr.frequency;
  const double s0 =
      sigma_x0(f, d.structure.natural_frequency, d.structure.damping_ratio, d.excitation.amplitude);
  const BandPeak peak =
      sigma_x0_band_max(d.excitation.band_lo, d.excitation.band_hi, d.structure.natural_frequency,
                        d.structure.damping_ratio, d.excitation.amplitude);
  const int nrep = d.simulation.replicates;
  const Steps st = steps_of(fr);
  json j = {{"design", d.name},
            {"frequency_hz", f},
            {"sigma_x", fr.sigma_x},
            {"sigma_x_stderr", fr.sigma_x_stderr},
            {"sigma_x0", s0},
            {"ratio", ratio_json(fr.sigma_x, s0)},
            {"eme", fr.eme},
            {"impacts", impacts_json(fr.impacts)},
            {"energy_balance_error", fr.energy_balance_error},
            {"max_overlap_ratio", fr.max_overlap},
            {"replicates", nrep},
            {"dt", m.dt},
            {"steps", st.run},
            {"flown_steps", st.flown},
            {"coarse_steps", st.coarse},
            {"coarse_rejected", st.coarse_rejected},
            {"window_periods", st.window_periods},
            {"settled", fr.unsettled == 0},
            {"unsettled_runs", fr.unsettled},
            {"stderr_basis", stderr_basis(nrep)},
            {"reproduce", repro}};
  json seeds = json::array(), energy = json::array(), runs = json::array();
  for (const RunResult& r : fr.replicates) {
    seeds.push_back(r.seed);
    // Per seed: the spread over seeds is part of the answer (docs/model.md section 3), and the batch
    // sigmas show whether the within-run error sees the fluctuations the seeds do.
    runs.push_back({{"seed", r.seed},
                    {"sigma_x", r.sigma_x},
                    {"sigma_x_stderr", r.sigma_x_stderr},
                    {"window_periods", r.window_periods},
                    {"settled", r.settled},
                    {"settle_periods", r.settle_periods},
                    {"flown_steps", r.flown_steps},
                    {"coarse_steps", r.coarse_steps},
                    {"batch_sigma", r.batch_sigma}});
    energy.push_back({{"base_work", r.energy.base_work},
                      {"structure_damping", r.energy.structure_damping},
                      {"contact_damping", r.energy.contact_damping},
                      {"friction", r.energy.friction},
                      {"stored_change", r.energy.stored_change},
                      {"closing_error", r.energy.closing_error()}});
  }
  j["seeds"] = seeds;
  j["energy"] = energy;
  j["runs"] = runs;
  j["states"] = states_json(seed_states(fr.replicates));
  j.update(design_facts(d, peak.sigma));
  return j;
}

json sweep_json(const Design& d, const SweepResult& s, const std::string& repro) {
  int unsettled = 0;
  for (const FrequencyResult& p : s.points) unsettled += p.unsettled;
  json pts = json::array();
  for (const FrequencyResult& p : s.points)
    pts.push_back({{"frequency_hz", p.frequency},
                   {"sigma_x", p.sigma_x},
                   {"sigma_x_stderr", p.sigma_x_stderr},
                   {"sigma_x0", p.sigma_x0},
                   {"ratio", ratio_json(p.sigma_x, p.sigma_x0)},
                   {"eme", p.eme},
                   {"impacts", impacts_json(p.impacts)},
                   {"energy_balance_error", p.energy_balance_error},
                   {"settled", p.unsettled == 0}});
  json j = {{"design", d.name},
            {"ratio", s.sigma_x0_max > 0 ? json(s.ratio) : json(nullptr)},
            {"ratio_stderr", s.sigma_x0_max > 0 ? json(s.ratio_stderr) : json(nullptr)},
            {"peak_frequency_hz", s.peak_frequency},
            {"settled", unsettled == 0},
            {"sigma_x0_max", s.sigma_x0_max},
            {"sigma_x0_peak_frequency_hz", s.sigma_x0_peak_frequency},
            {"points", pts},
            {"replicates", d.simulation.replicates},
            {"stderr_basis", stderr_basis(d.simulation.replicates)},
            {"seed", d.simulation.seed},
            {"wall_seconds", s.wall_seconds},
            {"reproduce", repro}};
  j.update(design_facts(d, s.sigma_x0_max));
  return j;
}

void add_sim_commands(CLI::App& app, std::vector<std::function<int()>>& runners,
                      const RunnerFactory& runner_factory) {
  auto sim = std::make_shared<SimArgs>();
  CLI::App* s = app.add_subcommand("simulate", "Simulate one excitation frequency");
  add_common(s, sim->common);
  sim->common.runner_factory = runner_factory;
  add_run_limits(s, sim->common);
  s->add_option("--frequency", sim->frequency,
                "Excitation frequency [Hz] (default: the bare structure's peak)")
      ->check(nonempty);
  s->add_option("--trace", sim->trace, "CSV time history of t, x, u, F_x")->check(nonempty);
  s->add_option("--trace-every", sim->trace_every, "Steps between trace rows (default: 100 per period)")
      ->check(nonempty)
      ->check(in_range(1, 1000000000));
  s->add_option("--dump", sim->dump, "Particle trajectories, LAMMPS text dump format")->check(nonempty);
  s->add_option("--dump-every", sim->dump_every, "Steps between dump frames (default: 20 per period)")
      ->check(nonempty)
      ->check(in_range(1, 1000000000));
  s->add_option("--vtk", sim->vtk,
                "Particle frames for ParaView: a folder (absent or empty) of VTK .vtp files and .pvd "
                "collections")
      ->check(nonempty);
  s->add_option("--vtk-every", sim->vtk_every, "Steps between VTK frames (default: 20 per period)")
      ->check(nonempty)
      ->check(in_range(1, 1000000000));
  runners.push_back([s, sim] { return s->parsed() ? run_simulate(*sim) : -1; });

  auto sw = std::make_shared<SweepArgs>();
  CLI::App* w = app.add_subcommand("sweep", "Sweep the design's frequency band: sigma_x(f), sigma_x0(f), R");
  add_common(w, sw->common);
  sw->common.runner_factory = runner_factory;
  add_run_limits(w, sw->common);
  w->add_option("--points", sw->points, "Frequency points (default: simulation.points)")->check(nonempty);
  w->add_option("--csv", sw->csv, "Write the curve as CSV (and, while it runs, a checkpoint CSV.checkpoint)")
      ->check(nonempty);
  w->add_flag("--resume", sw->resume,
              "Continue from the checkpoint of an interrupted sweep with the same --csv");
  runners.push_back([w, sw] { return w->parsed() ? run_sweep(*sw) : -1; });
}

}  // namespace pdamp::cli
