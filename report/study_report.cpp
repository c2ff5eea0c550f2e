#include "report/study_report.h"

#include <fmt/format.h>

#include <algorithm>
#include <map>
#include <set>

#include "report/gnuplot.h"

namespace pdamp::opt {
namespace {

using nlohmann::json;

std::string label_of(const std::string& column) {
  static const std::map<std::string, std::string> m = {
      {"clearance_normalized", "gap clearance (dx - d) / sigma_x0"},
      {"length_normalized", "container length dx / sigma_x0"},
      {"diameter_normalized", "particle diameter d / sigma_x0"},
      {"width_normalized", "container width dy / sigma_x0"},
      {"mass_ratio", "mass ratio mu"},
      {"sigma_x0", "bare band maximum sigma_x0 [m]"},
      {"filling_ratio", "volumetric filling ratio"},
      {"contact.restitution", "coefficient of restitution e"},
      {"contact.friction", "coefficient of friction mu_s"},
      {"structure.damping_ratio", "structural damping ratio zeta"},
      {"excitation.amplitude", "excitation amplitude a [m]"},
      {"particles.count", "particles N"},
      {"container.length", "container length dx [m]"},
  };
  auto it = m.find(column);
  return it == m.end() ? column : it->second;
}

const char* colour(size_t i) {
  static const char* c[] = {"#1f5fbf", "#c03030", "#308030", "#b07010",
                            "#7030a0", "#108090", "#606060", "#d050a0"};
  return c[i % 8];
}

}  // namespace

std::string study_table(const Study& s, const StudyResult& r) {
  std::string t;
  std::string axes;
  for (const FieldValues& f : s.vary)
    axes += fmt::format("{}{} ({} value{})", axes.empty() ? "" : " x ", f.name, f.values.size(),
                        f.values.size() > 1 ? "s" : "");
  t += fmt::format(
      "{}: study of {}, {} points ({} computed, {} refused{}){}\n", s.base.name, axes, grid(s).size(),
      r.computed, r.refused,
      r.reused_runs > 0 ? fmt::format("; {} simulations from the checkpoint", r.reused_runs) : "",
      s.mass_by != MassBy::none ? fmt::format("; mass ratio kept by the {}", mass_by_name(s.mass_by)) : "");
  std::string head;
  for (const FieldValues& f : s.vary)
    head += fmt::format(" {:>22}", f.name.size() > 22 ? f.name.substr(f.name.size() - 22) : f.name);
  t += fmt::format("{} {:>8} {:>7} {:>8} {:>7} {:>7} {:>8} {:>7} {:>7} {:>4} {:>8}\n", head, "R", "+-", "EME",
                   "useful", "harmful", "filling", "mu", "gap/s0", "N", "f_peak");
  for (const PointResult& p : r.points) {
    std::string row;
    for (size_t i = 0; i < s.vary.size(); ++i)
      row += fmt::format(" {:>22}", cell(p.values[i], s.vary[i].integer));
    if (!p.refused.empty()) {
      t += row + "  refused: " + p.refused + "\n";
      continue;
    }
    t += fmt::format(
        "{} {:>8.4f} {:>7.4f} {:>8.4f} {:>7.4f} {:>7.4f} {:>8.4f} {:>7.4f} {:>7.3f} {:>4} {:>8.3f}{}\n", row,
        p.ratio, p.ratio_stderr, p.eme, p.useful_ratio, p.harmful_ratio, p.filling_ratio, p.mass_ratio,
        p.clearance_normalized, p.count, p.peak_frequency, p.grid_fallback ? " grid" : "");
  }
  if (r.stopped) t += "  stopped before every point was done; rerun with --resume to finish\n";
  return t;
}

json study_json(const Study& s, const StudyResult& r, const std::string& reproduce) {
  json fields = json::array(), fixed = json::array(), points = json::array();
  for (const FieldValues& f : s.vary)
    fields.push_back({{"name", f.name}, {"values", f.values}, {"integer", f.integer}});
  for (const FieldValues& f : s.fixed) fixed.push_back({{"name", f.name}, {"value", f.values[0]}});
  for (const PointResult& p : r.points) {
    json x = json::object();
    for (size_t i = 0; i < s.vary.size(); ++i) x[s.vary[i].name] = p.values[i];
    if (!p.refused.empty()) {
      x["refused"] = p.refused;
    } else {
      put_results(s, p, x);
      x["wall_seconds"] = p.wall_seconds;
    }
    points.push_back(x);
  }
  return {{"design", s.base.name},
          {"design_file", s.base.source},
          {"design_hash", r.hash},
          {"fields", fields},
          {"fixed", fixed},
          {"mass_by", mass_by_name(s.mass_by)},
          {"peak", peak_json(s.peak)},
          {"simulation",
           {{"periods", s.base.simulation.periods},
            {"transient_periods", s.base.simulation.transient_periods},
            {"replicates", s.base.simulation.replicates},
            {"seed", s.base.simulation.seed},
            {"target_stderr", s.base.simulation.target_stderr}}},
          {"points", points},
          {"computed", r.computed},
          {"reused_runs", r.reused_runs},
          {"refused", r.refused},
          {"stopped", r.stopped},
          {"wall_seconds", r.wall_seconds},
          {"reproduce", reproduce}};
}

std::string plot_study(const Study& s, const StudyResult& r, const std::string& y, const std::string& x_in,
                       const std::string& out) {
  static const std::set<std::string> ys = {"ratio", "eme", "impacts", "filling_ratio", "min_ratio"};
  if (!ys.count(y)) return fmt::format("unknown picture \"{}\"", y);
  const bool min_plot = y == "min_ratio";
  if (min_plot && s.vary.size() < 2) return "the smallest R over the first field needs a second field";
  const std::string x = min_plot ? s.vary[1].name : x_in.empty() ? s.vary[0].name : x_in;
  std::vector<const PointResult*> ok;
  for (const PointResult& p : r.points)
    if (p.refused.empty()) ok.push_back(&p);
  if (ok.empty()) return "no evaluated point to draw";
  if (!column_value(s, *ok[0], x)) return fmt::format("unknown column \"{}\" for the abscissa", x);

  // Curves: one per value of the second axis (all points when there is one axis).
  std::vector<double> groups = s.vary.size() > 1 && !min_plot ? s.vary[1].values : std::vector<double>{0};
  std::string data, plot;
  auto in_group = [&](const PointResult& p, double gv) {
    return s.vary.size() < 2 || min_plot || p.values[1] == gv;
  };
  std::string title;
  if (y == "ratio")
    title = "R against " + label_of(x);
  else if (y == "eme")
    title = "EME against " + label_of(x);
  else if (y == "impacts")
    title = "Useful (solid) and harmful (dashed) impacts over all impacts";
  else if (y == "filling_ratio")
    title = "Volumetric filling ratio";
  else
    title = "Smallest R over " + label_of(s.vary[0].name);
  if (min_plot) {
    data += "$c0 << EOD\n";
    for (double gv : s.vary[1].values) {
      const PointResult* best = nullptr;
      for (const PointResult* p : ok)
        if (p->values[1] == gv && (!best || p->ratio < best->ratio)) best = p;
      if (best) data += fmt::format("{:.10g} {:.6g} {:.6g}\n", gv, best->ratio, best->ratio_stderr);
    }
    data += "EOD\n";
    plot = fmt::format(
        "$c0 using 1:2:3 with yerrorlines lw 2 pt 7 lc rgb '{}' title 'smallest R over the grid of {}'",
        colour(0), s.vary[0].name);
  } else {
    for (size_t gi = 0; gi < groups.size(); ++gi) {
      std::vector<const PointResult*> pts;
      for (const PointResult* p : ok)
        if (in_group(*p, groups[gi])) pts.push_back(p);
      std::sort(pts.begin(), pts.end(), [&](const PointResult* a, const PointResult* b) {
        return *column_value(s, *a, x) < *column_value(s, *b, x);
      });
      data += fmt::format("$c{} << EOD\n", gi);
      for (const PointResult* p : pts)
        data += fmt::format("{:.10g} {:.6g} {:.6g} {:.6g} {:.6g} {:.6g}\n", *column_value(s, *p, x), p->ratio,
                            p->ratio_stderr, p->eme, p->useful_ratio, p->harmful_ratio);
      data += "EOD\n";
      if (y == "filling_ratio") {
        data += fmt::format("$f{} << EOD\n", gi);
        for (const PointResult* p : pts)
          data += fmt::format("{:.10g} {:.6g}\n", *column_value(s, *p, x), p->filling_ratio);
        data += "EOD\n";
      }
      const std::string name =
          s.vary.size() > 1 ? fmt::format("{} = {}", s.vary[1].name, cell(groups[gi], s.vary[1].integer))
                            : s.base.name;
      const char* c = colour(gi);
      std::string part;
      if (y == "ratio")
        part = fmt::format("$c{} using 1:2:3 with yerrorlines lw 2 pt 7 lc rgb '{}' title {}", gi, c,
                           gnuplot_quote(name));
      else if (y == "eme")
        part = fmt::format("$c{} using 1:4 with linespoints lw 2 pt 7 lc rgb '{}' title {}", gi, c,
                           gnuplot_quote(name));
      else if (y == "filling_ratio")
        part = fmt::format("$f{} using 1:2 with linespoints lw 2 pt 7 lc rgb '{}' title {}", gi, c,
                           gnuplot_quote(name));
      else
        part = fmt::format(
            "$c{0} using 1:5 with linespoints lw 2 pt 7 lc rgb '{1}' title {2}, "
            "$c{0} using 1:6 with linespoints lw 2 dt 2 pt 6 lc rgb '{1}' notitle",
            gi, c, gnuplot_quote(name));
      plot += (plot.empty() ? "" : ", ") + part;
    }
  }
  std::string body = data;
  body += fmt::format("set title {}\nset xlabel {}\n", gnuplot_quote(s.base.name + ": " + title),
                      gnuplot_quote(label_of(x)));
  if (y == "ratio" || y == "min_ratio")
    body += "set ylabel 'R = max sigma_x / max sigma_x0'\n";
  else if (y == "eme")
    body += "set ylabel 'EME at the peak frequency'\n";
  else if (y == "impacts")
    body += "set ylabel 'fraction of all impacts'\n";
  else
    body += "set ylabel 'filling ratio'\n";
  if (x == "excitation.amplitude" || x == "sigma_x0" || x == "structure.damping_ratio")
    body += "set logscale x\n";
  // Names such as structure.damping_ratio are shown as written, not as enhanced-text subscripts.
  body +=
      "set termoption noenhanced\nset grid\nset key below\nset offsets graph 0.03, graph 0.03, graph 0.05, "
      "graph 0.05\n";
  body += "plot " + plot + "\n";
  return run_gnuplot(body, out);
}

}  // namespace pdamp::opt
