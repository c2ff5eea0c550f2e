// pdamp optimize / pdamp trade: thin drivers over optimize/optimizer.h, optimize/trade.h and report/report.h.
#include "app/cli_optimize.h"

#include <fmt/format.h>

#include <cmath>
#include <filesystem>
#include <iostream>
#include <memory>
#include <optional>

#include "app/cli_common.h"
#include "exec/output.h"
#include "exec/runner.h"
#include "optimize/dense_scan.h"
#include "optimize/optimizer.h"
#include "optimize/robustness.h"
#include "optimize/search_spec.h"
#include "optimize/study.h"
#include "optimize/trade.h"
#include "report/report.h"
#include "sim/run.h"

namespace pdamp::cli {
namespace {

using namespace pdamp::opt;

struct TradeArgs {
  SearchArgs search;
  std::vector<double> mass_ratios;
  std::string csv;
};

void add_search_options(CLI::App* sub, SearchArgs& a) {
  add_common(sub, a.common);
  sub->add_option("--algorithm", a.algorithm,
                  "cobyla, sbplx or grid (a dense scan); default: search.algorithm");
  sub->add_option("--max-evals", a.max_evals, "Design evaluations of the search (search.max_evals)");
  sub->add_option("--time-limit", a.time_limit,
                  "Wall-clock limit in seconds of each optimisation, 0 for none (search.time_limit)");
  sub->add_option("--report", a.report, "Write a Markdown report with pictures to FILE.md");
  sub->add_option("--pictures", a.pictures, "Picture format of the report: svg or png")
      ->check(CLI::IsMember({"svg", "png"}));
  sub->add_option("--checkpoint", a.checkpoint,
                  "Keep every finished simulation in FILE (default with --csv or --report: beside it, "
                  "removed at the end)");
  sub->add_flag(
      "--resume", a.resume,
      "Continue from the checkpoint of an interrupted run of the same command: the same answer, none of its "
      "finished simulations run again");
  sub->add_flag("--force", a.common.force,
                "Run even when the search's estimated memory or wall time (a day) is over the limits");
}

// Where the runs go: this process's threads, behind a checkpoint when there is one. The
// checkpoint's identity is everything that decides the answer (design, seeds, search settings,
// mass ratios), so one from another command line is refused rather than mixed in.
struct Runs {
  std::unique_ptr<Runner> runner;
  std::string checkpoint;
  bool implied = false;  // beside an output, not named: removed once the answer is written
  JournalInfo info;
};

std::unique_ptr<Runs> make_runs(const SearchArgs& a, const Design& d, const std::string& output,
                                const std::string& identity) {
  auto r = std::make_unique<Runs>();
  r->checkpoint = a.checkpoint;
  if (r->checkpoint.empty() && !output.empty()) {
    r->checkpoint = output + ".checkpoint";
    r->implied = true;
  }
  if (a.resume && r->checkpoint.empty())
    throw UsageError(
        "--resume: needs --checkpoint FILE (or --csv/--report, beside which the checkpoint is kept)");
  r->runner = make_runner(a.common);  // this process's threads, or the MPI ranks
  if (!r->checkpoint.empty()) {
    if (a.resume && !std::filesystem::exists(r->checkpoint))
      fmt::print(stderr, "pdamp: --resume: no checkpoint {}; starting from the beginning\n",
                 one_line(r->checkpoint));
    try {
      r->runner = with_journal(std::move(r->runner), r->checkpoint,
                               fmt::format("{}\n{}\n{}", identity, d.raw.dump(), d.simulation.seed), a.resume,
                               &r->info);
    } catch (const std::runtime_error& e) {
      throw UsageError(one_line(e.what()));
    }
  }
  return r;
}

// After the answer is written: say what the checkpoint did, and remove an implied one unless
// the run was stopped (then it is what --resume continues from).
void finish_runs(Runs& r, bool stopped) {
  if (r.checkpoint.empty()) return;
  if (r.info.reused > 0)
    fmt::print(stderr, "pdamp: {} simulations from the checkpoint {}, {} run now\n", r.info.reused,
               one_line(r.checkpoint), r.info.appended);
  r.runner.reset();  // closes the file
  if (stopped)
    fmt::print(stderr,
               "pdamp: stopped; the finished simulations are in {}: rerun with --resume to continue\n",
               one_line(r.checkpoint));
  else if (r.implied)
    std::filesystem::remove(r.checkpoint);
}

// One status line on stderr, rewritten in place; only when stderr is a terminal.
std::function<void(const HistoryEntry&, const OptimizeResult&)> progress_printer(const SearchSpec& s,
                                                                                 std::string prefix) {
  const int expected = s.max_evals + expected_scan_evaluations(s.robustness.max_evals) +
                       (s.robustness.amplitude ? expected_scan_evaluations(s.robustness.amplitude_evals) : 0);
  return [s, expected, prefix](const HistoryEntry& h, const OptimizeResult&) {
    const int done = h.index + 1;
    double left = 0;
    if (s.time_limit > 0)
      left = std::max(0.0, s.time_limit - h.seconds);
    else
      left = std::max(0, expected - done) * h.seconds / done;
    progress(fmt::format(
        "{}{} evaluation{} [{}] N={} dx={:.3f} mm R={:.4f}+-{:.4f} | best {:.4f} | {:.0f} s, {}{:.0f} s left",
        prefix, done, done > 1 ? "s" : "", h.phase, h.point.count, 1e3 * h.point.length, h.ratio,
        h.ratio_stderr, h.best_so_far, h.seconds, s.time_limit > 0 ? "" : "~", left));
  };
}

int run_optimize(SearchArgs& a) {
  const Design d = load(a.common);
  const SearchSpec s = spec_of(d, a);
  check_outputs(a.common.design_path, {{"--report", a.report}, {"--checkpoint", a.checkpoint}});
  check_search_limits(a.common, d, s);
  std::unique_ptr<Runs> runs = make_runs(a, d, a.report, "optimize " + search_flags(a));
  RunOptions ro;
  ro.threads = a.common.threads;
  ro.stop = &stop_flag();
  ro.runner = runs->runner.get();
  ro.amplitude = !a.no_amplitude;
  ro.on_eval = progress_printer(s, "optimize: ");
  const OptimizeResult r = optimize_design(d, s, ro);
  end_progress();
  const std::string repro = reproduce_line("optimize", a.common, search_flags(a) + report_flags(a));
  if (a.common.json)
    print_json(result_json(r, repro));
  else
    std::cout << text_report(r, repro);
  if (!a.report.empty()) {
    for (const std::string& f : write_markdown_report(r, a.report, repro, a.pictures))
      fmt::print(a.common.json ? stderr : stdout, "  wrote       {}\n", f);
  }
  finish_runs(*runs, stop_flag().load());
  // Stopped comes first: a search stopped before its first evaluation found nothing, and that
  // is the stop, not a design without an answer.
  if (stop_flag().load()) return exit_signal;
  return r.found ? 0 : 1;
}

int run_trade(TradeArgs& t) {
  SearchArgs& a = t.search;
  const Design d = load(a.common);
  if (t.mass_ratios.empty()) throw UsageError("--mass-ratios: give at least one mass ratio");
  for (double mu : t.mass_ratios)
    if (!(mu > 0) || !std::isfinite(mu))
      throw UsageError(fmt::format("--mass-ratios: must be positive (got {})", mu));
  const SearchSpec base = spec_of(d, a);
  check_outputs(a.common.design_path,
                {{"--report", a.report}, {"--csv", t.csv}, {"--checkpoint", a.checkpoint}});
  std::string list;
  for (double mu : t.mass_ratios) list += fmt::format("{}{}", list.empty() ? "" : ",", mu);
  std::unique_ptr<Runs> runs = make_runs(a, d, !t.csv.empty() ? t.csv : a.report,
                                         fmt::format("trade --mass-ratios {} {}", list, search_flags(a)));
  auto spec_for = [&](double mu) {
    Design dm = d;
    dm.search["mass_ratio"] = mu;
    SearchSpec s = spec_of(dm, a);
    return s;
  };
  for (double mu : t.mass_ratios) check_search_limits(a.common, d, spec_for(mu));
  RunOptions ro;
  ro.threads = a.common.threads;
  ro.stop = &stop_flag();
  ro.runner = runs->runner.get();
  ro.amplitude = false;  // the trade table needs the clearance margin; the amplitude scan is optimize's
  ro.curve = false;      // the trade report shows R against mu, not response curves
  std::string prefix;
  std::function<void(const HistoryEntry&, const OptimizeResult&)> inner;
  ro.on_eval = [&](const HistoryEntry& h, const OptimizeResult& r) {
    if (inner) inner(h, r);
  };
  const TradeResult tr = trade_study(d, t.mass_ratios, spec_for, ro, [&](double mu, int k, int n) {
    end_progress();
    inner = progress_printer(base, fmt::format("trade mu={:.4g} ({}/{}): ", mu, k + 1, n));
  });
  end_progress();
  const std::string ex = search_flags(a);
  const std::string repro =
      reproduce_line("trade", a.common,
                     fmt::format("--mass-ratios {}{}{}{}{}", list, ex.empty() ? "" : " ", ex, report_flags(a),
                                 output_flags({{"--csv", t.csv}})));
  if (a.common.json)
    print_json(trade_json(tr, repro));
  else
    std::cout << trade_text(tr, repro);
  if (!a.report.empty())
    for (const std::string& f : write_trade_report(tr, a.report, repro, a.pictures))
      fmt::print(a.common.json ? stderr : stdout, "  wrote {}\n", f);
  // A stopped trade writes no CSV: its rows would look like an answer. The checkpoint holds
  // what was finished.
  if (!t.csv.empty() && !stop_flag().load()) {
    write_file_atomic(t.csv, trade_csv(tr));
    fmt::print(a.common.json ? stderr : stdout, "  wrote {}\n", t.csv);
  }
  finish_runs(*runs, stop_flag().load());
  if (stop_flag().load()) return exit_signal;
  for (const TradeRow& r : tr.rows)
    if (!r.result.found) return 1;
  return 0;
}

struct ScanArgs {
  Common common;
  std::vector<int> counts;
  std::string lengths;
  int replicates = 4;
  int coarse_points = 17;
  std::string csv;
};

int run_scan(ScanArgs& a) {
  const Design d = load(a.common);
  DenseScanOptions o;
  o.counts = a.counts;
  if (!a.lengths.empty()) {
    try {
      o.lengths = parse_vary("container.length=" + a.lengths, false).values;
    } catch (const std::exception& e) {
      throw UsageError(one_line(fmt::format("--lengths: {}", e.what())));
    }
  }
  for (int n : o.counts)
    if (n < 1) throw UsageError(fmt::format("--counts: a count must be at least 1 (got {})", n));
  for (double L : o.lengths)
    if (!(L > 0)) throw UsageError(fmt::format("--lengths: a length must be positive (got {})", L));
  o.replicates = a.replicates;
  o.coarse_points = a.coarse_points;
  o.stop = &stop_flag();
  check_outputs(a.common.design_path, {{"--csv", a.csv}});
  const std::unique_ptr<Runner> runner = make_runner(a.common);
  o.runner = runner.get();
  const DenseScanResult r = naming_design(d, [&] { return dense_scan(d, o); });
  if (stop_flag().load()) {
    fmt::print(stderr, "pdamp: scan stopped; nothing written\n");
    return exit_signal;
  }
  const std::string repro = reproduce_line(
      "scan", a.common,
      fmt::format("{}{}--replicates {} --coarse-points {}",
                  a.counts.empty() ? "" : fmt::format("--counts {} ", fmt::join(a.counts, ",")),
                  a.lengths.empty() ? "" : fmt::format("--lengths {} ", a.lengths), a.replicates,
                  a.coarse_points) +
          output_flags({{"--csv", a.csv}}));
  if (!a.csv.empty()) {
    std::string out =
        "count,length_m,diameter_m,clearance_m,ratio,ratio_stderr,peak_frequency_hz,frequencies\n";
    for (const DenseScanPoint& p : r.points)
      if (p.refused.empty())
        out += fmt::format("{},{},{},{},{},{},{},{}\n", p.count, p.length, p.diameter, p.clearance, p.ratio,
                           p.ratio_stderr, p.peak_frequency, p.frequencies);
    write_file_atomic(a.csv, out);
  }
  if (a.common.json) {
    nlohmann::json j = to_json(r);
    j["design"] = d.name;
    j["design_file"] = d.source;
    j["replicates"] = a.replicates;
    j["reproduce"] = repro;
    print_json(j);
    return 0;
  }
  fmt::print("{}: dense scan of R over the container length, {} seeds a frequency ({} runs, {:.0f} s)\n",
             d.name, a.replicates, r.runs, r.wall_seconds);
  fmt::print("  {:>5} {:>10} {:>10} {:>8} {:>8} {:>9} {:>5}\n", "N", "dx [mm]", "gap [mm]", "R", "+-",
             "f [Hz]", "freqs");
  for (const DenseScanPoint& p : r.points) {
    if (!p.refused.empty())
      fmt::print("  {:>5} {:>10.3f} {:>10.3f}  {}\n", p.count, 1e3 * p.length, 1e3 * p.clearance, p.refused);
    else
      fmt::print("  {:>5} {:>10.3f} {:>10.3f} {:>8.4f} {:>8.4f} {:>9.4f} {:>5}\n", p.count, 1e3 * p.length,
                 1e3 * p.clearance, p.ratio, p.ratio_stderr, p.peak_frequency, p.frequencies);
  }
  if (r.best.count > 0)
    fmt::print("  smallest R = {:.4f} +- {:.4f} at N = {}, dx = {:.3f} mm\n", r.best.ratio,
               r.best.ratio_stderr, r.best.count, 1e3 * r.best.length);
  fmt::print("  reproduce: {}\n", repro);
  return 0;
}

}  // namespace

// The search's work, estimated before its first evaluation: every evaluation at the largest
// count's smallest diameter (smaller particles mean shorter contacts, so finer steps), in the
// longest container, at the peak search's most frequencies, with the search's evaluations
// shared over the counts as the search shares them when each count takes its share (an
// evaluation of n balls costs n / N of one of N), and the confirmation and the margin scans at
// the largest count. A search that could
// not finish is refused up front (unless --force) rather than found out hours into it; the
// estimate errs high, as a limit should.
void check_search_limits(const Common& c, const Design& d, const SearchSpec& s) {
  if (s.counts.empty()) return;
  Design w = search_design(d, s);
  const int n = s.counts.back();
  w.particles.count = n;
  if (s.material == Material::fixed) {
    w.particles.diameter = diameter_for(w, s.mass_ratio, n, w.particles.density);
  } else {
    w.particles.diameter = s.diameter.lo;
    w.particles.density = density_for(w, s.mass_ratio, n, s.diameter.lo);
  }
  w.container.length = s.length.hi;
  if (w.container.shape == ContainerShape::cylinder) w.container.width = s.length.hi;
  double search = 0;  // the search's evaluations, in evaluations of the largest count
  int left = s.max_evals, remaining = static_cast<int>(s.counts.size());
  for (int k : s.counts) {
    const int share = std::max(1, left / std::max(1, remaining--));
    left -= share;
    search += share * static_cast<double>(k) / n;
  }
  const int evaluations =
      static_cast<int>(std::ceil(search)) + s.confirm_candidates +
      expected_scan_evaluations(s.robustness.max_evals) +
      (s.robustness.amplitude ? expected_scan_evaluations(s.robustness.amplitude_evals) : 0);
  const int per_evaluation =
      s.peak.method == PeakMethod::model
          ? s.peak.grid + 1 + s.peak.max_points
          : s.peak.max_points + 2 + (s.peak.guard > 0 ? 2 : 0) + s.peak.sharp_budget(n);
  w.source =
      fmt::format("{} (the search's largest evaluation, N = {}, d = {:.4g} m, x {} evaluations of its cost)",
                  d.source, n, w.particles.diameter, evaluations);
  check_limits(c, w, band_frequencies(w, evaluations * per_evaluation));
}

// The design's search settings with the command line's on top. Throws DesignError/UsageError.
SearchSpec spec_of(const Design& d, const SearchArgs& a) {
  SearchSpec s = read_search_spec(d);
  if (!a.algorithm.empty()) s.algorithm = parse_algorithm(a.algorithm, "--algorithm");
  if (a.max_evals) {
    if (*a.max_evals < 1)
      throw UsageError(fmt::format("--max-evals: must be at least 1 (got {})", *a.max_evals));
    s.max_evals = *a.max_evals;
  }
  if (a.time_limit) {
    if (!(*a.time_limit >= 0))
      throw UsageError(fmt::format("--time-limit: must be >= 0 seconds (got {})", *a.time_limit));
    s.time_limit = *a.time_limit;
  }
  return s;
}

// The report options, for the reproduce line: " --report 'FILE.md' --pictures png".
std::string report_flags(const SearchArgs& a) {
  if (a.report.empty()) return "";
  return output_flags({{"--report", a.report}}) + (a.pictures == "svg" ? "" : " --pictures " + a.pictures);
}

std::string search_flags(const SearchArgs& a) {
  std::string x;
  if (!a.algorithm.empty()) x += fmt::format(" --algorithm {}", a.algorithm);
  if (a.max_evals) x += fmt::format(" --max-evals {}", *a.max_evals);
  if (a.time_limit) x += fmt::format(" --time-limit {}", *a.time_limit);
  if (a.no_amplitude) x += " --no-amplitude";
  return x.empty() ? x : x.substr(1);
}

void add_optimize_commands(CLI::App& app, std::vector<std::function<int()>>& runners,
                           const RunnerFactory& runner_factory) {
  auto oa = std::make_shared<SearchArgs>();
  CLI::App* o =
      app.add_subcommand("optimize", "Find the particle damper that minimises R, with its robustness margin");
  add_search_options(o, *oa);
  oa->common.runner_factory = runner_factory;
  o->add_flag("--no-amplitude", oa->no_amplitude, "Skip the excitation-amplitude robustness scan");
  runners.push_back([o, oa] { return o->parsed() ? run_optimize(*oa) : -1; });

  auto ta = std::make_shared<TradeArgs>();
  CLI::App* t = app.add_subcommand("trade", "Mass-budget trade study: the optimum R against the mass ratio");
  add_search_options(t, ta->search);
  ta->search.common.runner_factory = runner_factory;
  t->add_option("--mass-ratios", ta->mass_ratios, "Mass ratios to optimise at, comma-separated")
      ->required()
      ->delimiter(',');
  t->add_option("--csv", ta->csv,
                "Write the trade table as CSV (numbers only; a checkpoint CSV.checkpoint while it runs)");
  runners.push_back([t, ta] { return t->parsed() ? run_trade(*ta) : -1; });

  auto sa = std::make_shared<ScanArgs>();
  CLI::App* sc = app.add_subcommand(
      "scan",
      "Dense scan of R over the container length at fixed counts: the reference for a search's optimum");
  add_common(sc, sa->common);
  sa->common.runner_factory = runner_factory;
  sc->add_option("--counts", sa->counts,
                 "Particle counts, comma-separated (default: the search's candidates)")
      ->delimiter(',');
  sc->add_option("--lengths", sa->lengths,
                 "Container lengths [m], FROM:TO:COUNT or V1,V2,... (default: 16 over search.length)")
      ->check(nonempty);
  sc->add_option("--replicates", sa->replicates, "Seeds at every frequency (default 4)")
      ->check(in_range(1, 10000));
  sc->add_option("--coarse-points", sa->coarse_points,
                 "Frequencies of the coarse grid over the band (default 17)")
      ->check(in_range(3, 10000));
  sc->add_option("--csv", sa->csv, "Write the scan as CSV");
  runners.push_back([sc, sa] { return sc->parsed() ? run_scan(*sa) : -1; });
}

}  // namespace pdamp::cli
