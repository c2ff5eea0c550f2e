#include "report/report.h"

#include <fmt/format.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <optional>

#include "exec/output.h"
#include "exec/runner.h"
#include "report/gnuplot.h"
#include "report/states.h"
#include "sim/response.h"

namespace pdamp::opt {
namespace {

using nlohmann::json;
namespace fs = std::filesystem;

double margin_of(const Margin& m) {
  return m.high - m.low;
}

json point_json(const DesignPoint& p) {
  return {{"length_x", p.length}, {"count", p.count},         {"diameter", p.diameter},
          {"density", p.density}, {"amplitude", p.amplitude}, {"gap_clearance", p.clearance()}};
}

// How a side of a margin ended, as a sentence; empty when bisected to the resolution.
std::string edge_note(const Margin& m, bool low, bool clearance) {
  const std::string& end = low ? m.low_end : m.high_end;
  const char* side = clearance ? (low ? "small-clearance" : "large-clearance") : (low ? "lower" : "upper");
  if (end == "bracketed") return "";
  if (end.empty()) return fmt::format("the {} side was not scanned", side);
  if (end == "coarse") {
    const double w = low ? m.low_width : m.high_width;
    return fmt::format(
        "the {} edge is interpolated across a bracket of {}: the scan ran out of evaluations or time "
        "before bisecting it",
        side, clearance ? fmt::format("{:.2f} mm", 1e3 * w) : fmt::format("{:.2f} a", w));
  }
  if (end == "budget")
    return fmt::format(
        "the {} edge was not reached: the scan ran out of evaluations or time first, so the margin is a "
        "lower bound",
        side);
  return fmt::format(
      "R stayed within the tolerance to the end of the scan's range on the {} side, so the margin is a "
      "lower bound",
      side);
}

std::string stem_of(const std::string& path) {
  fs::path p(path);
  return (p.parent_path() / p.stem()).string();
}

std::string bare_block(const OptimizeResult& r, double amplitude) {
  const Design& d = r.design;
  std::string s = "$bare << EOD\n";
  const int n = 400;
  for (int i = 0; i <= n; ++i) {
    const double f = d.excitation.band_lo + (d.excitation.band_hi - d.excitation.band_lo) * i / n;
    s += fmt::format("{:.6g} {:.6g}\n", f,
                     1e3 * sigma_x0(f, d.structure.natural_frequency, d.structure.damping_ratio, amplitude));
  }
  return s + "EOD\n";
}

std::string response_script(const OptimizeResult& r) {
  const Evaluation& e = r.best.eval;
  std::string s = bare_block(r, e.point.amplitude);
  s += "$opt << EOD\n";
  for (const FrequencyResult& f : r.response)
    s += fmt::format("{:.6g} {:.6g} {:.6g}\n", f.frequency, 1e3 * f.sigma_x, 1e3 * f.sigma_x_stderr);
  s += "EOD\n";
  s += "set title 'Response of the optimum against the bare structure'\n"
       "set xlabel 'excitation frequency f [Hz]'\nset ylabel 'r.m.s. displacement [mm]'\n"
       "set logscale y\nset grid\nset key top right\n";
  s += fmt::format(
      "plot $bare using 1:2 with lines lw 2 lc rgb '#888888' title 'bare structure σ_{{x0}} (closed form)', "
      "$opt using 1:2:3 with yerrorlines lw 2 pt 7 lc rgb '#1f5fbf' title 'optimum σ_x (N = {}, gap {:.2f} "
      "mm)'\n",
      e.point.count, 1e3 * e.point.clearance());
  return s;
}

std::string clearance_script(const OptimizeResult& r) {
  const double s0 = r.sigma_x0_max;
  std::string s = "$line << EOD\n";
  for (const Evaluation& e : r.line)
    s += fmt::format("{:.6g} {:.6g} {:.6g}\n", e.point.clearance() / s0, e.ratio, e.ratio_stderr);
  s += "EOD\n$opt << EOD\n";
  s += fmt::format("{:.6g} {:.6g} {:.6g}\n", r.best.gap_clearance_normalized, r.best.eval.ratio,
                   r.best.eval.ratio_stderr);
  s += "EOD\n";
  s += fmt::format("set title 'R against the gap clearance (N = {}, d = {:.3f} mm)'\n",
                   r.best.eval.point.count, 1e3 * r.best.eval.point.diameter);
  s += "set xlabel 'normalised gap clearance (d_x - d) / σ_{x0}'\nset ylabel 'R = max σ_x / max σ_{x0}'\n"
       "set grid\nset key below\n";
  s += fmt::format(
      "set arrow from graph 0, first {0:.6g} to graph 1, first {0:.6g} nohead dt 2 lc rgb '#c03030'\n",
      r.clearance.threshold);
  s += fmt::format(
      "set arrow from first {0:.6g}, graph 0 to first {0:.6g}, graph 1 nohead dt 3 lc rgb '#308030'\n",
      r.clearance.low / s0);
  s += fmt::format(
      "set arrow from first {0:.6g}, graph 0 to first {0:.6g}, graph 1 nohead dt 3 lc rgb '#308030'\n",
      r.clearance.high / s0);
  s += fmt::format(
      "plot $line using 1:2:3 with yerrorlines lw 2 pt 7 lc rgb '#1f5fbf' title 'evaluated designs', "
      "$opt using 1:2:3 with yerrorbars pt 9 ps 2 lc rgb '#c03030' title 'optimum; dashed: R_{{opt}} (1 + "
      "{}); dotted: margin'\n",
      r.clearance.tolerance);
  return s;
}

std::string convergence_script(const OptimizeResult& r) {
  std::string s = "$search << EOD\n";
  for (const HistoryEntry& h : r.history)
    if (h.phase == "search")
      s += fmt::format("{} {:.6g} {:.6g} {:.6g}\n", h.index + 1, h.ratio, h.ratio_stderr, h.best_so_far);
  s += "EOD\n$other << EOD\n";
  for (const HistoryEntry& h : r.history)
    if (h.phase != "search") s += fmt::format("{} {:.6g} {:.6g}\n", h.index + 1, h.ratio, h.ratio_stderr);
  s += "EOD\n";
  s += "set title 'Convergence history'\nset xlabel 'evaluation'\nset ylabel 'R'\nset grid\nset key top "
       "right\n";
  bool other = false;
  for (const HistoryEntry& h : r.history) other |= h.phase != "search";
  s += "plot $search using 1:2:3 with yerrorbars pt 7 lc rgb '#1f5fbf' title 'search evaluations', "
       "$search using 1:4 with steps lw 2 lc rgb '#c03030' title 'best so far'";
  if (other) s += ", $other using 1:2:3 with yerrorbars pt 6 lc rgb '#888888' title 'robustness scans'";
  return s + "\n";
}

std::string fmt_mm(double m) {
  return fmt::format("{:.3f}", 1e3 * m);
}

// What the particles do at the optimum's deciding sample, over its replicates: the impacts in
// the measurement window (docs/model.md section 4's kinds and EME) and where the energy went over
// each run (from rest, transient included: the ledger is kept over the whole run).
struct PeakPhysics {
  double frequency = 0;
  int replicates = 0;
  double window_periods = 0;  // summed over the replicates
  ImpactTally impacts;
  double eme = 0;
  double contact = 0, friction = 0, structure = 0;  // dissipated [J], summed
  double dissipated() const { return contact + friction + structure; }
  double per_period() const { return window_periods > 0 ? impacts.total() / window_periods : 0.0; }
  double share(std::int64_t n) const {
    return impacts.total() > 0 ? static_cast<double>(n) / impacts.total() : 0;
  }
};

std::optional<PeakPhysics> peak_physics(const Evaluation& e) {
  const FrequencyResult* top = deciding_sample(e);
  if (!top || top->replicates.empty()) return std::nullopt;
  PeakPhysics p;
  p.frequency = top->frequency;
  p.replicates = static_cast<int>(top->replicates.size());
  p.impacts = top->impacts;
  p.eme = top->eme;
  for (const RunResult& r : top->replicates) {
    p.window_periods += r.window_periods;
    p.contact += r.energy.contact_damping;
    p.friction += r.energy.friction;
    p.structure += r.energy.structure_damping;
  }
  return p;
}

// The seeds' states at the optimum's peak sample (sim/states.h).
SeedStates peak_states(const Evaluation& e) {
  const FrequencyResult* at = nullptr;
  for (const FrequencyResult& f : e.samples)
    if (!at || std::fabs(f.frequency - e.peak_frequency) < std::fabs(at->frequency - e.peak_frequency))
      at = &f;
  return at ? seed_states(at->replicates) : SeedStates{};
}

std::string percent(double x) {
  if (x > 0 && x < 0.0005) return "< 0.1 %";
  return x > 0 && x < 0.0995 ? fmt::format("{:.1f} %", 100 * x) : fmt::format("{:.0f} %", 100 * x);
}

// Why the search stopped. With several counts each ran its own search on a share of
// search.max_evals, so each count's reason is given: the last count's alone ("max_evals (4)
// reached" under a max_evals of 8) reads as if the setting had been ignored.
std::string search_summary(const OptimizeResult& r) {
  std::vector<std::string> per;
  for (const CountSearch& cs : r.counts)
    if (cs.feasible) per.push_back(fmt::format("N = {}: {}", cs.count, cs.outcome.stop_reason));
  if (per.size() < 2) return r.stop_reason;
  return fmt::format("search.max_evals {} shared over {} counts; {}", r.spec.max_evals, per.size(),
                     fmt::join(per, "; "));
}

}  // namespace

nlohmann::json result_json(const OptimizeResult& r, const std::string& reproduce) {
  const Evaluation& e = r.best.eval;
  const DesignPoint& p = e.point;
  const double s0 = r.sigma_x0_max;
  json j;
  j["design"] = r.design.name;
  j["algorithm"] = algorithm_name(r.spec.algorithm);
  j["evaluations"] = r.evaluations;
  j["simulations"] = r.simulations;
  j["cache_hits"] = r.cache_hits;
  j["found"] = r.found;
  j["best"] = {
      {"length_x", p.length},
      {"count", p.count},
      {"diameter", p.diameter},
      {"density", p.density},
      {"gap_clearance", r.best.gap_clearance},
      {"gap_clearance_normalized", r.best.gap_clearance_normalized},
      {"ratio", e.ratio},
      {"ratio_stderr", e.ratio_stderr},
      {"peak_frequency_hz", e.peak_frequency},
      {"filling_ratio", r.best.filling_ratio},
      {"mass_ratio", r.best.mass_ratio},
      {"amplitude", p.amplitude},
      {"replicates", e.replicates},
      {"frequencies", e.samples.size()},
      {"grid_fallback", e.grid_fallback},
      {"feasible", r.best.feasible},
      {"violations", r.best.violations},
      {"found_in", r.best.found_in},
      {"settled", r.best.settled},
      {"fresh_seeds", r.best.fresh_seeds},
      {"fresh_ratio", r.best.fresh_seeds > 0 ? json(r.best.fresh_ratio) : json(nullptr)},
      {"fresh_ratio_stderr", r.best.fresh_seeds > 0 ? json(r.best.fresh_ratio_stderr) : json(nullptr)},
      {"on_bound", r.best.on_bound},
      {"states", states_json(peak_states(e))}};
  if (const auto pk = peak_physics(e)) {
    const ImpactTally& t = pk->impacts;
    j["best"]["at_peak"] = {{"frequency_hz", pk->frequency},
                            {"replicates", pk->replicates},
                            {"window_periods", pk->window_periods},
                            {"impacts", tally_json(t)},
                            {"useful_ratio", pk->share(t.useful)},
                            {"harmful_ratio", pk->share(t.harmful)},
                            {"eme", pk->eme},
                            {"dissipated_from_rest_j",
                             {{"contact_damping", pk->contact},
                              {"friction", pk->friction},
                              {"structure_damping", pk->structure}}}};
  }
  const Margin& c = r.clearance;
  j["robustness"] = {{"tolerance", c.tolerance},
                     {"threshold", c.threshold},
                     {"clearance_low", c.low},
                     {"clearance_high", c.high},
                     {"clearance_low_normalized", c.low / s0},
                     {"clearance_high_normalized", c.high / s0},
                     {"margin", margin_of(c)},
                     {"margin_normalized", margin_of(c) / s0},
                     {"low_bracketed", c.low_bracketed},
                     {"high_bracketed", c.high_bracketed},
                     {"low_end", c.low_end},
                     {"high_end", c.high_end},
                     {"low_bracket_width", c.low_width},
                     {"high_bracket_width", c.high_width},
                     {"steeper_side", c.steeper},
                     {"evaluations", c.evaluations}};
  if (r.have_amplitude) {
    const Margin& a = r.amplitude;
    j["robustness"]["amplitude"] = {{"factor_low", a.low},
                                    {"factor_high", a.high},
                                    {"amplitude_low", a.low * p.amplitude},
                                    {"amplitude_high", a.high * p.amplitude},
                                    {"low_bracketed", a.low_bracketed},
                                    {"high_bracketed", a.high_bracketed},
                                    {"low_end", a.low_end},
                                    {"high_end", a.high_end},
                                    {"steeper_side", a.steeper},
                                    {"evaluations", a.evaluations}};
  }
  json counts = json::array();
  for (const CountSearch& cs : r.counts)
    counts.push_back({{"count", cs.count},
                      {"feasible", cs.feasible},
                      {"note", cs.note},
                      {"evaluations", cs.outcome.evaluations},
                      {"best_ratio", cs.outcome.found ? json(cs.outcome.f.value) : json(nullptr)},
                      {"best_length_x", cs.outcome.found ? json(cs.outcome.x[0]) : json(nullptr)},
                      {"stop_reason", cs.outcome.stop_reason},
                      {"nlopt_result", cs.outcome.nlopt_result}});
  j["counts"] = counts;
  json hist = json::array();
  for (const HistoryEntry& h : r.history) {
    json x = point_json(h.point);
    x.update({{"index", h.index},
              {"phase", h.phase},
              {"ratio", h.ratio},
              {"ratio_stderr", h.ratio_stderr},
              {"peak_frequency_hz", h.peak_frequency},
              {"best_so_far", h.best_so_far},
              {"runs", h.runs},
              {"grid_fallback", h.grid_fallback}});
    hist.push_back(x);
  }
  j["history"] = hist;
  json conf = json::array();
  for (const Confirmation& c : r.confirmations) {
    json x = point_json(c.point);
    x.update({{"ratio_before", c.ratio_before},
              {"ratio_stderr_before", c.ratio_stderr_before},
              {"replicates_before", c.replicates_before},
              {"ratio", c.ratio},
              {"ratio_stderr", c.ratio_stderr},
              {"replicates", c.replicates},
              {"peak_frequency_hz", c.peak_frequency},
              {"chosen", c.chosen}});
    conf.push_back(x);
  }
  j["confirmation"] = conf;
  json resp = json::array();
  for (const FrequencyResult& f : r.response)
    resp.push_back({{"frequency_hz", f.frequency},
                    {"sigma_x", f.sigma_x},
                    {"sigma_x_stderr", f.sigma_x_stderr},
                    {"sigma_x0", f.sigma_x0},
                    {"replicates", f.replicates.size()}});
  j["response"] = resp;
  j["response_max_ratio"] = r.response_max_ratio;
  j["sigma_x0_max"] = s0;
  j["stop_reason"] = r.stop_reason;
  j["notes"] = r.notes;
  j["seeds"] = r.seeds;
  j["simulation"] = {{"periods", r.design.simulation.periods},
                     {"transient_periods", r.design.simulation.transient_periods},
                     {"replicates", r.design.simulation.replicates},
                     {"steps_per_contact", resolved_steps_per_contact(r.design)},
                     {"seed", r.design.simulation.seed}};
  j["settings"] = to_json(r.spec);
  j["wall_seconds"] = r.wall_seconds;
  j["reproduce"] = reproduce;
  return j;
}

std::string text_report(const OptimizeResult& r, const std::string& reproduce) {
  if (!r.found)
    return fmt::format("{}: no feasible design was evaluated ({})\n", r.design.name, r.stop_reason);
  const Evaluation& e = r.best.eval;
  const DesignPoint& p = e.point;
  const double s0 = r.sigma_x0_max;
  std::string s;
  s += fmt::format("{}: optimum by {} after {} evaluations ({} simulations, {} cache hits) in {:.0f} s\n",
                   r.design.name, algorithm_name(r.spec.algorithm), r.evaluations, r.simulations,
                   r.cache_hits, r.wall_seconds);
  s += fmt::format("  particles   N = {} x {} cavit{}, d = {} mm, density {:.5g} kg/m^3 (mu = {:.4f})\n",
                   p.count, r.design.container.units, r.design.container.units > 1 ? "ies" : "y",
                   fmt_mm(p.diameter), p.density, r.best.mass_ratio);
  s += fmt::format("  container   dx = {} mm (dy {} mm, dz {} mm), filling ratio {:.4f}\n", fmt_mm(p.length),
                   fmt_mm(r.design.container.width), fmt_mm(r.design.container.height), r.best.filling_ratio);
  s +=
      fmt::format("  R           {:.4f} +- {:.4f}  (peak at {:.3f} Hz, {} replicates; bare peak {:.3f} mm)\n",
                  e.ratio, e.ratio_stderr, e.peak_frequency, e.replicates, 1e3 * s0);
  s += states_text(peak_states(e));
  s += fmt::format("  clearance   dx - d = {} mm = {:.2f} sigma_x0\n", fmt_mm(r.best.gap_clearance),
                   r.best.gap_clearance_normalized);
  if (const auto pk = peak_physics(e)) {
    const ImpactTally& t = pk->impacts;
    s += fmt::format(
        "  impacts     at {:.3f} Hz: {:.1f} a period; useful {}, harmful {} of all (other walls {}, between "
        "particles {}); EME {:.3f}\n",
        pk->frequency, pk->per_period(), percent(pk->share(t.useful)), percent(pk->share(t.harmful)),
        percent(pk->share(t.other_wall)), percent(pk->share(t.particle)), pk->eme);
    if (pk->dissipated() > 0)
      s += fmt::format(
          "  dissipated  contact dashpots {}, friction {}, the structure's own damping {} (each run, from "
          "rest)\n",
          percent(pk->contact / pk->dissipated()), percent(pk->friction / pk->dissipated()),
          percent(pk->structure / pk->dissipated()));
  }
  const Margin& c = r.clearance;
  s += fmt::format(
      "  robustness  R <= {:.4f} (R_opt (1 + {})) for clearance in [{}, {}] mm: margin {} mm = {:.2f} "
      "sigma_x0",
      c.threshold, c.tolerance, fmt_mm(c.low), fmt_mm(c.high), fmt_mm(margin_of(c)), margin_of(c) / s0);
  s += c.steeper.empty() ? "\n"
                         : fmt::format("; steeper on the {} side\n",
                                       c.steeper == "low" ? "small-clearance" : "large-clearance");
  for (bool low : {true, false})
    if (!edge_note(c, low, true).empty()) s += fmt::format("              ({})\n", edge_note(c, low, true));
  if (r.have_amplitude) {
    const Margin& a = r.amplitude;
    s += fmt::format("  amplitude   within the tolerance from {:.2f} a to {:.2f} a (a = {:.4g} m){}{}\n",
                     a.low, a.high, p.amplitude,
                     edge_note(a, true, false).empty() ? "" : "; " + edge_note(a, true, false),
                     edge_note(a, false, false).empty() ? "" : "; " + edge_note(a, false, false));
  }
  s += fmt::format("  search      {}\n", search_summary(r));
  for (const Confirmation& c : r.confirmations)
    s += fmt::format(
        "  confirmed   N = {}, dx = {} mm: R {:.4f} +- {:.4f} ({} replicates) -> {:.4f} +- {:.4f} ({}){}\n",
        c.point.count, fmt_mm(c.point.length), c.ratio_before, c.ratio_stderr_before, c.replicates_before,
        c.ratio, c.ratio_stderr, c.replicates, c.chosen ? ": the optimum" : "");
  if (r.best.fresh_seeds > 0)
    s += fmt::format(
        "  unchosen    R = {:.4f} +- {:.4f} on the {} confirmation seeds alone, which did not choose it\n",
        r.best.fresh_ratio, r.best.fresh_ratio_stderr, r.best.fresh_seeds);
  if (r.best.found_in != "search") s += fmt::format("  found in    the {} phase\n", r.best.found_in);
  for (const std::string& b : r.best.on_bound)
    s += fmt::format("  ON BOUND    the optimum is on the {}: widen it, the optimum may lie beyond\n", b);
  for (const std::string& n : r.notes) s += fmt::format("  note        {}\n", n);
  if (!r.best.feasible)
    for (const std::string& v : r.best.violations) s += fmt::format("  VIOLATION   {}\n", v);
  s += fmt::format("  reproduce   {}\n", reproduce);
  return s;
}

std::vector<std::string> write_markdown_report(const OptimizeResult& r, const std::string& path,
                                               const std::string& reproduce, const std::string& format) {
  check_writable(path);
  std::vector<std::string> written;
  const std::string stem = stem_of(path);
  const std::string base = fs::path(stem).filename().string();
  struct Pic {
    std::string file, title, script;
  };
  std::vector<Pic> pics;
  if (r.found) {
    const std::string ext = format == "png" ? ".png" : ".svg";
    pics.push_back(
        {stem + "-response" + ext, "Response of the optimum against the bare structure", response_script(r)});
    pics.push_back({stem + "-clearance" + ext, "R against the gap clearance", clearance_script(r)});
    pics.push_back({stem + "-convergence" + ext, "Convergence history", convergence_script(r)});
  }
  std::vector<std::string> pic_lines;
  for (const Pic& p : pics) {
    const std::string why = run_gnuplot(p.script, p.file);
    if (why.empty()) {
      written.push_back(p.file);
      pic_lines.push_back(fmt::format("![{}]({})\n", p.title, fs::path(p.file).filename().string()));
    } else {
      pic_lines.push_back(fmt::format("*({}: picture not drawn: {})*\n", p.title, why));
    }
  }

  const Evaluation& e = r.best.eval;
  const DesignPoint& p = e.point;
  const double s0 = r.sigma_x0_max;
  std::string m;
  m += fmt::format("# Particle-damper design report: {}\n\n", r.design.name);
  if (!r.design.description.empty()) m += fmt::format("> {}\n\n", r.design.description);
  if (!r.found) {
    m += fmt::format("No feasible design was evaluated: {}.\n", r.stop_reason);
  } else {
    m += "## Optimum\n\n| quantity | value |\n|---|---|\n";
    m += fmt::format("| particles | N = {} per cavity, {} cavit{} |\n", p.count, r.design.container.units,
                     r.design.container.units > 1 ? "ies" : "y");
    m += fmt::format("| particle diameter d | {} mm |\n| density | {:.5g} kg/m^3 |\n", fmt_mm(p.diameter),
                     p.density);
    m += fmt::format("| mass ratio mu | {:.4f} |\n", r.best.mass_ratio);
    m += fmt::format("| container length dx | {} mm (dy {} mm, dz {} mm) |\n", fmt_mm(p.length),
                     fmt_mm(r.design.container.width), fmt_mm(r.design.container.height));
    m += fmt::format("| gap clearance dx - d | {} mm = {:.3f} sigma_x0 |\n", fmt_mm(r.best.gap_clearance),
                     r.best.gap_clearance_normalized);
    m += fmt::format("| filling ratio | {:.4f} |\n", r.best.filling_ratio);
    m += fmt::format(
        "| **R = max sigma_x / max sigma_x0** | **{:.4f} +- {:.4f}** ({} replicates at the peak) |\n",
        e.ratio, e.ratio_stderr, e.replicates);
    m += fmt::format("| peak frequency | {:.3f} Hz (bare: {:.3f} mm r.m.s. at the band maximum) |\n",
                     e.peak_frequency, 1e3 * s0);
    m += fmt::format("| constraints | {} |\n\n", r.best.feasible ? "all satisfied" : "VIOLATED");
    if (const auto pk = peak_physics(e)) {
      const ImpactTally& t = pk->impacts;
      m += "## What the particles do at the peak\n\n";
      m += fmt::format(
          "At {:.3f} Hz, where R is read, over its {} replicate(s) ({:.0f} measured periods in all). "
          "An impact is one contact episode; on a wall across x it is useful when its force opposes "
          "the container's velocity, harmful otherwise (docs/model.md section 4).\n\n",
          pk->frequency, pk->replicates, pk->window_periods);
      m += "| quantity | value |\n|---|---|\n";
      m += fmt::format("| impacts a period | {:.1f} |\n", pk->per_period());
      m += fmt::format("| useful / harmful, of all impacts | {} / {} |\n", percent(pk->share(t.useful)),
                       percent(pk->share(t.harmful)));
      m += fmt::format("| on the other walls / between particles | {} / {} |\n",
                       percent(pk->share(t.other_wall)), percent(pk->share(t.particle)));
      m += fmt::format("| effective momentum exchange EME | {:.3f} |\n", pk->eme);
      if (pk->dissipated() > 0)
        m += fmt::format(
            "| energy dissipated (each run from rest): contact dashpots / friction / the structure's own "
            "damping | {} / {} / {} |\n",
            percent(pk->contact / pk->dissipated()), percent(pk->friction / pk->dissipated()),
            percent(pk->structure / pk->dissipated()));
      m += "\n";
    } else if (e.peak_fitted) {
      m += "## What the particles do at the peak\n\nR is the top of a parabola fitted through the samples "
           "(search.peak.estimate = fit), so no one sample decides it, and no impact counts are given.\n\n";
    }
    if (!r.confirmations.empty()) {
      m += "## How the optimum was chosen\n\n";
      m += fmt::format(
          "Of the search's designs within {:g} standard errors of its lowest R, the lowest {} at most get {} "
          "more "
          "replicates (further seeds, at the samples that decide their maximum), and the optimum is the "
          "lowest R on the pooled seeds of those confirmed ({} here{}):\n\n",
          2 * r.spec.noise_factor, r.spec.confirm_candidates, r.spec.confirm_replicates,
          r.confirmations.size(), r.confirmation_cut ? ", cut short by the time limit" : "");
      m += "| N | dx [mm] | d [mm] | R as searched | +- | replicates | R pooled | +- | replicates | |\n"
           "|---|---|---|---|---|---|---|---|---|---|\n";
      for (const Confirmation& c : r.confirmations)
        m += fmt::format("| {} | {} | {} | {:.4f} | {:.4f} | {} | {:.4f} | {:.4f} | {} | {} |\n",
                         c.point.count, fmt_mm(c.point.length), fmt_mm(c.point.diameter), c.ratio_before,
                         c.ratio_stderr_before, c.replicates_before, c.ratio, c.ratio_stderr, c.replicates,
                         c.chosen ? "**optimum**" : "");
      const Confirmation& first = r.confirmations.front();
      if (!first.chosen)
        m += fmt::format(
            "\nThe search's lowest reading, N = {} at dx = {} mm (R {:.4f} +- {:.4f} on {} replicates), "
            "did not hold on the pooled seeds ({:.4f} +- {:.4f} on {}).\n",
            first.point.count, fmt_mm(first.point.length), first.ratio_before, first.ratio_stderr_before,
            first.replicates_before, first.ratio, first.ratio_stderr, first.replicates);
      // A runner-up within the noise is as good a design on this evidence; the client may prefer it.
      const auto chosen =
          std::find_if(r.confirmations.begin(), r.confirmations.end(), [](auto& c) { return c.chosen; });
      for (const Confirmation& c : r.confirmations)
        if (!c.chosen && chosen != r.confirmations.end() &&
            c.ratio - chosen->ratio <= 2 * std::hypot(c.ratio_stderr, chosen->ratio_stderr))
          m += fmt::format(
              "\nN = {} at dx = {} mm is within the noise of the optimum (R higher by {:.4f} +- {:.4f}): "
              "on this evidence as good a design.\n",
              c.point.count, fmt_mm(c.point.length), c.ratio - chosen->ratio,
              std::hypot(c.ratio_stderr, chosen->ratio_stderr));
      m += "\n";
    }
    const Margin& c = r.clearance;
    m += "## Robustness\n\n";
    m += fmt::format(
        "With N, d and the density held, R stays within R_opt (1 + {}) = {:.4f} for gap clearances from "
        "**{} mm to {} mm** ({:.2f} to {:.2f} sigma_x0): a margin of **{} mm = {:.2f} sigma_x0**.",
        c.tolerance, c.threshold, fmt_mm(c.low), fmt_mm(c.high), c.low / s0, c.high / s0,
        fmt_mm(margin_of(c)), margin_of(c) / s0);
    if (!c.steeper.empty())
      m += fmt::format(" R rises faster on the {} side: err towards {} clearance.",
                       c.steeper == "low" ? "small-clearance" : "large-clearance",
                       c.steeper == "low" ? "a larger" : "a smaller");
    m += "\n\n";
    for (bool low : {true, false})
      if (!edge_note(c, low, true).empty()) m += fmt::format("Note: {}.\n\n", edge_note(c, low, true));
    if (r.have_amplitude) {
      const Margin& a = r.amplitude;
      m += fmt::format(
          "With the container held, the excitation amplitude may range from **{:.2f} a to {:.2f} a** "
          "(a = {:.4g} m) before R leaves the tolerance{}{}.\n\n",
          a.low, a.high, p.amplitude,
          edge_note(a, true, false).empty() ? "" : " (" + edge_note(a, true, false) + ")",
          edge_note(a, false, false).empty() ? "" : " (" + edge_note(a, false, false) + ")");
    }
    m += "## Pictures\n\n";
    for (const std::string& l : pic_lines) m += l + "\n";
    m += "## R against the gap clearance\n\n| dx [mm] | gap [mm] | gap / sigma_x0 | R | +- | peak [Hz] "
         "|\n|---|---|---|---|---|---|\n";
    for (const Evaluation& x : r.line)
      m += fmt::format("| {} | {} | {:.3f} | {:.4f} | {:.4f} | {:.3f} |\n", fmt_mm(x.point.length),
                       fmt_mm(x.point.clearance()), x.point.clearance() / s0, x.ratio, x.ratio_stderr,
                       x.peak_frequency);
    m += "\n## Response of the optimum\n\n| f [Hz] | sigma_x [mm] | +- | sigma_x0 [mm] | replicates "
         "|\n|---|---|---|---|---|\n";
    for (const FrequencyResult& f : r.response)
      m += fmt::format("| {:.4f} | {:.4f} | {:.4f} | {:.4f} | {} |\n", f.frequency, 1e3 * f.sigma_x,
                       1e3 * f.sigma_x_stderr, 1e3 * f.sigma_x0, f.replicates.size());
  }
  m += "\n## Convergence history\n\n| # | phase | N | dx [mm] | d [mm] | a / a0 | R | +- | best so far | "
       "peak [Hz] | runs |\n"
       "|---|---|---|---|---|---|---|---|---|---|---|\n";
  const double a0 = r.design.excitation.amplitude;
  for (const HistoryEntry& h : r.history)
    m += fmt::format("| {} | {} | {} | {} | {} | {:.3f} | {:.4f} | {:.4f} | {:.4f} | {:.3f} | {}{} |\n",
                     h.index + 1, h.phase, h.point.count, fmt_mm(h.point.length), fmt_mm(h.point.diameter),
                     h.point.amplitude / a0, h.ratio, h.ratio_stderr, h.best_so_far, h.peak_frequency, h.runs,
                     h.grid_fallback ? " (grid)" : "");
  m += "\n## Search\n\n";
  for (const CountSearch& cs : r.counts) {
    if (!cs.feasible)
      m += fmt::format("- N = {}: skipped, {}\n", cs.count, cs.note);
    else
      m += fmt::format("- N = {}: {} evaluations, best R {:.4f} at dx = {} mm; stopped: {}\n", cs.count,
                       cs.outcome.evaluations, cs.outcome.found ? cs.outcome.f.value : 0.0,
                       cs.outcome.found ? fmt_mm(cs.outcome.x[0]) : "-", cs.outcome.stop_reason);
  }
  m += fmt::format("\n{} design evaluations, {} simulations, {} cache hits, wall time {:.0f} s.\n",
                   r.evaluations, r.simulations, r.cache_hits, r.wall_seconds);
  if (r.best.fresh_seeds > 0)
    m += fmt::format("\nOn the {} confirmation seeds alone, which did not choose it, R = {:.4f} +- {:.4f}.\n",
                     r.best.fresh_seeds, r.best.fresh_ratio, r.best.fresh_ratio_stderr);
  if (r.best.found_in != "search")
    m += fmt::format(
        "\nThe optimum is an evaluation of the {} phase: it read lower than the search's choice and "
        "held on more seeds.\n",
        r.best.found_in);
  for (const std::string& b : r.best.on_bound)
    m +=
        fmt::format("\n**On a bound:** the optimum is on the {}; widen it, the optimum may lie beyond.\n", b);
  for (const std::string& n : r.notes) m += fmt::format("\n*Note:* {}\n", n);
  m += fmt::format("\n## Reproduce\n\nWith pdamp {}:\n\n```\n{}\n```\n\n", PDAMP_VERSION, reproduce);
  m += fmt::format(
      "Simulation settings of every evaluation: {} periods, the first {} discarded; frequencies screened "
      "with {} replicate(s), the samples that decide the maximum run with {}, the confirmed candidates "
      "with {} more. Replicate r uses seed replicate_seed({}, r), the same for every design and "
      "frequency (common random numbers):\n\n",
      r.design.simulation.periods, r.design.simulation.transient_periods,
      r.spec.peak.screen > 0 ? std::min(r.spec.peak.screen, r.design.simulation.replicates)
                             : r.design.simulation.replicates,
      r.design.simulation.replicates, r.spec.confirm_replicates, r.design.simulation.seed);
  std::string seeds;
  for (std::uint64_t x : r.seeds) seeds += fmt::format("{} ", x);
  m += fmt::format("    {}\n\n", seeds);
  {
    // A bed's settings, those that are on.
    const PeakSpec& pk = r.spec.peak;
    std::vector<std::string> bed;
    if (pk.warm_transient > 0)
      bed.push_back(
          fmt::format("after the first round its samples start warm, on the equivalent linear orbit, and "
                      "discard {} periods instead",
                      pk.warm_transient));
    if (pk.vertex_replicates > 0)
      bed.push_back(
          fmt::format("its last sample is at the vertex of the parabola through the top three, run with {} "
                      "replicate(s) (the design's if more), and R is read there",
                      pk.vertex_replicates));
    if (pk.window_particles > 0 && pk.vertex_replicates > 0)
      bed.push_back(fmt::format(
          "with {} particles or more per cavity, its vertex runs from rest over the "
          "design's whole window (no early stop){}",
          std::max(pk.window_particles, pk.bed_particles),
          pk.vertex_flank > 0 ? fmt::format(", placed by a top three whose flanks are at least {:.0f} "
                                            "% of the centre",
                                            100 * pk.vertex_flank)
                              : ""));
    if (pk.screen_steps_per_contact > 0 && r.design.simulation.time_step == 0)
      bed.push_back(
          fmt::format("its screening runs (guards, and the flanks that place the vertex) use at most {} "
                      "steps per contact",
                      pk.screen_steps_per_contact));
    if (!bed.empty())
      m += fmt::format("A bed (at least {} particles per cavity) differs: {}.\n\n", pk.bed_particles,
                       fmt::join(bed, "; "));
    if (pk.sharp_budget(r.spec.counts.empty() ? r.design.particles.count : r.spec.counts.front()) > 0)
      m += fmt::format(
          "A design of fewer than {} particles per cavity refines a sharp top (narrow by its samples "
          "and by the equivalent linear structure) past the search's budget, by up to {} more "
          "frequencies, to a quarter of the resolution.\n\n",
          pk.bed_particles, pk.sharp_points);
  }
  m += "Search settings:\n\n```json\n" + to_json(r.spec).dump(2) + "\n```\n";
  write_file_atomic(path, m);
  written.push_back(path);
  (void)base;
  return written;
}

std::string trade_text(const TradeResult& t, const std::string& reproduce) {
  std::string s = "Mass-budget trade study: the optimum at each mass ratio\n";
  s += fmt::format("  {:>8} {:>9} {:>8} {:>6} {:>9} {:>9} {:>10} {:>10} {:>7}\n", "mu", "R", "+-", "N",
                   "d [mm]", "dx [mm]", "gap [mm]", "margin[mm]", "evals");
  for (const TradeRow& r : t.rows) {
    if (!r.result.found) {
      s += fmt::format("  {:>8.4f}  no feasible design evaluated ({})\n", r.mass_ratio, r.result.stop_reason);
      continue;
    }
    const Evaluation& e = r.result.best.eval;
    s += fmt::format("  {:>8.4f} {:>9.4f} {:>8.4f} {:>6} {:>9.3f} {:>9.3f} {:>10.3f} {:>10.3f} {:>7}{}\n",
                     r.mass_ratio, e.ratio, e.ratio_stderr, e.point.count, 1e3 * e.point.diameter,
                     1e3 * e.point.length, 1e3 * r.result.best.gap_clearance,
                     1e3 * (r.result.clearance.high - r.result.clearance.low), r.result.evaluations,
                     r.diminishing ? "  <- little gain" : "");
  }
  for (const std::string& w : t.warnings) s += "  warning: " + w + "\n";
  s += fmt::format("  wall time {:.0f} s\n  reproduce: {}\n", t.wall_seconds, reproduce);
  return s;
}

nlohmann::json trade_json(const TradeResult& t, const std::string& reproduce) {
  json a = json::array();
  for (const TradeRow& r : t.rows) {
    json j = result_json(r.result, reproduce);
    j["mass_ratio"] = r.mass_ratio;
    j["gain_per_mass"] = r.gain_per_mass;
    j["diminishing"] = r.diminishing;
    j["warnings"] = t.warnings;
    a.push_back(j);
  }
  return a;
}

std::string trade_csv(const TradeResult& t) {
  std::string s =
      "mass_ratio,found,ratio,ratio_stderr,count,diameter_m,density_kg_m3,length_m,gap_clearance_m,"
      "gap_clearance_normalized,filling_ratio,peak_frequency_hz,margin_low_m,margin_high_m,margin_m,"
      "margin_normalized,low_end,high_end,evaluations,simulations,gain_per_mass,diminishing\n";
  for (const TradeRow& r : t.rows) {
    const OptimizeResult& o = r.result;
    const Evaluation& e = o.best.eval;
    const double margin = o.clearance.high - o.clearance.low;
    s += fmt::format("{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}\n", r.mass_ratio,
                     o.found ? 1 : 0, e.ratio, e.ratio_stderr, e.point.count, e.point.diameter,
                     e.point.density, e.point.length, o.best.gap_clearance, o.best.gap_clearance_normalized,
                     o.best.filling_ratio, e.peak_frequency, o.clearance.low, o.clearance.high, margin,
                     o.sigma_x0_max > 0 ? margin / o.sigma_x0_max : 0, o.clearance.low_end,
                     o.clearance.high_end, o.evaluations, o.simulations, r.gain_per_mass,
                     r.diminishing ? 1 : 0);
  }
  return s;
}

std::vector<std::string> write_trade_report(const TradeResult& t, const std::string& path,
                                            const std::string& reproduce, const std::string& format) {
  check_writable(path);
  std::vector<std::string> written;
  const std::string pic = stem_of(path) + (format == "png" ? "-mass-ratio.png" : "-mass-ratio.svg");
  std::string body = "$trade << EOD\n";
  for (const TradeRow& r : t.rows)
    if (r.result.found)
      body += fmt::format("{:.6g} {:.6g} {:.6g}\n", r.mass_ratio, r.result.best.eval.ratio,
                          r.result.best.eval.ratio_stderr);
  body +=
      "EOD\nset title 'Minimum R against the mass ratio'\nset xlabel 'mass ratio mu'\nset ylabel 'R at the "
      "optimum'\n"
      "set grid\nset key top right\nplot $trade using 1:2:3 with yerrorlines lw 2 pt 7 lc rgb '#1f5fbf' "
      "title 'optimum R'\n";
  const std::string why = run_gnuplot(body, pic);
  std::string m = "# Mass-budget trade study\n\n";
  if (why.empty()) {
    written.push_back(pic);
    m += fmt::format("![Minimum R against the mass ratio]({})\n\n", fs::path(pic).filename().string());
  } else {
    m += fmt::format("*(picture not drawn: {})*\n\n", why);
  }
  m += "| mu | R | +- | N | d [mm] | dx [mm] | gap [mm] | gap / sigma_x0 | margin [mm] | evaluations |\n"
       "|---|---|---|---|---|---|---|---|---|---|\n";
  for (const TradeRow& r : t.rows) {
    if (!r.result.found) continue;
    const Evaluation& e = r.result.best.eval;
    m += fmt::format("| {:.4f} | {:.4f} | {:.4f} | {} | {:.3f} | {:.3f} | {:.3f} | {:.3f} | {:.3f} | {} |\n",
                     r.mass_ratio, e.ratio, e.ratio_stderr, e.point.count, 1e3 * e.point.diameter,
                     1e3 * e.point.length, 1e3 * r.result.best.gap_clearance,
                     r.result.best.gap_clearance_normalized,
                     1e3 * (r.result.clearance.high - r.result.clearance.low), r.result.evaluations);
  }
  for (const std::string& w : t.warnings) m += "\n*Warning:* " + w + "\n";
  m += fmt::format("\nWall time {:.0f} s. With pdamp {}:\n\n```\n{}\n```\n", t.wall_seconds, PDAMP_VERSION,
                   reproduce);
  write_file_atomic(path, m);
  written.push_back(path);
  return written;
}

}  // namespace pdamp::opt
