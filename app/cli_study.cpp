// pdamp study: a thin driver over optimize/study.h.
//
// DESIGN is a design file, or a study file: a JSON object that names a design and the fields to
// vary (studies/README.md):
//
//   { "figure": "...", "caption": "...", "claim": "...", "assumed": ["..."], "scale": "...",
//     "design": "../designs/parametric-baseline.json",      relative to the study file
//     "set": ["structure.damping_ratio=0.01", "diameter_normalized=1.3"],
//     "vary": ["clearance_normalized=0.5:6.5:6", "contact.restitution=0.3,0.6,0.9"],
//     "mass_by": "density", "plot_x": "clearance_normalized" }
//
// The command line's --set come after the file's; its --vary, when given, replace the file's.
// A --set of a derived field (clearance_normalized, ...) fixes it for every point.
#include "app/cli_study.h"

#include <fmt/format.h>

#include <filesystem>
#include <fstream>
#include <iostream>
#include <memory>
#include <mutex>
#include <nlohmann/json.hpp>

#include "app/cli_common.h"
#include "exec/limits.h"
#include "exec/output.h"
#include "optimize/study.h"
#include "report/study_report.h"
#include "sim/run.h"

namespace pdamp::cli {
namespace {

using nlohmann::json;
using namespace pdamp::opt;
namespace fs = std::filesystem;

// What a study file says; the design path resolved against the file's folder.
struct StudyFile {
  std::string design;
  std::vector<std::string> sets, vary;
  std::string mass_by, plot_x;
};

std::optional<StudyFile> read_study_file(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return std::nullopt;  // load_design reports it
  json j = json::parse(in, nullptr, /*allow_exceptions=*/false);
  if (j.is_discarded() || !j.is_object() || !j.contains("vary") || j.contains("structure"))
    return std::nullopt;
  StudyFile f;
  auto fail = [&](const std::string& key, const std::string& what) {
    throw DesignError(fmt::format("{}: {}: {}", path, key, what), key);
  };
  auto strings = [&](const std::string& key, std::vector<std::string>& out) {
    if (!j.contains(key)) return;
    const json& v = j.at(key);
    if (!v.is_array()) fail(key, "must be a list of strings");
    for (const json& x : v) {
      if (!x.is_string()) fail(key, "must be a list of strings");
      out.push_back(x.get<std::string>());
    }
  };
  for (auto it = j.begin(); it != j.end(); ++it) {
    const std::string& k = it.key();
    const json& v = it.value();
    if (k == "figure" || k == "caption" || k == "claim" || k == "scale" || k == "description") {
      if (!v.is_string()) fail(k, "must be a string");
    } else if (k == "assumed") {
      if (!v.is_string() && !v.is_array()) fail(k, "must be a string or a list of strings");
    } else if (k == "design" || k == "mass_by" || k == "plot_x") {
      if (!v.is_string()) fail(k, "must be a string");
    } else if (k != "set" && k != "vary") {
      fail(k, "unknown key");
    }
  }
  if (!j.contains("design"))
    fail("design", "required key is missing (the design file the study starts from)");
  const fs::path design = j.at("design").get<std::string>();
  f.design = design.is_absolute() ? design.string()
                                  : (fs::path(path).parent_path() / design).lexically_normal().string();
  strings("set", f.sets);
  strings("vary", f.vary);
  if (j.contains("mass_by")) f.mass_by = j.at("mass_by").get<std::string>();
  if (j.contains("plot_x")) f.plot_x = j.at("plot_x").get<std::string>();
  return f;
}

int run_study_command(StudyArgs& a) {
  std::string plot_x = a.plot_x;
  const Study s = build_study(a, plot_x);
  if (a.resume && a.csv.empty())
    throw UsageError("--resume: needs --csv FILE; the checkpoint is kept beside it");
  const std::string checkpoint = a.csv.empty() ? "" : a.csv + ".checkpoint";
  const std::vector<std::pair<std::string, std::string>> outputs = {
      {"--csv", a.csv},           {"--csv's checkpoint", checkpoint}, {"--plot", a.plot},
      {"--plot-eme", a.plot_eme}, {"--plot-impacts", a.plot_impacts}, {"--plot-filling", a.plot_filling},
      {"--plot-min", a.plot_min}};
  check_outputs(a.common.design_path, outputs);  // the study file (or the design file) ...
  check_outputs(s.base.source, outputs);         // ... and the design a study file names
  if (!a.plot_min.empty() && s.vary.size() < 2)
    throw UsageError("--plot-min: the smallest R over the first field needs a second --vary field");

  check_study_limits(a.common, s);
  const double time_limit = time_limit_seconds(a.common);

  StudyOptions o;
  o.threads = a.common.threads;
  o.stop = &stop_flag();
  // The MPI build's ranks take the points' simulations; without a factory the study keeps
  // scheduling its points on this process's cores itself.
  std::unique_ptr<opt::Runner> runner;
  if (a.common.runner_factory) runner = make_runner(a.common);
  o.runner = runner.get();
  o.csv = a.csv;
  o.resume = a.resume;
  if (a.resume && !std::filesystem::exists(checkpoint))
    fmt::print(stderr, "pdamp: --resume: no checkpoint {}; the study starts from the beginning\n",
               one_line(checkpoint));
  o.progress = [](const StudyProgress& p) {
    const int fresh = p.done - p.refused;
    const int left = p.total - p.done;
    const double eta = fresh > 0 ? p.seconds / fresh * left : 0;
    progress(
        fmt::format("study: {}/{} points ({} refused) | last R = {:.4f} +- {:.4f} | {:.0f} s, ~{:.0f} s left",
                    p.done, p.total, p.refused, p.last ? p.last->ratio : 0.0,
                    p.last ? p.last->ratio_stderr : 0.0, p.seconds, eta));
  };
  StudyResult r;
  const Deadline deadline(time_limit, stop_flag());
  try {
    r = naming_design(s.base, [&] { return run_study(s, o); });
  } catch (const StudyError& e) {
    throw UsageError(e.what());
  }
  end_progress();
  if (r.stopped) {
    end_progress();
    fmt::print(stderr, "pdamp: study stopped{}: {} of {} points done{}\n",
               deadline.reached() ? fmt::format(" at the time limit of {} s", time_limit) : "",
               r.computed + r.refused, grid(s).size(),
               a.csv.empty() ? "; nothing kept (give --csv FILE to keep a checkpoint)"
                             : fmt::format("; the finished simulations are in {}; rerun with --resume",
                                           one_line(checkpoint)));
    return 130;
  }
  const std::string repro =
      reproduce_line("study", a.common,
                     study_flags(a) +
                         output_flags({{"--csv", a.csv},
                                       {"--plot", a.plot},
                                       {"--plot-eme", a.plot_eme},
                                       {"--plot-impacts", a.plot_impacts},
                                       {"--plot-filling", a.plot_filling},
                                       {"--plot-min", a.plot_min}}) +
                         (a.plot_x.empty() ? "" : fmt::format(" --plot-x {}", a.plot_x)));
  if (a.common.json)
    print_json(study_json(s, r, repro));
  else
    fmt::print("{}  wall time {:.1f} s; reproduce: {}\n", study_table(s, r), r.wall_seconds, repro);
  std::FILE* said = a.common.json ? stderr : stdout;  // what was written, beside the answer
  if (!a.csv.empty()) fmt::print(said, "  wrote {}\n", a.csv);

  const std::vector<std::pair<std::string, std::string>> pics = {{a.plot, "ratio"},
                                                                 {a.plot_eme, "eme"},
                                                                 {a.plot_impacts, "impacts"},
                                                                 {a.plot_filling, "filling_ratio"},
                                                                 {a.plot_min, "min_ratio"}};
  for (const auto& [file, y] : pics) {
    if (file.empty()) continue;
    const std::string why = plot_study(s, r, y, plot_x, file);
    if (!why.empty())
      fmt::print(stderr, "pdamp: {}: picture not drawn: {}\n", file, why);
    else
      fmt::print(said, "  wrote {}\n", file);
  }
  return 0;
}

}  // namespace

void check_study_limits(const Common& c, const Study& s) {
  for (const std::vector<double>& values : grid(s)) {
    Design d;
    try {
      d = point_design(s, values);
    } catch (const DesignError&) {
      continue;  // refused as a point by the study itself
    }
    check_limits(c, d, band_frequencies(d, s.peak.max_points + 2 + s.peak.sharp_budget(d.particles.count)));
  }
}

Study build_study(const StudyArgs& a, std::string& plot_x, const nlohmann::json* design) {
  std::string design_path = a.common.design_path;
  std::vector<std::string> sets, vary = a.vary;
  std::string mass_by = a.mass_by;
  std::optional<StudyFile> f;
  if (!design) f = read_study_file(a.common.design_path);
  if (f) {
    design_path = f->design;
    sets = f->sets;
    if (vary.empty()) vary = f->vary;
    if (mass_by.empty()) mass_by = f->mass_by;
    if (plot_x.empty()) plot_x = f->plot_x;
  }
  sets.insert(sets.end(), a.common.sets.begin(), a.common.sets.end());
  std::vector<Override> plain;
  std::vector<FieldValues> fixed;
  for (const std::string& s : sets) {
    Override o = parse_override(s);
    if (derived_of(o.path) == Derived::none) {
      plain.push_back(o);
      continue;
    }
    if (!o.value.is_number())
      throw UsageError(fmt::format("--set {}: must be a number (got {})", o.path, o.value.dump()));
    FieldValues fv;
    fv.name = o.path;
    fv.derived = derived_of(o.path);
    fv.values = {o.value.get<double>()};
    fixed.push_back(fv);
  }
  if (a.common.seed) plain.push_back({"simulation.seed", json(*a.common.seed)});
  Design base = design ? load_design_json(*design, design_path, plain) : load_design(design_path, plain);
  if (vary.empty())
    throw UsageError("--vary: give one or two fields to vary, NAME=FROM:TO:COUNT or NAME=V1,V2,...");
  try {
    std::vector<FieldValues> axes;
    for (const std::string& v : vary) {
      const std::string name = v.substr(0, v.find('='));
      axes.push_back(parse_vary(v, integer_path(base.raw, name)));
    }
    return naming_design(base,
                         [&] { return make_study(base, fixed, axes, parse_mass_by(mass_by, "--mass-by")); });
  } catch (const StudyError& e) {
    throw UsageError(e.what());
  }
}

std::string study_flags(const StudyArgs& a) {
  std::string x;
  for (const std::string& v : a.vary) x += fmt::format(" --vary '{}'", v);
  if (!a.mass_by.empty()) x += " --mass-by " + a.mass_by;
  return x.empty() ? x : x.substr(1);
}

void add_study_commands(CLI::App& app, std::vector<std::function<int()>>& runners,
                        const RunnerFactory& runner_factory) {
  auto a = std::make_shared<StudyArgs>();
  CLI::App* s = app.add_subcommand(
      "study", "Parametric study: R, EME, impact and filling ratios over a grid of one or two fields");
  add_common(s, a->common);
  add_run_limits(s, a->common);
  a->common.runner_factory = runner_factory;
  s->add_option("--vary", a->vary,
                "NAME=FROM:TO:COUNT[:log] or NAME=V1,V2,...: a --set path or sigma_x0, clearance_normalized, "
                "length_normalized, "
                "diameter_normalized, width_normalized, mass_ratio (once or twice)");
  s->add_option("--mass-by", a->mass_by,
                "Particle field that keeps (or reaches) the mass ratio: count, diameter, density or none");
  s->add_option("--csv", a->csv,
                "Write the points as CSV in grid order when the study finishes (a checkpoint CSV.checkpoint "
                "while it runs)");
  s->add_flag("--resume", a->resume,
              "Continue a stopped study from the checkpoint beside --csv FILE (same design and settings)");
  s->add_option("--plot", a->plot, "SVG of R against the first field, one curve per value of the second");
  s->add_option("--plot-eme", a->plot_eme, "SVG of EME against the first field");
  s->add_option("--plot-impacts", a->plot_impacts, "SVG of the useful and harmful impact ratios");
  s->add_option("--plot-filling", a->plot_filling, "SVG of the volumetric filling ratio");
  s->add_option("--plot-min", a->plot_min, "SVG of the smallest R over the first field against the second");
  s->add_option("--plot-x", a->plot_x,
                "Abscissa of the pictures: a field or result column (default: the first field)");
  runners.push_back([s, a] { return s->parsed() ? run_study_command(*a) : -1; });
}

}  // namespace pdamp::cli
