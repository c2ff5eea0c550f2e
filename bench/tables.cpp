#include "bench/tables.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <set>
#include <stdexcept>
#include <tuple>

#include "bench/common.h"
#include "report/gnuplot.h"
#include "sim/parallel.h"

namespace pdamp::bench {

namespace fs = std::filesystem;
using nlohmann::json;
using namespace detail;

namespace {

json stat_json(const Stat& s) {
  return {{"mean", number_or_null(s.mean)}, {"stderr", number_or_null(s.stderr_)}, {"n", s.n}};
}
json err_json(const ErrorStat& e) {
  return {{"relative_error", number_or_null(e.error)},
          {"noise_floor", number_or_null(e.floor)},
          {"verdict", e.verdict}};
}

const Row* find_row(const SceneResult& s, const std::string& solver) {
  for (const Row& r : s.rows)
    if (r.solver == solver) return &r;
  return nullptr;
}

json samples_json(const std::vector<Evaluation::Point>& pts) {
  json a = json::array();
  for (const Evaluation::Point& p : pts)
    a.push_back({{"frequency_hz", p.frequency},
                 {"sigma_x", p.sigma_x},
                 {"sigma_x_stderr", p.sigma_x_stderr},
                 {"replicates", p.replicates},
                 {"window_periods", p.window_periods}});
  return a;
}

}  // namespace

json to_json(const std::vector<SceneResult>& results, const Options& opt) {
  json scenes = json::array();
  for (const SceneResult& s : results) {
    json rows = json::array();
    for (const Row& r : s.rows) {
      json ev = json::array();
      for (const Evaluation& e : r.evals)
        ev.push_back({{"seed", e.seed},
                      {"ratio", number_or_null(e.ratio)},
                      {"ratio_stderr", number_or_null(e.ratio_stderr)},
                      {"ratio_fit", number_or_null(e.ratio_fit)},
                      {"ratio_fit_stderr", number_or_null(e.ratio_fit_stderr)},
                      {"peak_frequency_hz", number_or_null(e.peak_frequency)},
                      {"sigma_res", number_or_null(e.sigma_res)},
                      {"sigma_res_stderr", number_or_null(e.sigma_res_stderr)},
                      {"sigma_res_frequency_hz", e.sigma_res_frequency},
                      {"wall_seconds", e.wall_seconds},
                      {"cpu_seconds", e.cpu_seconds},
                      {"threads", e.threads},
                      {"particle_steps", e.particle_steps},
                      {"flown_steps", e.flown_steps},
                      {"coarse_steps", e.coarse_steps},
                      {"runs", e.runs},
                      {"frequencies", e.frequencies},
                      {"window_periods", e.window_periods},
                      {"energy_closing_error", e.energy_error},
                      {"max_overlap_ratio", e.max_overlap},
                      {"samples", samples_json(e.samples)}});
      const Solver* sv = find_solver(r.solver);
      rows.push_back({{"solver", r.solver},
                      {"summary", sv ? sv->summary : ""},
                      {"settings", sv ? solver_settings(*sv) : json(nullptr)},
                      {"status", r.status},
                      {"note", r.note},
                      {"particles", r.particles},
                      {"seconds", number_or_null(r.seconds)},
                      {"seconds_mean", number_or_null(r.seconds_mean)},
                      {"cpu_seconds", number_or_null(r.cpu_seconds)},
                      {"particle_steps", r.work},
                      {"particle_steps_per_second", number_or_null(r.rate)},
                      {"window_periods", number_or_null(r.window_periods)},
                      {"ratio", stat_json(r.ratio)},
                      {"ratio_error", err_json(r.ratio_error)},
                      {"ratio_fit", stat_json(r.ratio_fit)},
                      {"ratio_fit_error", err_json(r.ratio_fit_error)},
                      {"sigma_res", stat_json(r.sigma_res)},
                      {"sigma_res_error", err_json(r.sigma_error)},
                      {"sigma_res_frequency_hz", number_or_null(r.sigma_frequency)},
                      {"sigma_res_seeds", r.sigma_seeds},
                      {"peak_frequency_hz", stat_json(r.peak_frequency)},
                      {"energy_closing_error", number_or_null(r.energy_error)},
                      {"max_overlap_ratio", number_or_null(r.max_overlap)},
                      {"evaluations", ev}});
    }
    json j = {{"scene", s.scene.name},
              {"path", s.scene.path},
              {"scene_physics", scene_fingerprint(s.scene.design)},
              {"rows", rows}};
    if (s.have_reference) {
      j["reference"] = {{"ratio", s.reference.ratio},
                        {"ratio_stderr", s.reference.ratio_stderr},
                        {"resonance_frequency_hz", s.reference.resonance_frequency},
                        {"sigma_res", s.reference.sigma_res},
                        {"sigma_res_stderr", s.reference.sigma_res_stderr},
                        {"ratio_top_selection_bias", number_or_null(top_selection_bias(s.reference.points))},
                        {"integrator", s.reference.integrator},
                        {"steps_per_contact", s.reference.steps_per_contact},
                        {"how", s.reference.how}};
    } else {
      j["reference"] = nullptr;
      j["reference_note"] = s.reference_note;
    }
    scenes.push_back(j);
  }
  return {{"seeds", opt.seeds},
          {"seed_base", opt.seed_base},
          {"threads", opt.threads > 0 ? opt.threads : default_threads()},
          {"max_seconds", opt.max_seconds},
          {"target", opt.target},
          {"early_stop_available", early_stop_available()},
          {"timing",
           "seconds = particle-steps of an evaluation x the smallest wall seconds per particle-step over its "
           "seeds "
           "(min-of-k); seeds of all configurations interleaved"},
          {"scenes", scenes}};
}

namespace {

Evaluation evaluation_from_json(const json& e, double sigma_frequency, int threads) {
  Evaluation v;
  v.threads = e.value("threads", threads);  // an evaluation that does not say ran on its file's count
  v.seed = e.at("seed").get<std::uint64_t>();
  v.ratio = number_or_nan(e, "ratio");
  v.ratio_stderr = number_or_nan(e, "ratio_stderr");
  v.ratio_fit = number_or_nan(e, "ratio_fit");
  v.ratio_fit_stderr = number_or_nan(e, "ratio_fit_stderr");
  v.peak_frequency = number_or_nan(e, "peak_frequency_hz");
  v.sigma_res = number_or_nan(e, "sigma_res");
  v.sigma_res_stderr = number_or_nan(e, "sigma_res_stderr");
  v.sigma_res_frequency =
      e.contains("sigma_res_frequency_hz") ? number_or_nan(e, "sigma_res_frequency_hz") : sigma_frequency;
  v.wall_seconds = e.at("wall_seconds").get<double>();
  v.cpu_seconds = e.at("cpu_seconds").get<double>();
  v.particle_steps = e.at("particle_steps").get<double>();
  v.flown_steps = e.value("flown_steps", 0.0);
  v.coarse_steps = e.value("coarse_steps", 0.0);
  v.runs = e.at("runs").get<int>();
  v.frequencies = e.at("frequencies").get<int>();
  v.window_periods = e.at("window_periods").get<double>();
  v.energy_error = e.at("energy_closing_error").get<double>();
  v.max_overlap = e.at("max_overlap_ratio").get<double>();
  for (const json& p : e.value("samples", json::array()))
    v.samples.push_back({p.at("frequency_hz").get<double>(), p.at("sigma_x").get<double>(),
                         p.at("sigma_x_stderr").get<double>(), p.at("window_periods").get<double>(),
                         p.at("replicates").get<int>()});
  return v;
}

// A scaled or skipped row from a file: no seeds to pool. A scaled row's cost is its
// measurement: kept, so that the pooled table, the speed factors and the picture have it, its wall
// time only from the pool's thread count (`ran_on`: the file's). The first scaled row with such a
// time stands; a skipped one never replaces it.
void take_unpooled(Row& row, const json& jr, const std::string& status, int ran_on, const Options& opt) {
  const bool have_scaled = row.status == "scaled";
  const bool timed_scaled = have_scaled && std::isfinite(row.seconds);
  if (!row.evals.empty() || timed_scaled || (have_scaled && status != "scaled")) return;
  row.status = status;
  row.note = jr.value("note", "");
  row.work = row.seconds = row.seconds_mean = row.cpu_seconds = row.rate = nan;
  row.window_periods = nan;
  if (status != "scaled") return;
  row.work = number_or_nan(jr, "particle_steps");
  row.cpu_seconds = number_or_nan(jr, "cpu_seconds");
  row.window_periods = number_or_nan(jr, "window_periods");
  if (opt.threads <= 0 || ran_on == opt.threads) {
    row.seconds = number_or_nan(jr, "seconds");
    row.seconds_mean = number_or_nan(jr, "seconds_mean");
    row.rate = number_or_nan(jr, "particle_steps_per_second");
  } else {
    row.note += fmt::format("; no wall time: measured on {} thread(s), not {}", ran_on, opt.threads);
  }
}

// A pooled row's note: the files its seeds came from, which of them give its wall times and its
// sigma_x error, and which came in under --pool-as.
void note_pooled(Row& row, const std::vector<std::string>& files, const std::vector<std::string>& renamed,
                 const Options& opt) {
  row.note = fmt::format("{} seeds pooled from {}", row.evals.size(), fmt::join(files, ", "));
  const auto timed = std::count_if(row.evals.begin(), row.evals.end(),
                                   [&](const Evaluation& e) { return timed_at(e, opt.threads); });
  if (timed == 0)
    row.note += fmt::format("; no wall times: none of its seeds ran on {} thread(s); CPU seconds from all",
                            opt.threads);
  else if (timed < static_cast<std::ptrdiff_t>(row.evals.size()))
    row.note += fmt::format("; wall times from the {} on {} thread(s) only, CPU seconds from all", timed,
                            opt.threads);
  if (row.sigma_seeds == 0)
    row.note += "; no sigma_x error: none of its seeds ran it at a frequency the reference measured";
  else if (row.sigma_seeds < static_cast<int>(row.evals.size()))
    row.note +=
        fmt::format("; sigma_x from the {} seeds that ran it at {:g} Hz (the other {} at other frequencies)",
                    row.sigma_seeds, row.sigma_frequency, row.evals.size() - row.sigma_seeds);
  if (!renamed.empty()) row.note += fmt::format("; renamed by --pool-as: {}", fmt::join(renamed, ", "));
}

}  // namespace

std::vector<SceneResult> pool(const std::vector<PooledFile>& files, const std::string& scene_dir,
                              const Options& opt, const std::map<std::string, std::string>& as) {
  for (const auto& [from_name, to_name] : as)
    if (!find_solver(to_name))
      throw std::runtime_error(
          fmt::format("--pool-as {}={}: no configuration {} in this build", from_name, to_name, to_name));
  std::vector<SceneResult> out;
  std::map<std::pair<std::string, std::string>, std::vector<std::string>> renamed;  // files, per row
  std::set<std::string> matched;  // the OLD names of `as` some file has
  std::map<std::pair<std::string, std::string>, std::string> summary_of, first_file;
  std::map<std::pair<std::string, std::string>, std::vector<std::string>> from;  // files that gave seeds
  std::map<std::tuple<std::string, std::string, std::uint64_t>, std::string> seen;
  for (const PooledFile& f : files) {
    auto fail = [&](const std::string& why) { throw std::runtime_error(f.path + ": " + why); };
    if (!f.json.is_object() || !f.json.contains("scenes") || !f.json["scenes"].is_array())
      fail("not the --json output of pdamp bench");
    if (f.json.value("early_stop_available", true) != early_stop_available())
      fail("made by a build without the early stop, which this one has (or the other way round)");
    try {
      for (const json& js : f.json.at("scenes")) {
        const std::string name = js.at("scene").get<std::string>();
        auto it =
            std::find_if(out.begin(), out.end(), [&](const SceneResult& r) { return r.scene.name == name; });
        if (it == out.end()) {
          SceneResult r;
          r.scene = load_scene(name, scene_dir);
          r.have_reference = load_reference(opt.reference_dir, r.scene, r.reference, r.reference_note);
          out.push_back(std::move(r));
          it = out.end() - 1;
        }
        // A file that records the physics must have run this scene's; one without the record is
        // not checked.
        if (js.contains("scene_physics") && js["scene_physics"] != scene_fingerprint(it->scene.design))
          fail(fmt::format("scene {}: run on other physics than {} has now", name, it->scene.path));
        const double f_sx = js.contains("reference") && js["reference"].is_object()
                                ? number_or_nan(js["reference"], "resonance_frequency_hz")
                                : nan;
        for (const json& jr : js.at("rows")) {
          const std::string ran_as = jr.at("solver").get<std::string>(),
                            ran_summary = jr.value("summary", "");
          auto rename = as.find(ran_as);
          if (rename != as.end()) matched.insert(ran_as);
          // OLD = NEW renames only rows whose summary differs from this build's; rows with this
          // build's summary pass as they are.
          if (rename != as.end() && rename->first == rename->second &&
              ran_summary == find_solver(rename->second)->summary)
            rename = as.end();
          const std::string solver = rename == as.end() ? ran_as : rename->second;
          const std::string summary = rename == as.end() ? ran_summary : find_solver(solver)->summary;
          const auto key = std::make_pair(name, solver);
          if (rename != as.end())
            renamed[key].push_back(
                fmt::format("{} (ran as {})", fs::path(f.path).filename().string(), ran_as));
          // The summary, and the settings where the file has them; the code behind a
          // configuration is not recorded, so pool runs of builds whose solver is the same.
          const Solver* known = find_solver(solver);
          if (jr.contains("settings") && known && jr["settings"] != solver_settings(*known))
            fail(fmt::format("{} / {} has other settings than this build's {}", name, ran_as, solver));
          if (!summary_of.count(key)) {
            summary_of[key] = summary;
            first_file[key] = f.path;
          } else if (summary_of[key] != summary) {
            fail(fmt::format("{} / {} is another configuration than {} in {}", name, ran_as, solver,
                             first_file[key]));
          }
          auto row = std::find_if(it->rows.begin(), it->rows.end(),
                                  [&](const Row& r) { return r.solver == solver; });
          if (row == it->rows.end()) {
            Row r;
            r.scene = name;
            r.solver = solver;
            r.particles = jr.at("particles").get<int>();
            it->rows.push_back(std::move(r));
            row = it->rows.end() - 1;
          }
          const std::string status = jr.at("status").get<std::string>();
          if (status != "ok") {  // scaled or skipped: no seeds to pool
            take_unpooled(*row, jr, status, f.json.value("threads", 0), opt);
            continue;
          }
          for (const json& e : jr.at("evaluations")) {
            Evaluation v = evaluation_from_json(e, f_sx, f.json.value("threads", 0));
            const auto id = std::make_tuple(name, solver, v.seed);
            if (seen.count(id))
              fail(
                  fmt::format("{} / {} seed {} is also in {}: the same evaluation twice would understate the "
                              "standard error",
                              name, solver, v.seed, seen[id]));
            seen[id] = f.path;
            auto& files_of_row = from[key];
            const std::string file = fs::path(f.path).filename().string();
            if (files_of_row.empty() || files_of_row.back() != file) files_of_row.push_back(file);
            row->status = "ok";
            row->note.clear();
            row->evals.push_back(std::move(v));
          }
        }
      }
    } catch (const json::exception& e) {
      fail(e.what());
    }
  }
  for (const auto& [from_name, to_name] : as)
    if (!matched.count(from_name))
      throw std::runtime_error(
          fmt::format("--pool-as {}={}: no file has a row {} (a misspelt name renames nothing)", from_name,
                      to_name, from_name));
  for (SceneResult& r : out)
    for (Row& row : r.rows) {
      std::sort(row.evals.begin(), row.evals.end(), [](auto& a, auto& b) { return a.seed < b.seed; });
      summarize(row, r, opt.target, opt.threads);
      if (row.status == "ok")
        note_pooled(row, from[{r.scene.name, row.solver}], renamed[{r.scene.name, row.solver}], opt);
    }
  return out;
}

std::string to_csv(const std::vector<SceneResult>& results) {
  std::string out =
      "scene,solver,status,particles,seconds,seconds_mean,cpu_seconds,particle_steps,particle_steps_per_"
      "second,"
      "window_periods,seeds,ratio,ratio_stderr,ratio_ref,ratio_error,ratio_noise_floor,ratio_verdict,sigma_"
      "res,"
      "sigma_res_stderr,sigma_res_ref,sigma_error,sigma_noise_floor,energy_closing_error,max_overlap_ratio,"
      "ratio_fit,"
      "ratio_fit_error,note\n";
  auto f = [](double x) { return std::isfinite(x) ? fmt::format("{:.9g}", x) : std::string(); };
  for (const SceneResult& s : results)
    for (const Row& r : s.rows) {
      std::string note = r.note;
      std::replace(note.begin(), note.end(), '"', '\'');
      out += fmt::format(
          "{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},\"{}\"\n",
          s.scene.name, r.solver, r.status, r.particles, f(r.seconds), f(r.seconds_mean), f(r.cpu_seconds),
          f(r.work), f(r.rate), f(r.window_periods), r.ratio.n, f(r.ratio.mean), f(r.ratio.stderr_),
          s.have_reference ? f(s.reference.ratio) : "", f(r.ratio_error.error), f(r.ratio_error.floor),
          r.ratio_error.verdict, f(r.sigma_res.mean), f(r.sigma_res.stderr_),
          s.have_reference ? f(s.reference.sigma_res) : "", f(r.sigma_error.error), f(r.sigma_error.floor),
          f(r.energy_error), f(r.max_overlap), r.ratio_fit.n > 0 ? f(r.ratio_fit.mean) : "",
          r.ratio_fit.n > 0 ? f(r.ratio_fit_error.error) : "", note);
    }
  return out;
}

std::string table(const std::vector<SceneResult>& results, const Options& opt) {
  std::string out;
  for (const SceneResult& s : results) {
    out += fmt::format("\n{} ({} particles)", s.scene.name,
                       s.scene.design.particles.count * s.scene.design.container.units);
    if (s.have_reference) {
      // Points extended apart (--extend-at, --add-point) hold different seed counts: say the range.
      int fewest = s.reference.seeds, most = s.reference.seeds;
      for (const ReferencePoint& p : s.reference.points) {
        fewest = std::min(fewest, p.seeds);
        most = std::max(most, p.seeds);
      }
      out += fmt::format(
          ": reference R = {:.4f} +- {:.4f}, sigma_x = {:.4e} m +- {:.2g} % at {:.4g} Hz ({} at {} steps "
          "per contact, {} seeds x {} periods)\n",
          s.reference.ratio, s.reference.ratio_stderr, s.reference.sigma_res,
          100 * s.reference.sigma_res_stderr / s.reference.sigma_res, s.reference.resonance_frequency,
          s.reference.integrator, s.reference.steps_per_contact,
          fewest == most ? fmt::format("{}", most) : fmt::format("{}-{}", fewest, most), s.reference.periods);
    }
    const double bias =
        s.have_reference && s.reference.points.size() > 1 ? top_selection_bias(s.reference.points) : nan;
    if (std::isfinite(bias))
      out += fmt::format(
          "  (R_ref is the largest of {} measured means; from their noise alone it reads high by about "
          "{:.2f} %)\n",
          s.reference.points.size(), 100 * bias);
    if (s.have_reference && s.reference.points.size() > 1) {
      // R_ref is the largest point; at the edge of those measured, the maximum may lie beyond.
      const auto [lo, hi] = std::minmax_element(s.reference.points.begin(), s.reference.points.end(),
                                                [](auto& a, auto& b) { return a.frequency < b.frequency; });
      if (s.reference.resonance_frequency == lo->frequency ||
          s.reference.resonance_frequency == hi->frequency)
        out += fmt::format(
            "  (the top, {:.4g} Hz, is the {} frequency measured: the maximum is not bracketed; "
            "--extend-reference N --add-point F measures beyond it)\n",
            s.reference.resonance_frequency,
            s.reference.resonance_frequency == hi->frequency ? "highest" : "lowest");
    }
    if (!s.have_reference) out += fmt::format(": {}\n", s.reference_note);
    size_t w = 13;  // the solver column: the longest name's width, so a long one keeps the columns
    for (const Row& r : s.rows) w = std::max(w, r.solver.size());
    out += fmt::format("  {:<{}} {:>9} {:>9} {:>10} {:>7} {:>15} {:>8} {:>7} {:>5} {:>8} {:>7} {:>8}\n",
                       "solver", w, "time [s]", "mean [s]", "psteps/s", "window", "R (+- se)", "err R %",
                       "floor %", "", "err sx %", "floor %", "ledger");
    for (const Row& r : s.rows) {
      if (r.status == "skipped") {
        out += fmt::format("  {:<{}} {}\n", r.solver, w, r.note);
        continue;
      }
      const std::string rr = std::isfinite(r.ratio.mean)
                                 ? fmt::format("{:.4f}+-{}", r.ratio.mean, num(r.ratio.stderr_, "{:.4f}"))
                                 : std::string("-");
      out += fmt::format("  {:<{}} {:>9} {:>9} {:>10} {:>7} {:>15} {:>8} {:>7} {:>5} {:>8} {:>7} {:>8}{}\n",
                         r.solver, w, num(r.seconds, "{:.4g}"), num(r.seconds_mean, "{:.4g}"),
                         num(r.rate, "{:.3g}"), num(r.window_periods, "{:.0f}"), rr, pct(r.ratio_error.error),
                         pct(r.ratio_error.floor), r.ratio_error.verdict, pct(r.sigma_error.error),
                         pct(r.sigma_error.floor), num(r.energy_error, "{:.1e}"),
                         r.status == "scaled" ? "  (scaled)" : "");
      if (!r.note.empty() && r.status != "scaled") out += fmt::format("  {:<{}}   note: {}\n", "", w, r.note);
    }
    for (const Row& r : s.rows)
      if (r.status == "scaled") out += fmt::format("  {}: {}\n", r.solver, r.note);
    // Where the rows read R against where the reference's top is (a diagnostic: a search whose
    // readings sit off the top, or spread about it, reads low by the curvature times that).
    for (const Row& r : s.rows)
      if (r.status == "ok" && r.peak_frequency.n >= 2 && s.have_reference)
        out += fmt::format(
            "  {}: R read at {:.4f} +- {:.4f} Hz over the seeds (sd {:.4f} Hz); the reference's top is "
            "at {:.4g} Hz\n",
            r.solver, r.peak_frequency.mean, r.peak_frequency.stderr_, r.peak_frequency_sd,
            s.reference.resonance_frequency);
    // The same samples read by a parabola (a diagnostic beside every row, see peak_fit.h).
    for (const Row& r : s.rows)
      if (r.ratio_fit.n > 0)
        out += fmt::format(
            "  {}: R read by a parabola through the top samples {:.4f} +- {}, err {} % (floor {} %) {}\n",
            r.solver, r.ratio_fit.mean, num(r.ratio_fit.stderr_, "{:.4f}"), pct(r.ratio_fit_error.error),
            pct(r.ratio_fit_error.floor), r.ratio_fit_error.verdict);
  }
  out += fmt::format(
      "\ntime: particle-steps x the best seconds per particle-step over the seeds (at most {}) on {} "
      "thread(s); mean: mean wall seconds per evaluation on those threads; window: mean measurement periods "
      "per run; errors relative to the reference, "
      "floor = "
      "combined standard error (seeds of the configuration and of the reference); verdict against {} %: ok = "
      "|err| + 2 "
      "floor <= target, ok? = within 2 floors of it, FAIL = beyond; one seed: ok? or FAIL? (its own spread "
      "unknown); sx = sigma_x at the "
      "reference's "
      "resonance (an "
      "extra run per seed, not timed); ledger = worst energy closing error.\n",
      opt.seeds, opt.threads > 0 ? opt.threads : default_threads(), 100 * opt.target);
  return out;
}

std::string speed_factors(const std::vector<SceneResult>& results, const std::string& fast,
                          const std::string& slow) {
  std::string out;
  for (const SceneResult& s : results) {
    const Row* a = find_row(s, fast);
    const Row* b = find_row(s, slow);
    if (!a || !b || !std::isfinite(a->seconds) || !std::isfinite(b->seconds) || a->seconds <= 0) continue;
    out += fmt::format(
        "{}: {} is {:.1f} x faster than {} ({:.4g} s vs {:.4g} s{}); {} error of R {} % (floor {} %): {}\n",
        s.scene.name, fast, b->seconds / a->seconds, slow, a->seconds, b->seconds,
        b->status == "scaled" ? ", the latter scaled" : "", fast, pct(a->ratio_error.error),
        pct(a->ratio_error.floor), a->ratio_error.verdict.empty() ? "not measured" : a->ratio_error.verdict);
  }
  return out;
}

void plot(const std::vector<SceneResult>& results, const std::string& path) {
  const bool svg = path.ends_with(".svg");
  if (!svg && !path.ends_with(".png"))
    throw std::runtime_error(fmt::format("{}: the picture must end in .svg or .png", path));
  const int n = static_cast<int>(results.size());
  const int cols = n <= 1 ? 1 : 2, rows = (n + cols - 1) / cols;
  std::string g;
  g += fmt::format(
      "set multiplot layout {},{} title 'pdamp bench: |error of R| against time (Pareto front in red)'\n",
      rows, cols);
  g += "set logscale xy\nset grid\nset key off\nset xlabel 'time per evaluation [s]'\nset ylabel '|error of "
       "R| [%]'\n";
  g += "set format y '%g'\n";
  int block = 0;
  for (const SceneResult& s : results) {
    struct P {
      double t, e, f;
      std::string name;
    };
    std::vector<P> pts, timed;
    for (const Row& r : s.rows) {
      if (!std::isfinite(r.seconds)) continue;
      if (std::isfinite(r.ratio_error.error))
        pts.push_back({r.seconds, std::max(1e-4, 100 * std::fabs(r.ratio_error.error)),
                       100 * r.ratio_error.floor, r.solver});
      else
        timed.push_back({r.seconds, 0, 0, r.solver});
    }
    std::sort(pts.begin(), pts.end(), [](const P& a, const P& b) { return a.t < b.t; });
    std::vector<P> front;
    for (const P& p : pts)
      if (front.empty() || p.e < front.back().e) front.push_back(p);
    double ymax = 1, ymin = 0.01;
    for (const P& p : pts) ymax = std::max(ymax, p.e + p.f), ymin = std::min(ymin, std::max(1e-4, p.e));
    const double ytop = ymax * 3;
    // Only non-empty data blocks: gnuplot 5.4 crashes on a block of NaN under a log scale.
    std::vector<std::string> clauses = {"1 with lines dashtype 2 lc rgb 'gray' title 'target'"};
    if (!pts.empty()) {
      g += fmt::format("$d{} << EOD\n", block);
      for (const P& p : pts)
        g += fmt::format("{:.6g} {:.6g} {:.6g} {:.6g} \"{}\"\n", p.t, p.e, std::max(ymin / 2, p.e - p.f),
                         p.e + p.f, p.name);
      g += "EOD\n";
      g += fmt::format("$f{} << EOD\n", block);
      for (const P& p : front) g += fmt::format("{:.6g} {:.6g}\n", p.t, p.e);
      g += "EOD\n";
      clauses.push_back(fmt::format("$d{} using 1:2:3:4 with yerrorbars pt 7 lc rgb 'black'", block));
      clauses.push_back(fmt::format("$d{} using 1:2:5 with labels offset 1,0.6 left font ',9'", block));
      clauses.push_back(fmt::format("$f{} using 1:2 with steps lw 2 lc rgb 'red'", block));
    }
    if (!timed.empty()) {
      g += fmt::format("$t{} << EOD\n", block);
      for (const P& p : timed)
        g += fmt::format("{:.6g} {:.6g} \"{} (time only)\"\n", p.t, ytop / 1.5, p.name);
      g += "EOD\n";
      clauses.push_back(fmt::format("$t{} using 1:2 with points pt 6 lc rgb 'blue'", block));
      clauses.push_back(fmt::format("$t{} using 1:2:3 with labels offset 1,-0.6 left font ',9'", block));
    }
    std::string title = s.scene.name;
    if (s.have_reference)
      title += fmt::format(" (R_{{ref}} = {:.4f})", s.reference.ratio);
    else
      title += " (no reference: time only)";
    g += fmt::format("set title {}\nset yrange [{:.3g}:{:.3g}]\n", opt::gnuplot_quote(title), ymin / 2, ytop);
    g += fmt::format("plot {}\n", fmt::join(clauses, ", "));
    ++block;
  }
  g += "unset multiplot\n";
  const std::string why = opt::run_gnuplot(g, path, {640 * cols, 420 * rows});
  if (!why.empty()) throw std::runtime_error(fmt::format("--plot: {}", why));
}

}  // namespace pdamp::bench
