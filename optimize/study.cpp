#include "optimize/study.h"

#include <fmt/format.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <fstream>
#include <mutex>
#include <numbers>
#include <set>
#include <sstream>
#include <thread>

#include "exec/hash.h"
#include "exec/output.h"
#include "optimize/objective.h"
#include "sim/response.h"
#include "sim/run.h"

namespace pdamp::opt {
namespace {

using nlohmann::json;

// Integer design paths (an absent key is still an integer field).
const std::set<std::string>& integer_paths() {
  static const std::set<std::string> p = {"particles.count",       "container.units",    "simulation.seed",
                                          "simulation.replicates", "simulation.batches", "simulation.points",
                                          "simulation.min_batches"};
  return p;
}

const json* at_path(const json& j, const std::string& path) {
  const json* node = &j;
  std::stringstream ss(path);
  std::string part;
  while (std::getline(ss, part, '.')) {
    if (!node->is_object()) return nullptr;
    auto it = node->find(part);
    if (it == node->end()) return nullptr;
    node = &*it;
  }
  return node;
}

double num(const json& j, const std::string& path, double fallback = std::nan("")) {
  const json* v = at_path(j, path);
  return v && v->is_number() ? v->get<double>() : fallback;
}

void put(json& j, const std::string& path, const json& value) {
  apply_overrides(j, {Override{path, value}}, "<study>");
}

bool is_cylinder(const json& j) {
  const json* s = at_path(j, "container.shape");
  return s && s->is_string() && s->get<std::string>() == "cylinder";
}

// The result columns, in CSV order. Each reads and writes one PointResult member.
struct Column {
  const char* name;
  const char* unit = "";  // SI unit suffix of the CSV header ("m": "length_m"); JSON keys stay bare
  double PointResult::*real = nullptr;
  int PointResult::*whole = nullptr;
  bool PointResult::*flag = nullptr;
  double get(const PointResult& p) const {
    if (real) return p.*real;
    if (whole) return p.*whole;
    return p.*flag ? 1 : 0;
  }
  void set(PointResult& p, double v) const {
    if (real)
      p.*real = v;
    else if (whole)
      p.*whole = static_cast<int>(std::llround(v));
    else
      p.*flag = v != 0;
  }
  bool integer() const { return real == nullptr; }
};

Column R(const char* n, double PointResult::*m, const char* unit = "") {
  return {n, unit, m, nullptr, nullptr};
}
Column I(const char* n, int PointResult::*m) {
  return {n, "", nullptr, m, nullptr};
}
Column B(const char* n, bool PointResult::*m) {
  return {n, "", nullptr, nullptr, m};
}

const std::vector<Column>& result_columns() {
  static const std::vector<Column> c = {
      R("ratio", &PointResult::ratio),
      R("ratio_stderr", &PointResult::ratio_stderr),
      R("eme", &PointResult::eme),
      R("useful_ratio", &PointResult::useful_ratio),
      R("harmful_ratio", &PointResult::harmful_ratio),
      R("filling_ratio", &PointResult::filling_ratio),
      R("mass_ratio", &PointResult::mass_ratio),
      R("clearance_normalized", &PointResult::clearance_normalized),
      R("length_normalized", &PointResult::length_normalized),
      R("diameter_normalized", &PointResult::diameter_normalized),
      R("length", &PointResult::length, "m"),
      R("width", &PointResult::width, "m"),
      I("count", &PointResult::count),
      R("diameter", &PointResult::diameter, "m"),
      R("density", &PointResult::density, "kg_m3"),
      R("amplitude", &PointResult::amplitude, "m"),
      R("sigma_x0_max", &PointResult::sigma_x0_max, "m"),
      R("peak_frequency_hz", &PointResult::peak_frequency),
      I("replicates", &PointResult::replicates),
      I("frequencies", &PointResult::frequencies),
      I("runs", &PointResult::runs),
      B("grid_fallback", &PointResult::grid_fallback),
  };
  return c;
}

bool is_axis(const Study& s, const std::string& name) {
  for (const FieldValues& f : s.vary)
    if (f.name == name) return true;
  return false;
}

// A result column's name in the CSV: "_actual" appended where an axis has the same name (the
// axis holds the value asked for, the column the value the point has: a mass ratio reached by
// rounding a count, a length rounded to the objective's resolution).
std::string result_name(const Study& s, const Column& c) {
  return is_axis(s, c.name) ? std::string(c.name) + "_actual" : std::string(c.name);
}

std::vector<std::string> split(const std::string& s, char sep) {
  std::vector<std::string> out;
  std::string cur;
  for (char c : s) {
    if (c == sep)
      out.push_back(cur), cur.clear();
    else
      cur += c;
  }
  out.push_back(cur);
  return out;
}

double parse_number(const std::string& text, const std::string& what) {
  size_t used = 0;
  double v = 0;
  try {
    v = std::stod(text, &used);
  } catch (const std::exception&) {
    used = 0;
  }
  if (used == 0 || used != text.size() || !std::isfinite(v))
    throw StudyError(fmt::format("{}: not a finite number (got \"{}\")", what, text));
  return v;
}

std::string key_of(const Study& s, const std::vector<double>& values) {
  std::string k;
  for (size_t i = 0; i < s.vary.size(); ++i) {
    if (i) k += ',';
    k += cell(values[i], s.vary[i].integer);
  }
  return k;
}

}  // namespace

std::string cell(double v, bool integer) {
  if (integer) return fmt::format("{}", static_cast<long long>(std::llround(v)));
  return fmt::format("{:.10g}", v);
}

json peak_json(const PeakSpec& p) {
  json j = {{"step", p.step},
            {"resolution", p.resolution},
            {"max_points", p.max_points},
            {"grid", p.grid},
            {"flat", p.flat},
            {"guard", p.guard},
            {"screen", p.screen},
            {"refine", p.refine},
            {"bed_particles", p.bed_particles},
            {"warm_transient", p.warm_transient},
            {"vertex_replicates", p.vertex_replicates},
            {"screen_steps_per_contact", p.screen_steps_per_contact}};
  // Only when on: a switch that is off leaves the study's hash what it is without the field.
  if (p.window_particles > 0) j["window_particles"] = p.window_particles;
  if (p.window_particles > 0 && p.vertex_flank > 0) j["vertex_flank"] = p.vertex_flank;
  if (p.sharp_points > 0) j["sharp_points"] = p.sharp_points;  // the same
  return j;
}

void put_results(const Study& s, const PointResult& p, nlohmann::json& x) {
  for (const Column& c : result_columns()) {
    const std::string name = result_name(s, c);
    if (c.flag)
      x[name] = p.*c.flag;
    else if (c.whole)
      x[name] = p.*c.whole;
    else
      x[name] = p.*c.real;
  }
}

const char* mass_by_name(MassBy m) {
  switch (m) {
    case MassBy::none:
      return "none";
    case MassBy::count:
      return "count";
    case MassBy::diameter:
      return "diameter";
    case MassBy::density:
      return "density";
  }
  return "?";
}

MassBy parse_mass_by(const std::string& text, const std::string& where) {
  if (text == "none" || text.empty()) return MassBy::none;
  if (text == "count") return MassBy::count;
  if (text == "diameter") return MassBy::diameter;
  if (text == "density") return MassBy::density;
  throw StudyError(
      fmt::format("{}: must be \"count\", \"diameter\", \"density\" or \"none\" (got \"{}\")", where, text));
}

Derived derived_of(const std::string& name) {
  if (name == "clearance_normalized") return Derived::clearance_normalized;
  if (name == "length_normalized") return Derived::length_normalized;
  if (name == "diameter_normalized") return Derived::diameter_normalized;
  if (name == "width_normalized") return Derived::width_normalized;
  if (name == "mass_ratio") return Derived::mass_ratio;
  if (name == "sigma_x0") return Derived::sigma_x0;
  return Derived::none;
}

bool integer_path(const json& raw, const std::string& path) {
  if (integer_paths().count(path)) return true;
  const json* v = at_path(raw, path);
  return v && v->is_number_integer();
}

FieldValues parse_vary(const std::string& text, bool integer) {
  const auto eq = text.find('=');
  if (eq == std::string::npos || eq == 0 || eq + 1 == text.size())
    throw StudyError(fmt::format("--vary: expected NAME=FROM:TO:COUNT or NAME=V1,V2,... (got \"{}\")", text));
  FieldValues f;
  f.name = text.substr(0, eq);
  f.derived = derived_of(f.name);
  f.integer = integer && f.derived == Derived::none;
  const std::string spec = text.substr(eq + 1);
  const std::string what = "--vary " + f.name;
  if (spec.find(':') != std::string::npos) {
    const std::vector<std::string> parts = split(spec, ':');
    if (parts.size() != 3 && !(parts.size() == 4 && parts[3] == "log"))
      throw StudyError(
          fmt::format("{}: expected FROM:TO:COUNT or FROM:TO:COUNT:log (got \"{}\")", what, spec));
    const double from = parse_number(parts[0], what + " FROM"), to = parse_number(parts[1], what + " TO");
    const double countd = parse_number(parts[2], what + " COUNT");
    if (countd != std::floor(countd) || countd < 1 || countd > 1000)
      throw StudyError(fmt::format("{}: COUNT must be an integer in [1, 1000] (got \"{}\")", what, parts[2]));
    const int count = static_cast<int>(countd);
    const bool log = parts.size() == 4;
    if (log && !(from > 0 && to > 0))
      throw StudyError(
          fmt::format("{}: a geometric range needs FROM and TO positive (got \"{}\")", what, spec));
    if (count == 1 && from != to)
      throw StudyError(fmt::format("{}: one value but FROM != TO (got \"{}\")", what, spec));
    for (int i = 0; i < count; ++i) {
      const double t = count == 1 ? 0.0 : static_cast<double>(i) / (count - 1);
      f.values.push_back(i == count - 1 ? to : log ? from * std::pow(to / from, t) : from + (to - from) * t);
    }
  } else {
    for (const std::string& v : split(spec, ',')) f.values.push_back(parse_number(v, what));
  }
  if (f.integer) {
    std::vector<double> kept;
    for (double v : f.values) {
      const double r = std::round(v);
      if (std::find(kept.begin(), kept.end(), r) == kept.end()) kept.push_back(r);
    }
    f.values = kept;
  } else {
    for (size_t i = 0; i < f.values.size(); ++i)
      for (size_t k = 0; k < i; ++k)
        if (cell(f.values[i], false) == cell(f.values[k], false))
          throw StudyError(fmt::format("{}: the value {} appears twice", what, cell(f.values[i], false)));
  }
  return f;
}

double sigma_x0_of_json(const json& j) {
  const double fn = num(j, "structure.natural_frequency"), zeta = num(j, "structure.damping_ratio");
  const double a = num(j, "excitation.amplitude");
  double lo = 0.8 * fn, hi = 1.2 * fn;
  if (const json* b = at_path(j, "excitation.band");
      b && b->is_array() && b->size() == 2 && (*b)[0].is_number() && (*b)[1].is_number())
    lo = (*b)[0].get<double>(), hi = (*b)[1].get<double>();
  if (!std::isfinite(fn) || !std::isfinite(zeta) || !std::isfinite(a) || !(fn > 0) || !(lo < hi))
    return std::nan("");
  return sigma_x0_band_max(lo, hi, fn, zeta, a).sigma;
}

double mass_ratio_of_json(const json& j) {
  const double n = num(j, "particles.count"), units = num(j, "container.units", 1.0);
  const double d = num(j, "particles.diameter"), rho = num(j, "particles.density"),
               m = num(j, "structure.mass");
  return n * units * rho * std::numbers::pi * d * d * d / (6 * m);
}

Study make_study(Design base, std::vector<FieldValues> fixed, std::vector<FieldValues> vary, MassBy mass_by) {
  Study s;
  if (vary.empty() || vary.size() > 2)
    throw StudyError(fmt::format("--vary: give one or two fields to vary (got {})", vary.size()));
  std::set<std::string> names;
  for (const FieldValues& f : vary) {
    if (f.values.empty()) throw StudyError(fmt::format("--vary {}: no values", f.name));
    if (!names.insert(f.name).second) throw StudyError(fmt::format("--vary {}: given twice", f.name));
  }
  for (const FieldValues& f : fixed) {
    if (f.values.size() != 1)
      throw StudyError(fmt::format("--set {}: a derived field takes one value", f.name));
    if (f.derived == Derived::none) throw StudyError(fmt::format("--set {}: not a derived field", f.name));
    if (!names.insert(f.name).second)
      throw StudyError(fmt::format("--set {}: also varied or set twice; give it once", f.name));
  }
  // Which fields a point assigns, plain or derived, to find conflicts.
  auto assigned = [&](const std::string& n) { return names.count(n) > 0; };
  const bool length_by_clearance = assigned("clearance_normalized"),
             length_by_ratio = assigned("length_normalized");
  if (length_by_clearance + length_by_ratio + assigned("container.length") + assigned("container.diameter") >
      1)
    throw StudyError(
        "clearance_normalized, length_normalized and container.length all set dx: give only one");
  if (assigned("diameter_normalized") && assigned("particles.diameter"))
    throw StudyError("diameter_normalized and particles.diameter both set d: give only one");
  if (assigned("width_normalized") && assigned("container.width"))
    throw StudyError("width_normalized and container.width both set dy: give only one");
  if (assigned("width_normalized") && base.container.shape == ContainerShape::cylinder)
    throw StudyError("width_normalized: a cylinder's width is its diameter; vary the length instead");
  if (assigned("sigma_x0") && assigned("excitation.amplitude"))
    throw StudyError("sigma_x0 and excitation.amplitude both set the amplitude: give only one");
  if (assigned("mass_ratio") && mass_by == MassBy::none)
    throw StudyError("mass_ratio: say which particle field follows it with --mass-by count|diameter|density");
  if (mass_by == MassBy::count && assigned("particles.count"))
    throw StudyError("--mass-by count: the count follows the mass ratio, so it cannot also be varied or set");
  if (mass_by == MassBy::diameter && (assigned("particles.diameter") || assigned("diameter_normalized")))
    throw StudyError(
        "--mass-by diameter: the diameter follows the mass ratio, so it cannot also be varied or set");
  if (mass_by == MassBy::density && assigned("particles.density"))
    throw StudyError(
        "--mass-by density: the density follows the mass ratio, so it cannot also be varied or set");
  for (const FieldValues& f : vary)
    if (f.derived == Derived::none && f.name.rfind("search.", 0) == 0)
      throw StudyError(fmt::format("--vary {}: the search section is settings, not a design field", f.name));
  s.base = std::move(base);
  s.fixed = std::move(fixed);
  s.vary = std::move(vary);
  s.mass_by = mass_by;
  if (s.base.search.is_object() && !s.base.search.empty()) s.peak = read_search_spec(s.base).peak;
  // Every point must be buildable as JSON; validation happens when it runs (a refused point is
  // reported, not fatal), but a path the design does not know fails here, at the first point.
  for (const auto& v : grid(s)) {
    const json j = point_json(s, v);
    if (misfit_of_json(j).empty()) {
      design_from_json(j, s.base.source);
      break;
    }
  }
  return s;
}

std::vector<std::vector<double>> grid(const Study& s) {
  std::vector<std::vector<double>> g;
  if (s.vary.size() == 1) {
    for (double a : s.vary[0].values) g.push_back({a});
  } else {
    for (double b : s.vary[1].values)
      for (double a : s.vary[0].values) g.push_back({a, b});
  }
  return g;
}

json point_json(const Study& s, const std::vector<double>& values) {
  json j = s.base.raw;
  std::map<Derived, double> derived;
  for (const FieldValues& f : s.fixed) derived[f.derived] = f.values[0];
  for (size_t i = 0; i < s.vary.size(); ++i) {
    const FieldValues& f = s.vary[i];
    if (f.derived != Derived::none)
      derived[f.derived] = values[i];
    else if (f.integer)
      put(j, f.name, json(static_cast<long long>(std::llround(values[i]))));
    else
      put(j, f.name, json(values[i]));
  }
  auto sigma0 = [&] {
    const double s0 = sigma_x0_of_json(j);
    if (!(s0 > 0) || !std::isfinite(s0))
      throw StudyError(
          fmt::format("{}: a field normalised by sigma_x0 needs sigma_x0 > 0 (got {})", s.base.source, s0));
    return s0;
  };
  auto has = [&](Derived d) { return derived.count(d) > 0; };
  if (has(Derived::sigma_x0)) {
    // sigma_x0 is proportional to the amplitude: scale it to the value asked for.
    const double want = derived[Derived::sigma_x0];
    if (!(want > 0)) throw StudyError(fmt::format("sigma_x0: must be positive (got {})", want));
    put(j, "excitation.amplitude", json(num(j, "excitation.amplitude") * want / sigma0()));
  }
  if (has(Derived::diameter_normalized))
    put(j, "particles.diameter", json(derived[Derived::diameter_normalized] * sigma0()));
  if (s.mass_by != MassBy::none) {
    const double mu = has(Derived::mass_ratio) ? derived[Derived::mass_ratio] : mass_ratio(s.base);
    if (!(mu > 0) || !std::isfinite(mu))
      throw StudyError(fmt::format("mass_ratio: must be positive (got {})", mu));
    const double n = num(j, "particles.count"), units = num(j, "container.units", 1.0);
    const double d = num(j, "particles.diameter"), rho = num(j, "particles.density"),
                 m = num(j, "structure.mass");
    const double mass = mu * m / units;  // per cavity [kg]
    const double pi = std::numbers::pi;
    switch (s.mass_by) {
      case MassBy::count:
        put(j, "particles.count", json(std::max(1LL, std::llround(6 * mass / (rho * pi * d * d * d)))));
        break;
      case MassBy::diameter:
        put(j, "particles.diameter", json(std::cbrt(6 * mass / (n * rho * pi))));
        break;
      case MassBy::density:
        put(j, "particles.density", json(6 * mass / (n * pi * d * d * d)));
        break;
      case MassBy::none:
        break;
    }
  }
  if (has(Derived::width_normalized))
    put(j, "container.width", json(derived[Derived::width_normalized] * sigma0()));
  const std::string length_key = is_cylinder(j) ? "container.diameter" : "container.length";
  if (has(Derived::clearance_normalized))
    put(j, length_key,
        json(num(j, "particles.diameter") + derived[Derived::clearance_normalized] * sigma0()));
  if (has(Derived::length_normalized))
    put(j, length_key, json(derived[Derived::length_normalized] * sigma0()));
  return j;
}

std::string misfit_of_json(const json& j) {
  const bool cyl = is_cylinder(j);
  const double d = num(j, "particles.diameter"), n = num(j, "particles.count");
  const double dx = num(j, cyl ? "container.diameter" : "container.length");
  const double dy = cyl ? dx : num(j, "container.width"), dz = num(j, "container.height");
  if (!std::isfinite(d) || !std::isfinite(dx) || !std::isfinite(dy) || !std::isfinite(dz) ||
      !std::isfinite(n))
    return {};
  if (!(dx > d)) return fmt::format("d = {:.4g} mm does not fit dx = {:.4g} mm", 1e3 * d, 1e3 * dx);
  if (!(dy > d)) return fmt::format("d = {:.4g} mm does not fit dy = {:.4g} mm", 1e3 * d, 1e3 * dy);
  if (!(dz > d)) return fmt::format("d = {:.4g} mm does not fit dz = {:.4g} mm", 1e3 * d, 1e3 * dz);
  const double volume = cyl ? std::numbers::pi / 4 * dx * dx * dz : dx * dy * dz;
  const double phi = n * std::numbers::pi * d * d * d / 6 / volume;
  if (phi > max_filling_ratio)
    return fmt::format("{} particles of {:.4g} mm fill {:.3f} of the cavity (at most {:.2f})",
                       static_cast<long long>(n), 1e3 * d, phi, max_filling_ratio);
  return {};
}

Design point_design(const Study& s, const std::vector<double>& values) {
  return design_from_json(point_json(s, values), s.base.source);
}

std::string study_hash(const Study& s) {
  json id = {{"version", 1},
             {"design", s.base.raw},
             {"mass_by", mass_by_name(s.mass_by)},
             {"peak", peak_json(s.peak)}};
  json fixed = json::array(), axes = json::array();
  for (const FieldValues& f : s.fixed) fixed.push_back({f.name, f.values[0]});
  for (const FieldValues& f : s.vary) axes.push_back(f.name);
  id["fixed"] = fixed;
  id["axes"] = axes;
  return fmt::format("{:016x}", fnv1a(id.dump()));
}

std::vector<std::string> csv_columns(const Study& s) {
  std::vector<std::string> c;
  for (const FieldValues& f : s.vary) c.push_back(f.name);
  // The axes by their design path (its unit is the key's, docs/design-files.md); the results with
  // their SI unit appended where they have one.
  for (const Column& r : result_columns())
    c.push_back(*r.unit ? fmt::format("{}_{}", result_name(s, r), r.unit) : result_name(s, r));
  c.push_back("design_hash");
  return c;
}

std::string csv_header(const Study& s) {
  std::string h;
  for (const std::string& c : csv_columns(s)) {
    if (!h.empty()) h += ',';
    h += c;
  }
  return h + "\n";
}

std::string csv_row(const Study& s, const PointResult& p, const std::string& hash) {
  std::string row = key_of(s, p.values);
  // Results in the shortest text that reads back to the same double, so a resumed study's
  // numbers are the ones computed; the axes at 10 digits, as the grid is matched on them.
  for (const Column& c : result_columns()) {
    row += ',';
    row += c.integer() ? cell(c.get(p), true) : fmt::format("{}", c.get(p));
  }
  row += ',';
  row += hash;
  row += '\n';
  return row;
}

std::optional<double> column_value(const Study& s, const PointResult& p, const std::string& column) {
  for (size_t i = 0; i < s.vary.size(); ++i)
    if (s.vary[i].name == column) return p.values[i];
  for (const Column& c : result_columns())
    if (column == c.name || column == std::string(c.name) + "_actual") return c.get(p);
  if (column == "width_normalized" && p.sigma_x0_max > 0) return p.width / p.sigma_x0_max;
  return std::nullopt;
}

PointResult evaluate_point(const Study& s, const std::vector<double>& values, int threads,
                           const std::atomic<bool>* stop, Runner* runner) {
  const auto t0 = std::chrono::steady_clock::now();
  PointResult r;
  r.values = values;
  const Design d = point_design(s, values);
  ObjectiveOptions oo;
  oo.peak = s.peak;
  oo.threads = threads;
  oo.stop = stop;
  oo.runner = runner;
  Objective obj(d, oo);
  const DesignPoint p{d.container.length, d.particles.count, d.particles.diameter, d.particles.density,
                      d.excitation.amplitude};
  const Evaluation& e = obj.evaluate(p);
  const FrequencyResult* top = deciding_sample(e);
  Design at = obj.design_at(e.point);
  r.ratio = e.ratio;
  r.ratio_stderr = e.ratio_stderr;
  if (top) {
    const double total = static_cast<double>(top->impacts.total());
    r.eme = top->eme;
    r.useful_ratio = total > 0 ? top->impacts.useful / total : 0;
    r.harmful_ratio = total > 0 ? top->impacts.harmful / total : 0;
  }
  r.filling_ratio = filling_ratio(at);
  r.mass_ratio = mass_ratio(at);
  r.sigma_x0_max = e.sigma_x0_max;
  r.length = at.container.length;
  r.width = at.container.width;
  r.diameter = at.particles.diameter;
  r.density = at.particles.density;
  r.count = at.particles.count;
  r.amplitude = at.excitation.amplitude;
  r.clearance_normalized = (r.length - r.diameter) / r.sigma_x0_max;
  r.length_normalized = r.length / r.sigma_x0_max;
  r.diameter_normalized = r.diameter / r.sigma_x0_max;
  r.peak_frequency = e.peak_frequency;
  r.replicates = e.replicates;
  r.frequencies = static_cast<int>(e.samples.size());
  r.runs = e.runs;
  r.grid_fallback = e.grid_fallback;
  r.wall_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return r;
}

StudyResult run_study(const Study& s, const StudyOptions& o) {
  const auto t0 = std::chrono::steady_clock::now();
  StudyResult res;
  res.hash = study_hash(s);
  const std::vector<std::vector<double>> g = grid(s);

  std::vector<std::optional<PointResult>> out(g.size());
  std::vector<size_t> todo;
  for (size_t i = 0; i < g.size(); ++i) {
    const json j = point_json(s, g[i]);
    if (std::string why = misfit_of_json(j); !why.empty()) {
      PointResult r;
      r.values = g[i];
      r.refused = why;
      out[i] = r;
      ++res.refused;
      continue;
    }
    design_from_json(j, s.base.source);  // a point that does not validate stops the study here
    todo.push_back(i);
  }

  // Points in parallel, each on its share of the cores; a given runner (MPI ranks) takes as
  // many points at once as it has slots and runs every point's simulations itself. With a CSV,
  // every finished simulation goes to the checkpoint beside it, from which a resumed study
  // answers them again: its points reduce the same runs, so its file is the same.
  const int cores = o.runner ? o.runner->slots() : o.threads > 0 ? o.threads : default_threads();
  const int n = static_cast<int>(todo.size());
  const int workers = std::max(1, std::min(cores, n));
  const int per_point = std::max(1, cores / workers);
  std::unique_ptr<Runner> runs = o.runner ? borrowed_runner(*o.runner) : local_runner(per_point);
  JournalInfo info;
  const std::string checkpoint = o.csv.empty() ? "" : o.csv + ".checkpoint";
  if (!checkpoint.empty()) {
    try {
      runs = with_journal(std::move(runs), checkpoint, "study\n" + res.hash, o.resume, &info);
    } catch (const std::runtime_error& e) {
      throw StudyError(e.what());
    }
  }
  std::mutex mu;
  std::atomic<bool> failed{false};
  StudyProgress prog;
  prog.total = static_cast<int>(g.size());
  prog.refused = res.refused;
  prog.done = res.refused;
  const std::exception_ptr error = parallel_for(
      todo.size(), workers,
      [&](size_t t) {
        if (failed.load()) return;  // the first failure ends the study: start no more points
        const size_t i = todo[t];
        try {
          PointResult r = evaluate_point(s, g[i], per_point, o.stop, runs.get());
          std::lock_guard<std::mutex> lock(mu);
          out[i] = r;
          ++res.computed;
          ++prog.done;
          prog.last = &*out[i];
          prog.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
          if (o.progress) o.progress(prog);
        } catch (...) {
          if (o.stop && o.stop->load()) return;  // a run abandoned by the stop flag: not an error
          failed = true;
          throw;
        }
      },
      o.stop);
  runs.reset();  // closes the checkpoint
  res.reused_runs = info.reused;
  if (error) std::rethrow_exception(error);
  res.stopped = o.stop && o.stop->load() && res.computed < n;

  for (auto& p : out)
    if (p) res.points.push_back(*p);
  // A stopped study writes no CSV (its rows would look like the study's answer); the checkpoint
  // keeps its runs. A finished one writes the file in grid order and the checkpoint has served.
  if (!o.csv.empty() && !res.stopped) {
    std::string all = csv_header(s);
    for (const PointResult& p : res.points)
      if (p.refused.empty()) all += csv_row(s, p, res.hash);
    write_file_atomic(o.csv, all);
    std::error_code ec;
    std::filesystem::remove(checkpoint, ec);
  }
  res.wall_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return res;
}

}  // namespace pdamp::opt
