// pdamp bench: a thin driver over bench/bench.h.
#include "app/cli_bench.h"

#include <fmt/format.h>

#include <algorithm>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <memory>

#include "app/cli_common.h"
#include "bench/bench.h"
#include "bench/memory.h"
#include "bench/soak.h"
#include "bench/stress.h"
#include "exec/output.h"
#include "exec/runner.h"
#include "sim/run.h"

namespace pdamp::cli {
namespace {

using nlohmann::json;
namespace fs = std::filesystem;

struct BenchArgs {
  std::vector<std::string> scenes, solvers, sets, pool, pool_as;
  std::string scene_dir, reference_dir, csv, plot, peer;
  int seeds = 0;  // 0: 3, or 2 with --quick
  std::uint64_t seed_base = 1;
  int threads = 0;
  double max_seconds = 0;  // 0: 600, or 60 with --quick
  double target = 0.01;
  bool json = false, quick = false, list = false, make_reference = false, stress = false;
  int soak = 0;                 // random designs of the soak (bench/soak.h)
  std::uint64_t soak_seed = 1;  // --seed
  bool seed_given = false, memory = false;
  int extend_reference = 0;        // seeds to add at every point of each scene's reference
  std::vector<double> extend_at;   // ... or at these of its points only
  std::vector<double> add_points;  // ... or at these new points (their first seeds)
  // Reference plan.
  bench::ReferencePlan plan;
  // Peer.
  std::string peer_dir, lmp = "lmp";
  double peer_duration = 0;  // 0: 2 s, or 0.5 s with --quick
  int peer_repeats = 0;      // 0: 2, or 1 with --quick
};

// References sit in bench/reference; a scene folder named with --scenes keeps its own in
// SCENES/reference.
std::string reference_dir_for(const BenchArgs& a, const std::string& scene_dir) {
  return a.scene_dir.empty() ? bench::default_reference_dir() : (fs::path(scene_dir) / "reference").string();
}

void progress(const std::string& s) {
  fmt::print(stderr, "bench: {}\n", s);
}

// "9.7 Hz 48, 9.75 Hz 48 -> 50, ...": each point's seeds, and what an extension made of them.
std::string seeds_change(const bench::Reference& was, const bench::Reference& now) {
  std::vector<std::string> each;
  for (const bench::ReferencePoint& p : now.points) {
    const auto q = std::find_if(was.points.begin(), was.points.end(),
                                [&](const bench::ReferencePoint& w) { return w.frequency == p.frequency; });
    const int a = q == was.points.end() ? 0 : q->seeds, b = p.seeds;
    each.push_back(a == b ? fmt::format("{:.4g} Hz {}", p.frequency, b)
                          : fmt::format("{:.4g} Hz {} -> {}", p.frequency, a, b));
  }
  return fmt::format("{}", fmt::join(each, ", "));
}

// --extend-reference N: N more seeds at every point of each scene's reference, through a
// journal beside it (NAME.json.checkpoint), so that a stopped run loses only the runs in progress
// and the same command resumes; the reference is rewritten once every run has finished.
int extend_references(const BenchArgs& a, const std::vector<bench::Scene>& scenes,
                      const std::string& ref_dir) {
  const auto file_of = [&](const bench::Scene& s) {
    return (fs::path(ref_dir) / (s.name + ".json")).string();
  };
  std::vector<bench::Reference> refs(scenes.size());
  for (size_t i = 0; i < scenes.size(); ++i) {  // every reference readable before any work
    std::string why;
    if (!bench::load_reference(ref_dir, scenes[i], refs[i], why))
      throw UsageError("--extend-reference: " + why);
    for (const bench::ReferencePoint& p : refs[i].points)
      if (p.seeds < 2)
        throw UsageError(
            fmt::format("--extend-reference: {}: the point at {} Hz has {} seed(s); 2 or more are "
                        "needed to pool",
                        file_of(scenes[i]), p.frequency, p.seeds));
    try {  // the frequencies of --extend-at, checked against every scene before any runs
      bench::extension_tasks(refs[i], scenes[i].design, 1, a.extend_at);
    } catch (const std::invalid_argument& e) {
      throw UsageError(fmt::format("--extend-at: {}: {}", file_of(scenes[i]), e.what()));
    }
    try {  // ... and those of --add-point
      refs[i] = bench::with_new_points(refs[i], scenes[i].design, a.add_points);
    } catch (const std::invalid_argument& e) {
      throw UsageError(fmt::format("--add-point: {}: {}", file_of(scenes[i]), e.what()));
    }
    check_output("--reference-dir", file_of(scenes[i]));
  }
  for (size_t i = 0; i < scenes.size(); ++i) {
    const bench::Scene& s = scenes[i];
    const bench::Reference& ref = refs[i];
    const fs::path p = file_of(s);
    const Design d = naming_design(s.design, [&] { return bench::reference_measure_design(s, ref); });
    // Settings the physics fingerprint leaves out (the bench sets them) but a run depends on.
    if (!ref.measure_settings.is_null() && ref.measure_settings != bench::measurement_settings(d))
      throw UsageError(
          fmt::format("--extend-reference: {}: its runs were made with simulation settings {}, the "
                      "scene now gives {}",
                      p.string(), ref.measure_settings.dump(), bench::measurement_settings(d).dump()));
    const std::vector<double>& only = a.add_points.empty() ? a.extend_at : a.add_points;
    const std::vector<opt::RunTask> tasks = bench::extension_tasks(ref, d, a.extend_reference, only);
    const size_t points = tasks.size() / static_cast<size_t>(a.extend_reference);
    const std::string at =
        !a.add_points.empty() ? fmt::format(" --add-point {}", fmt::join(a.add_points, " "))
        : a.extend_at.empty() ? ""
                              : fmt::format(" --extend-at {}", fmt::join(a.extend_at, " "));
    const std::string journal = p.string() + ".checkpoint";
    opt::JournalInfo info;
    std::unique_ptr<opt::Runner> runner;
    try {
      runner =
          opt::with_journal(opt::local_runner(a.threads), journal,
                            fmt::format("extend-reference\n{}\n{} {} {} {}{}", d.raw.dump(), ref.integrator,
                                        ref.steps_per_contact, ref.periods, ref.transient_periods, at),
                            true, &info);
    } catch (const std::runtime_error& e) {
      throw UsageError(
          fmt::format("--extend-reference: {}; remove it to start the extension again", one_line(e.what())));
    }
    progress(
        fmt::format("{}: {} more seed(s) at each of {} point(s): {} runs of {} periods ({} at {} steps per "
                    "contact), checkpoint {} (stopped, it keeps the finished runs; the same command resumes)",
                    s.name, a.extend_reference, points, tasks.size(), ref.periods, ref.integrator,
                    ref.steps_per_contact, journal));
    size_t finished = 0;
    std::vector<RunResult> results;
    try {
      results = runner->run(tasks, &stop_flag(), [&](size_t k, const RunResult& r) {
        progress(fmt::format("{}: {:.4g} Hz, replicate {}: sigma_x = {:.4e} m, {:.0f} s ({} / {})", s.name,
                             tasks[k].frequency, tasks[k].replicate, r.sigma_x, r.wall_seconds, ++finished,
                             tasks.size()));
      });
    } catch (const StopRequested&) {
      // Not main's "nothing written": the checkpoint holds the finished runs, the reference is as it was.
      fmt::print(stderr,
                 "pdamp: stopped by a signal; {} untouched, {} of {} runs kept in {} (the same command "
                 "resumes)\n",
                 p.string(), finished, tasks.size(), journal);
      return exit_signal;
    }
    const std::string cmd =
        fmt::format("pdamp bench --extend-reference {}{} --scene {}", a.extend_reference, at, s.name);
    const bench::Reference r = bench::extended(ref, tasks, results, cmd);
    write_file_atomic(p.string(), bench::to_json(r).dump(2) + "\n");
    runner.reset();  // closes the journal
    std::error_code ec;
    fs::remove(journal, ec);
    fmt::print(
        "{}: R_ref = {:.4f} +- {:.4f} ({:.2f} %) at {:.4g} Hz, was {:.4f} +- {:.4f} ({:.2f} %); seeds {}; {} "
        "run(s) from the journal; {:.0f} s of runs -> {}\n",
        s.name, r.ratio, r.ratio_stderr, 100 * r.ratio_stderr / r.ratio, r.resonance_frequency, ref.ratio,
        ref.ratio_stderr, 100 * ref.ratio_stderr / ref.ratio, seeds_change(ref, r), info.reused,
        r.extensions.back().run_seconds, p.string());
  }
  return 0;
}

// --soak N: N random valid designs, each a few periods under the stress watcher.
int run_soak(const BenchArgs& a) {
  const std::vector<stress::Case> cases = soak::designs(a.soak_seed, a.soak);
  progress(fmt::format("soak: {} random designs, seed {}, {} thread(s)", cases.size(), a.soak_seed,
                       a.threads > 0 ? a.threads : default_threads()));
  const auto t0 = std::chrono::steady_clock::now();
  const std::vector<stress::Outcome> out = stress::run_all(cases, a.threads, &stop_flag());
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  if (stop_flag().load()) throw SimulationError("stopped before the soak finished");
  const soak::Summary s = soak::summarise(cases, out, seconds);
  if (a.json)
    print_json(soak::to_json(cases, out, a.soak_seed, seconds));
  else
    fmt::print("{}", soak::table(cases, out, a.soak_seed, seconds));
  if (s.failures > 0)
    fmt::print(stderr, "pdamp: bench --soak: {} of {} designs unsound\n", s.failures, s.designs);
  return s.failures > 0 ? 1 : 0;
}

// --memory: peak resident memory of `pdamp simulate` children against the estimate.
int run_memory(const BenchArgs& a) {
  std::error_code ec;
  const std::string exe = fs::read_symlink("/proc/self/exe", ec).string();
  if (ec)
    throw UsageError("--memory: the binary's own path (/proc/self/exe) cannot be read: " + ec.message());
  const std::vector<memory::Case> cases = memory::cases();
  const memory::Child fl = memory::floor(exe);
  std::vector<memory::Outcome> out;
  for (const memory::Case& c : cases) {
    progress(fmt::format("memory: {}", c.name));
    out.push_back(memory::measure(c, exe));
    if (stop_flag().load()) throw SimulationError("stopped before the memory runs finished");
  }
  if (a.json)
    print_json(memory::to_json(cases, out, fl));
  else
    fmt::print("{}", memory::table(cases, out, fl));
  const bool bad =
      std::any_of(out.begin(), out.end(), [](const memory::Outcome& o) { return !o.error.empty(); });
  return bad ? 1 : 0;
}

int run_bench(BenchArgs& a) {
  const std::string dir = a.scene_dir.empty() ? bench::default_scene_dir() : a.scene_dir;
  if (a.pool.empty() && !a.pool_as.empty())
    throw UsageError("--pool-as: renames rows of --pool's files only");
  if (a.list) {
    fmt::print("scenes in {}:\n", dir);
    for (const std::string& n : bench::scene_names(dir)) fmt::print("  {}\n", n);
    fmt::print("solvers:\n");
    size_t w = 0;
    for (const bench::Solver& s : bench::solvers()) w = std::max(w, s.name.size());
    for (const bench::Solver& s : bench::solvers())
      fmt::print("  {:<{}} {}{}\n", s.name, w, s.summary, s.on_request ? " (run only when named)" : "");
    fmt::print("early stop (simulation.target_stderr) in this build: {}\n",
               bench::early_stop_available() ? "yes" : "no");
    return 0;
  }
  if (!a.peer.empty() && a.peer != "lammps")
    throw UsageError(fmt::format("--peer: only 'lammps' is known (got {})", a.peer));
  check_outputs("", {{"--csv", a.csv}, {"--plot", a.plot}});
  if (!a.plot.empty() && !a.plot.ends_with(".svg") && !a.plot.ends_with(".png"))
    throw UsageError(fmt::format("--plot: {}: must end in .svg or .png", a.plot));

  if (a.soak > 0 || a.memory) {
    const char* mode = a.soak > 0 ? "--soak" : "--memory";
    if (!a.scenes.empty() || !a.solvers.empty() || !a.peer.empty() || a.make_reference || !a.plot.empty() ||
        !a.csv.empty() || a.stress || (a.soak > 0 && a.memory))
      throw UsageError(fmt::format(
          "{}: runs alone (no --scene, --solver, --peer, --make-reference, --plot, --csv, --stress{})", mode,
          a.soak > 0 ? ", --memory" : ""));
    if (a.soak > 0) return run_soak(a);
    return run_memory(a);
  }
  if (a.seed_given) throw UsageError("--seed: the soak's seed, only with --soak N");

  if (a.stress) {
    if (!a.scenes.empty() || !a.solvers.empty() || !a.peer.empty() || a.make_reference || !a.plot.empty())
      throw UsageError(
          "--stress: runs the stress sweep alone (no --scene, --solver, --peer, --make-reference, --plot)");
    const std::vector<stress::Case> cases = a.quick ? stress::suite() : stress::sweep();
    progress(fmt::format("stress: {} cases ({}), {} thread(s)", cases.size(),
                         a.quick ? "the test suite's" : "the sweep",
                         a.threads > 0 ? a.threads : default_threads()));
    const std::vector<stress::Outcome> out = stress::run_all(cases, a.threads, &stop_flag());
    if (stop_flag().load()) throw SimulationError("stopped before the stress sweep finished");
    if (!a.csv.empty()) write_file_atomic(a.csv, stress::to_csv(cases, out));
    int bad = 0;
    for (size_t i = 0; i < cases.size(); ++i) bad += !out[i].sound(cases[i]);
    if (a.json)
      print_json(stress::to_json(cases, out));
    else
      fmt::print("{}", stress::table(cases, out));
    if (bad > 0) fmt::print(stderr, "pdamp: bench --stress: {} of {} cases unsound\n", bad, cases.size());
    return bad > 0 ? 1 : 0;
  }

  if (!a.pool.empty()) {
    if (!a.scenes.empty() || !a.solvers.empty() || !a.peer.empty() || a.make_reference ||
        a.extend_reference > 0 || !a.sets.empty())
      throw UsageError(
          "--pool: pools the files alone (no --scene, --solver, --set, --peer or reference making)");
    std::vector<bench::PooledFile> files;
    for (const std::string& f : a.pool) {
      std::ifstream in(f);
      if (!in) throw UsageError(fmt::format("--pool: {}: cannot be read", f));
      try {
        files.push_back({f, json::parse(in)});
      } catch (const std::exception& e) {
        throw UsageError(fmt::format("--pool: {}: {}", f, one_line(e.what())));
      }
    }
    // Wall times on different thread counts do not average: --threads, or else the first file's
    // count, times the rows (bench::pool notes where seeds on another count were left out).
    const int threads = a.threads > 0 ? a.threads : files.front().json.value("threads", 0);
    bench::Options o;
    o.target = a.target;
    o.threads = threads;
    o.reference_dir = a.reference_dir.empty() ? reference_dir_for(a, dir) : a.reference_dir;
    std::map<std::string, std::string> as;
    for (const std::string& p : a.pool_as) {
      const auto eq = p.find('=');
      if (eq == std::string::npos || eq == 0 || eq + 1 == p.size())
        throw UsageError(
            fmt::format("--pool-as: {}: expected OLD=NEW, a configuration's old and new names", p));
      if (!as.emplace(p.substr(0, eq), p.substr(eq + 1)).second)
        throw UsageError(fmt::format("--pool-as: {} is renamed twice", p.substr(0, eq)));
    }
    std::vector<bench::SceneResult> r;
    try {
      r = bench::pool(files, dir, o, as);
    } catch (const std::runtime_error& e) {
      throw UsageError("--pool: " + one_line(e.what()));
    }
    o.seeds = 0;
    for (const bench::SceneResult& sr : r)
      for (const bench::Row& row : sr.rows) o.seeds = std::max(o.seeds, static_cast<int>(row.evals.size()));
    if (!a.csv.empty()) write_file_atomic(a.csv, bench::to_csv(r));
    if (!a.plot.empty()) bench::plot(r, a.plot);
    if (a.json) {
      json j = bench::to_json(r, o);
      j["pooled_from"] = a.pool;
      j.erase("seed_base");
      j.erase("max_seconds");
      print_json(j);
    } else {
      fmt::print("{}", bench::table(r, o));
      const std::string f = bench::speed_factors(r, "default", "paper");
      if (!f.empty()) fmt::print("\nspeed factors:\n{}", f);
    }
    return 0;
  }

  std::vector<Override> ov;
  for (const std::string& s : a.sets) ov.push_back(parse_override(s));
  const bool peer_only = !a.peer.empty() && a.scenes.empty() && a.solvers.empty() && !a.make_reference;
  std::vector<std::string> names = a.scenes;
  if (names.empty()) {
    if (a.quick)
      names = {"single-nograv", "baseline-16"};
    else
      names = bench::scene_names(dir);
  }
  std::vector<bench::Scene> scenes;
  if (!peer_only)
    for (const std::string& n : names) scenes.push_back(bench::load_scene(n, dir, ov));
  const std::string ref_dir = a.reference_dir.empty() ? reference_dir_for(a, dir) : a.reference_dir;
  bench::ProgressSink log{progress, &stop_flag()};

  if (a.make_reference) {
    std::error_code ec;
    fs::create_directories(ref_dir, ec);  // bench/reference on the first make; an error shows in check_output
    for (const bench::Scene& s : scenes) {
      const fs::path p = fs::path(ref_dir) / (s.name + ".json");
      check_output("--reference-dir", p.string());
    }
    for (const bench::Scene& s : scenes) {
      bench::Reference r =
          naming_design(s.design, [&] { return bench::make_reference(s, a.plan, a.threads, log); });
      std::string cmd = fmt::format(
          "pdamp bench --make-reference --scene {} --ref-seeds {} --ref-periods {} "
          "--ref-transient {} --ref-fine-points {} --ref-integrator {} --ref-budget {}",
          s.name, a.plan.seeds, a.plan.periods, a.plan.transient_periods, a.plan.fine_points,
          a.plan.integrator, a.plan.budget_seconds);
      if (a.plan.check_periods > 0) cmd += fmt::format(" --ref-check-periods {}", a.plan.check_periods);
      cmd += fmt::format(
          " --ref-locate-periods {} --ref-locate-points {} --ref-locate-seeds {} --ref-resolutions {}",
          a.plan.locate_periods, a.plan.locate_points, a.plan.locate_seeds,
          fmt::join(a.plan.check_resolutions, " "));
      if (!a.plan.stat_check) cmd += " --ref-no-half-step";
      if (!a.plan.frequencies.empty())
        cmd += fmt::format(" --ref-frequencies {}", fmt::join(a.plan.frequencies, " "));
      for (const std::string& o : a.sets) cmd += fmt::format(" --set '{}'", o);
      r.command = cmd;
      const fs::path p = fs::path(ref_dir) / (s.name + ".json");
      write_file_atomic(p.string(), bench::to_json(r).dump(2) + "\n");
      fmt::print(
          "{}: R_ref = {:.4f} +- {:.4f} at {:.4g} Hz; sigma_x = {:.4e} m +- {:.2e}; {} at {} steps per "
          "contact; "
          "{:.0f} CPU s -> {}\n  {}\n",
          s.name, r.ratio, r.ratio_stderr, r.resonance_frequency, r.sigma_res, r.sigma_res_stderr,
          r.integrator, r.steps_per_contact, r.cpu_seconds, p.string(), r.how);
    }
    return 0;
  }

  if (a.extend_reference > 0) return extend_references(a, scenes, ref_dir);

  json out = json::object();
  bool stopped = false;
  bench::Options o;
  o.seeds = a.seeds > 0 ? a.seeds : (a.quick ? 2 : 3);
  o.seed_base = a.seed_base;
  o.threads = a.threads;
  o.max_seconds = a.max_seconds > 0 ? a.max_seconds : (a.quick ? 60 : 600);
  o.target = a.target;
  o.reference_dir = ref_dir;
  o.log = log;
  if (!peer_only) {
    std::vector<const bench::Solver*> list;
    if (a.solvers.empty())
      for (const bench::Solver& s : bench::solvers())
        if (!s.on_request) list.push_back(&s);
    for (const std::string& n : a.solvers) {
      const bench::Solver* s = bench::find_solver(n);
      if (!s) {
        std::string known;
        for (const bench::Solver& k : bench::solvers()) known += (known.empty() ? "" : ", ") + k.name;
        throw UsageError(fmt::format("--solver: unknown configuration {} (known: {})", n, known));
      }
      list.push_back(s);
    }
    const std::vector<bench::SceneResult> r = bench::run_bench(scenes, list, o);
    stopped = std::any_of(r.begin(), r.end(), [](const bench::SceneResult& x) { return x.stopped; });
    // A stopped bench prints what finished, marked so (its seeds pool: each evaluation is whole),
    // but writes no CSV or pictures that would look like the whole run's.
    if (!stopped && !a.csv.empty()) write_file_atomic(a.csv, bench::to_csv(r));
    if (!stopped && !a.plot.empty()) bench::plot(r, a.plot);
    if (a.json) {
      out = bench::to_json(r, o);
      if (stopped) out["stopped"] = true;
    } else {
      fmt::print("{}", bench::table(r, o));
      const std::string f = bench::speed_factors(r, "default", "paper");
      if (!f.empty()) fmt::print("\nspeed factors:\n{}", f);
    }
    if (stopped)
      fmt::print(stderr, "pdamp: bench stopped by a signal: the table holds the seeds that finished{}{}{}\n",
                 a.json ? " (\"stopped\": true in the JSON)" : "",
                 r.size() < scenes.size()
                     ? fmt::format("; {} later scene(s) not run", scenes.size() - r.size())
                     : "",
                 a.csv.empty() && a.plot.empty() ? "" : "; --csv and --plot not written");
  }
  if (!a.peer.empty() && !stopped) {
    bench::PeerOptions po;
    po.peer_dir = a.peer_dir.empty() ? bench::default_peer_dir() : a.peer_dir;
    po.lmp = a.lmp;
    po.duration = a.peer_duration > 0 ? a.peer_duration : (a.quick ? 0.5 : 2.0);
    po.repeats = a.peer_repeats > 0 ? a.peer_repeats : (a.quick ? 1 : 2);
    po.log = log;
    const std::string why = bench::peer_unavailable(po);
    if (!why.empty()) {
      if (a.json)
        out["peer"] = {{"peer", "lammps"}, {"skipped", why}};
      else
        fmt::print("\nLAMMPS peer skipped: {}\n", why);
    } else {
      const auto r = bench::run_lammps_peer(po);
      if (a.json)
        out["peer"] = bench::to_json(r, po);
      else
        fmt::print(
            "\nLAMMPS peer ({}), one core each, dt = {} s, {} s simulated, best of {}; the same spheres "
            "(gen_scene.py's positions.csv) in both:\n{}",
            po.peer_dir, po.dt, po.duration, po.repeats, bench::peer_table(r));
    }
  }
  if (a.json) print_json(out);
  return stopped ? exit_signal : 0;
}

}  // namespace

void add_bench_commands(CLI::App& app, std::vector<std::function<int()>>& runners) {
  auto a = std::make_shared<BenchArgs>();
  CLI::App* b = app.add_subcommand(
      "bench", "Benchmark: run time against the error of R per scene and solver; LAMMPS peer");
  b->add_option("--scene", a->scenes,
                "Scene name in the scene folder, or a design file (repeatable; default: all)");
  b->add_option("--solver", a->solvers, "Solver configuration (repeatable; default: all; --list shows them)");
  b->add_option("--seeds", a->seeds,
                "Evaluations per configuration, each on its own seed (default 3; --quick 2)")
      ->check(in_range(1, 1000));
  b->add_option("--seed-base", a->seed_base, "First seed (default 1)")->check(in_range(0, 0x1p40));
  b->add_option("--threads", a->threads,
                "Worker threads (default: all cores); with --pool, the count whose wall times the rows "
                "take (default: the first file's)")
      ->check(in_range(0, 4096));
  b->add_option(
       "--max-seconds", a->max_seconds,
       "Longest estimated evaluation run in full; beyond it a fixed-work configuration is scaled, another "
       "skipped (default 600; --quick 60)")
      ->check(in_range(1.0, 1e7));
  b->add_option("--target", a->target, "Accuracy target in R, relative (default 0.01)")
      ->check(in_range(1e-6, 1.0));
  b->add_option("--set", a->sets, "Override a field of every scene, PATH=VALUE (repeatable)");
  b->add_option("--scenes", a->scene_dir,
                "Scene folder (default: ./bench, else bench/ beside the build folder)");
  b->add_option("--reference-dir", a->reference_dir,
                "Reference folder (default: bench/reference, or SCENES/reference with --scenes)");
  b->add_flag("--json", a->json, "Print one JSON object on stdout");
  b->add_option("--csv", a->csv, "Write the table as CSV");
  b->add_option("--plot", a->plot, "Write the Pareto pictures (gnuplot), FILE.svg or FILE.png");
  b->add_flag("--quick", a->quick,
              "Fewer seeds, scenes single-nograv and baseline-16 unless --scene, shorter peer runs");
  b->add_flag("--list", a->list, "List the scenes and solver configurations");
  b->add_option("--peer", a->peer,
                "Run a peer code on the same particles: 'lammps' (alone unless --scene/--solver)");
  b->add_option("--peer-dir", a->peer_dir, "The peer's folder (default bench/peers/lammps)");
  b->add_option("--lmp", a->lmp, "The LAMMPS binary (default lmp)");
  b->add_option("--peer-duration", a->peer_duration,
                "Simulated seconds per peer run (default 2; --quick 0.5)")
      ->check(in_range(1e-3, 100.0));
  b->add_option("--peer-repeats", a->peer_repeats, "Peer runs per code, best taken (default 2; --quick 1)")
      ->check(in_range(1, 100));
  b->add_flag(
      "--stress", a->stress,
      "Run the numerical-stability stress sweep (wider grids and longer runs than the test suite; --quick: "
      "the suite's cases); exit 1 if a case is unsound");
  b->add_option(
       "--soak", a->soak,
       "Run N random valid designs (bench/soak.h), each a few periods watched as the stress cases are; "
       "exit 1 if one is unsound")
      ->check(in_range(1, 1000000));
  b->add_option("--seed", a->soak_seed, "With --soak: the seed the designs are drawn from (default 1)")
      ->check(in_range(0, 0x1p53))
      ->each([a](const std::string&) { a->seed_given = true; });
  b->add_flag(
      "--memory", a->memory,
      "Measure the peak resident memory of the largest shipped design and a 2000-ball bed (short runs "
      "of `pdamp simulate` as child processes) beside the resource estimate");
  b->add_flag("--make-reference", a->make_reference,
              "Compute and write the converged reference of each scene");
  b->add_option(
       "--pool", a->pool,
       "Pool the seeds of earlier bench runs (their --json files) per scene and configuration, against "
       "the references as they are now: the table, --json, --csv, --plot")
      ->expected(1, 1000);
  b->add_option("--pool-as", a->pool_as,
                "With --pool: OLD=NEW pools the rows an earlier build ran as OLD as this build's NEW "
                "(refused where they recorded other settings than NEW's; repeatable)");
  b->add_option(
       "--extend-reference", a->extend_reference,
       "Add N seeds at every measured frequency of each scene's reference, with the integrator, step "
       "and window it names, and pool them in (resumable: a journal beside the reference)")
      ->check(in_range(1, 100000));
  b->add_option("--extend-at", a->extend_at,
                "With --extend-reference: add the seeds at these of the reference's frequencies [Hz] only "
                "(where they can still move R_ref)")
      ->expected(1, 99);
  b->add_option("--add-point", a->add_points,
                "With --extend-reference N (2 or more): measure the reference at these new frequencies "
                "[Hz], N seeds each, with its settings (where its top is the highest or lowest point it "
                "measured, to bracket the maximum)")
      ->expected(1, 99);
  b->add_option("--ref-seeds", a->plan.seeds, "Reference: seeds per measured frequency")
      ->check(in_range(2, 10000));
  b->add_option("--ref-periods", a->plan.periods, "Reference: periods per run")->check(in_range(2.0, 1e6));
  b->add_option("--ref-transient", a->plan.transient_periods, "Reference: transient periods")
      ->check(in_range(0.0, 1e6));
  b->add_option("--ref-fine-points", a->plan.fine_points,
                "Reference: measured frequencies around the maximum (odd)")
      ->check(in_range(1, 99));
  b->add_option("--ref-locate-points", a->plan.locate_points, "Reference: coarse sweep points")
      ->check(in_range(3, 1000));
  b->add_option("--ref-locate-periods", a->plan.locate_periods,
                "Reference: coarse sweep periods (50 transient)")
      ->check(in_range(60.0, 1e6));
  b->add_option("--ref-check-periods", a->plan.check_periods,
                "Reference: step-check horizon (default: automatic)")
      ->check(in_range(0.0, 1e4));
  b->add_option("--ref-resolutions", a->plan.check_resolutions,
                "Reference: steps per contact of the step check, RK4 (default 50 100 200 400)")
      ->check(in_range(4.0, 1e5))
      ->expected(2, 16);
  b->add_flag("!--ref-no-half-step", a->plan.stat_check, "Reference: skip the resonance at half the step");
  b->add_option("--ref-locate-seeds", a->plan.locate_seeds, "Reference: seeds of the coarse sweep")
      ->check(in_range(1, 1000));
  b->add_option("--ref-integrator", a->plan.integrator, "Reference: rk4, verlet or auto")
      ->check(CLI::IsMember({"rk4", "verlet", "auto"}));
  b->add_option("--ref-budget", a->plan.budget_seconds,
                "Reference: CPU seconds RK4 may take before auto picks Verlet")
      ->check(in_range(1.0, 1e8));
  b->add_option("--ref-frequencies", a->plan.frequencies,
                "Reference: measure exactly these frequencies [Hz] (no coarse sweep, no refinement)")
      ->check(in_range(1e-3, 1e6))
      ->expected(1, 99);
  runners.push_back([b, a] {
    if (!b->parsed()) return -1;
    if (a->extend_reference > 0 && (a->make_reference || a->stress || a->soak > 0 || a->memory ||
                                    !a->peer.empty() || !a->solvers.empty()))
      throw UsageError(
          "--extend-reference: runs alone (no --make-reference, --stress, --peer or --solver; --scene picks "
          "the "
          "references)");
    if (!a->extend_at.empty() && a->extend_reference == 0)
      throw UsageError("--extend-at: only with --extend-reference N");
    if (!a->add_points.empty() && a->extend_reference < 2)
      throw UsageError(
          "--add-point: only with --extend-reference N, N >= 2 (a point's error is over its seeds)");
    if (!a->add_points.empty() && !a->extend_at.empty())
      throw UsageError("--add-point: not with --extend-at (one extension adds points or seeds, not both)");
    if (a->extend_reference > 0 && !a->sets.empty())
      throw UsageError("--extend-reference: no --set: the runs are the reference file's, as it was made");
    if (a->extend_reference > 0 && a->scenes.empty())
      throw UsageError(
          "--extend-reference: name the scene(s) with --scene (hours of runs are not a default)");
    if (a->plan.transient_periods >= a->plan.periods)
      throw UsageError("--ref-transient: must be less than --ref-periods");
    auto& f = a->plan.frequencies;
    std::sort(f.begin(), f.end());
    if (std::adjacent_find(f.begin(), f.end()) != f.end())
      throw UsageError("--ref-frequencies: a frequency is given twice");
    return run_bench(*a);
  });
}

}  // namespace pdamp::cli
