#include "optimize/search_spec.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <numbers>
#include <set>

#include "sim/suggest.h"

namespace pdamp::opt {
namespace {

using nlohmann::json;

std::string shown(const json& v) {
  std::string s = v.dump(-1, ' ', false, json::error_handler_t::replace);
  if (s.size() > 60) s = s.substr(0, 57) + "...";
  return s;
}

// One JSON object of the search section; every key is taken or finish() reports it unknown.
class Reader {
 public:
  Reader(const json& j, std::string path, const std::string& source,
         std::set<std::string>* keys_read = nullptr)
      : j_(j), path_(std::move(path)), source_(source), keys_read_(keys_read) {
    if (!j_.is_object()) fail(path_, "must be a JSON object", j_);
  }
  [[noreturn]] void fail(const std::string& path, const std::string& what, const json& v) const {
    throw DesignError(fmt::format("{}: {}: {} (got {})", source_, path, what, shown(v)));
  }
  std::string at(const std::string& key) const { return path_ + "." + key; }
  const json* find(const std::string& key) {
    seen_.insert(key);
    if (keys_read_) keys_read_->insert(at(key));
    auto it = j_.find(key);
    return it == j_.end() ? nullptr : &*it;
  }
  double number(const std::string& key, double fallback, double lo, double hi, bool lo_open = false) {
    const json* v = find(key);
    if (!v) return fallback;
    if (!v->is_number() || !std::isfinite(v->get<double>())) fail(at(key), "must be a finite number", *v);
    const double x = v->get<double>();
    if (x < lo || x > hi || (lo_open && x == lo))
      fail(at(key), fmt::format("must be in {}{}, {}]", lo_open ? "(" : "[", lo, hi), *v);
    return x;
  }
  int integer(const std::string& key, int fallback, int lo, int hi) {
    const json* v = find(key);
    if (!v) return fallback;
    if (!is_int(*v)) fail(at(key), "must be an integer", *v);
    const double x = v->get<double>();
    if (x < lo || x > hi) fail(at(key), fmt::format("must be an integer in [{}, {}]", lo, hi), *v);
    return static_cast<int>(x);
  }
  bool boolean(const std::string& key, bool fallback) {
    const json* v = find(key);
    if (!v) return fallback;
    if (!v->is_boolean()) fail(at(key), "must be true or false", *v);
    return v->get<bool>();
  }
  std::string text(const std::string& key, const std::string& fallback) {
    const json* v = find(key);
    if (!v) return fallback;
    if (!v->is_string()) fail(at(key), "must be a string", *v);
    return v->get<std::string>();
  }
  // [lo, hi] with 0 < lo <= hi; lo == hi fixes the variable. lo > hi is an empty range.
  bool range(const std::string& key, Range& out) {
    const json* v = find(key);
    if (!v) return false;
    if (!v->is_array() || v->size() != 2 || !(*v)[0].is_number() || !(*v)[1].is_number())
      fail(at(key), "must be [lo, hi]", *v);
    out.lo = (*v)[0].get<double>();
    out.hi = (*v)[1].get<double>();
    if (!std::isfinite(out.lo) || !std::isfinite(out.hi) || !(out.lo > 0))
      fail(at(key), "bounds must be positive and finite", *v);
    if (out.lo > out.hi) fail(at(key), "empty bounds: lo is greater than hi", *v);
    return true;
  }
  Reader sub(const std::string& key) {
    static const json empty = json::object();
    const json* v = find(key);
    return Reader(v ? *v : empty, at(key), source_, keys_read_);
  }
  void finish() const {
    for (auto it = j_.begin(); it != j_.end(); ++it)
      if (!seen_.count(it.key()))
        fail(at(it.key()), "unknown key" + did_you_mean(it.key(), seen_), it.value());
  }
  static bool is_int(const json& v) {
    if (v.is_number_integer()) return std::fabs(v.get<double>()) < 2e9;
    return v.is_number_float() && std::floor(v.get<double>()) == v.get<double>() &&
           std::fabs(v.get<double>()) < 2e9;
  }
  const std::string& source() const { return source_; }

 private:
  const json& j_;
  std::string path_;
  const std::string& source_;
  std::set<std::string>* keys_read_;  // every path looked up, for the design-file reference's test
  std::set<std::string> seen_;
};

// Why particles of diameter dp (count n) cannot go into a cavity of length up to max_length;
// empty when they can.
std::string misfit(const Design& d, const SearchSpec& s, int n, double dp, double max_length) {
  const ContainerSpec& c = d.container;
  const double width = c.shape == ContainerShape::cylinder ? max_length : c.width;
  if (!(dp > 0) || !std::isfinite(dp)) return fmt::format("{} particles: no diameter gives this mass", n);
  if (dp >= max_length)
    return fmt::format("{} particles of {:.4g} mm do not fit a container of length up to {:.4g} mm", n,
                       1e3 * dp, 1e3 * max_length);
  if (dp >= width)
    return fmt::format("{} particles of {:.4g} mm do not fit the container width {:.4g} mm", n, 1e3 * dp,
                       1e3 * width);
  if (dp >= c.height)
    return fmt::format("{} particles of {:.4g} mm do not fit the container height {:.4g} mm", n, 1e3 * dp,
                       1e3 * c.height);
  Design t = d;
  t.container.length = max_length;
  if (c.shape == ContainerShape::cylinder) t.container.width = max_length;
  t.particles.count = n;
  t.particles.diameter = dp;
  const double phi = filling_ratio(t);
  if (phi > s.filling_max)
    return fmt::format("{} particles of {:.4g} mm fill {:.3f} of the largest container, above filling_max {}",
                       n, 1e3 * dp, phi, s.filling_max);
  return {};
}

}  // namespace

const char* algorithm_name(Algorithm a) {
  switch (a) {
    case Algorithm::cobyla:
      return "cobyla";
    case Algorithm::sbplx:
      return "sbplx";
    case Algorithm::grid:
      return "grid";
  }
  return "?";
}

Algorithm parse_algorithm(const std::string& name, const std::string& where) {
  if (name == "cobyla") return Algorithm::cobyla;
  if (name == "sbplx") return Algorithm::sbplx;
  if (name == "grid") return Algorithm::grid;
  throw DesignError(fmt::format(
      "{}: unknown algorithm, must be \"cobyla\", \"sbplx\" or \"grid\" (got \"{}\")", where, name));
}

double diameter_for(const Design& d, double mu, int n, double rho) {
  return std::cbrt(6 * mu * d.structure.mass / (n * d.container.units * rho * std::numbers::pi));
}

double density_for(const Design& d, double mu, int n, double dp) {
  return 6 * mu * d.structure.mass / (n * d.container.units * std::numbers::pi * dp * dp * dp);
}

SearchSpec read_search_spec(const Design& d) {
  return read_search_spec(d, nullptr);
}

SearchSpec read_search_spec(const Design& d, std::set<std::string>* keys_read) {
  SearchSpec s;
  Reader r(d.search, "search", d.source, keys_read);
  s.mass_ratio = r.number("mass_ratio", mass_ratio(d), 0, 100, true);
  const std::string mat = r.text("material", "fixed");
  if (mat == "fixed")
    s.material = Material::fixed;
  else if (mat == "free")
    s.material = Material::free;
  else
    r.fail("search.material", "must be \"fixed\" or \"free\"", json(mat));

  // Particle counts.
  {
    const json* c = r.find("count");
    const json* cs = r.find("counts");
    if (c && cs) r.fail("search.counts", "give either count [lo, hi] or counts [list], not both", *cs);
    if (c) {
      if (!c->is_array() || c->size() != 2 || !Reader::is_int((*c)[0]) || !Reader::is_int((*c)[1]))
        r.fail("search.count", "must be [lo, hi], integers", *c);
      const int lo = static_cast<int>((*c)[0].get<double>()), hi = static_cast<int>((*c)[1].get<double>());
      if (lo < 1) r.fail("search.count", "counts must be at least 1", *c);
      if (lo > hi) r.fail("search.count", "empty bounds: lo is greater than hi", *c);
      if (hi - lo > 200) r.fail("search.count", "at most 201 candidate counts (use counts [list])", *c);
      for (int n = lo; n <= hi; ++n) s.counts.push_back(n);
    } else if (cs) {
      if (!cs->is_array() || cs->empty())
        r.fail("search.counts", "must be a non-empty list of integers", *cs);
      for (const json& v : *cs) {
        if (!Reader::is_int(v) || v.get<double>() < 1 || v.get<double>() > 1e6)
          r.fail("search.counts", "every count must be an integer in [1, 1000000]", v);
        s.counts.push_back(static_cast<int>(v.get<double>()));
      }
      std::sort(s.counts.begin(), s.counts.end());
      s.counts.erase(std::unique(s.counts.begin(), s.counts.end()), s.counts.end());
    } else {
      // Powers of two up to the design's own count, and that count: the designer's count is the
      // most balls budgeted for (a run's cost grows with N), fewer larger balls of the same mass
      // the alternatives (the paper's Figure 11 compares 1 to 128).
      if (d.particles.count < 1)
        r.fail("search.count", "the design has no particles; give count [lo, hi]", json(0));
      for (int n = 1; n < d.particles.count; n *= 2) s.counts.push_back(n);
      s.counts.push_back(d.particles.count);
    }
  }

  s.filling_max = r.number("filling_max", 0.5, 0, 0.5, true);
  const bool has_diameter = r.range("diameter", s.diameter);
  const bool has_density = r.range("density", s.density);
  if (s.material == Material::fixed) {
    if (has_diameter)
      r.fail("search.diameter", "only with material \"free\" (fixed material: d follows from N)",
             d.search["diameter"]);
    if (has_density)
      r.fail("search.density", "only with material \"free\" (fixed material: particles.density)",
             d.search["density"]);
    s.density = {d.particles.density, d.particles.density};
  } else {
    if (!has_density) s.density = {d.particles.density, d.particles.density};
    if (!has_diameter) {
      // Whatever the density range allows.
      s.diameter = {diameter_for(d, s.mass_ratio, s.counts.back(), s.density.hi),
                    diameter_for(d, s.mass_ratio, s.counts.front(), s.density.lo)};
    }
  }
  if (!r.range("length", s.length)) {
    double dmax = 0;
    for (int n : s.counts)
      dmax = std::max(dmax, s.material == Material::fixed
                                ? diameter_for(d, s.mass_ratio, n, s.density.lo)
                                : std::min(s.diameter.hi, diameter_for(d, s.mass_ratio, n, s.density.lo)));
    s.length = {std::min(1.02 * dmax, d.container.length), std::max(2 * d.container.length, 1.1 * dmax)};
  }

  const std::string alg = r.text("algorithm", "cobyla");
  try {
    s.algorithm = parse_algorithm(alg, "search.algorithm");
  } catch (const DesignError&) {
    r.fail("search.algorithm", "unknown algorithm, must be \"cobyla\", \"sbplx\" or \"grid\"", json(alg));
  }
  s.max_evals = r.integer("max_evals", 12, 1, 100000);
  s.time_limit = r.number("time_limit", 0, 0, 1e7);
  s.length_tolerance = r.number("length_tolerance", 0, 0, 1);
  s.diameter_tolerance = r.number("diameter_tolerance", 0, 0, 1);
  s.noise_factor = r.number("noise_factor", 1, 0, 100);
  s.stall = r.integer("stall", 5, 0, 100000);
  s.presample = r.integer("presample", 3, 0, 1000);
  s.confirm_replicates = r.integer("confirm_replicates", 2, 0, 10000);
  s.confirm_candidates = r.integer("confirm_candidates", 2, 1, 100);
  {
    Reader m = r.sub("simulation");
    s.simulation.periods = m.number("periods", 0, 0, 1e7, true);
    s.simulation.transient_periods = m.number("transient_periods", -1, 0, 1e7);
    s.simulation.replicates = m.integer("replicates", 0, 1, 100000);
    s.simulation.steps_per_contact = m.number("steps_per_contact", 0, 1, 1e6);
    m.finish();
    const double periods = s.simulation.periods > 0 ? s.simulation.periods : d.simulation.periods;
    const double transient = s.simulation.transient_periods >= 0
                                 ? s.simulation.transient_periods
                                 : std::min(d.simulation.transient_periods, 0.5 * periods);
    if (transient >= periods)
      m.fail("search.simulation.transient_periods",
             fmt::format("must be less than the periods ({})", periods), json(transient));
  }
  {
    Reader p = r.sub("peak");
    const std::string method = p.text("method", s.peak.method == PeakMethod::model ? "model" : "bracket");
    if (method != "model" && method != "bracket")
      p.fail(p.at("method"), "must be \"model\" or \"bracket\"", json(method));
    s.peak.method = method == "model" ? PeakMethod::model : PeakMethod::bracket;
    s.peak.step = p.number("step", s.peak.step, 0, 0.5, true);
    s.peak.resolution = p.number("resolution", s.peak.resolution, 0, 0.5, true);
    s.peak.max_points = p.integer("max_points", s.peak.max_points, 1, 1000);
    s.peak.grid = p.integer("grid", s.peak.grid, 2, 1000);
    s.peak.flat = p.number("flat", s.peak.flat, 0, 100);
    s.peak.guard = p.number("guard", s.peak.guard, 0, 0.5);
    s.peak.screen = p.integer("screen", s.peak.screen, 0, 100000);
    s.peak.refine = p.integer("refine", s.peak.refine, 1, 2);
    s.peak.warm_transient = p.number("warm_transient", s.peak.warm_transient, 0, 1e6);
    s.peak.bed_particles = p.integer("bed_particles", s.peak.bed_particles, 1, 1000000000);
    s.peak.vertex_replicates = p.integer("vertex_replicates", s.peak.vertex_replicates, 0, 10000);
    s.peak.window_particles = p.integer("window_particles", s.peak.window_particles, 0, 1000000000);
    s.peak.vertex_flank = p.number("vertex_flank", s.peak.vertex_flank, 0, 0.99);
    s.peak.vertex_screen = p.integer("vertex_screen", s.peak.vertex_screen, 0, 10000);
    s.peak.sharp_points = p.integer("sharp_points", s.peak.sharp_points, 0, 1000);
    s.peak.screen_steps_per_contact =
        p.number("screen_steps_per_contact", s.peak.screen_steps_per_contact, 0, 1e6);
    if (s.peak.screen_steps_per_contact > 0 && s.peak.screen_steps_per_contact < std::numbers::pi)
      p.fail(p.at("screen_steps_per_contact"), "must be 0 or at least pi (omega dt <= 1)",
             json(s.peak.screen_steps_per_contact));
    const std::string est = p.text("estimate", s.peak.estimate == PeakEstimate::fit ? "fit" : "max");
    if (est != "max" && est != "fit") p.fail(p.at("estimate"), "must be \"max\" or \"fit\"", json(est));
    s.peak.estimate = est == "fit" ? PeakEstimate::fit : PeakEstimate::max;
    p.finish();
  }
  {
    Reader b = r.sub("robustness");
    s.robustness.tolerance = b.number("tolerance", s.robustness.tolerance, 0, 10, true);
    s.robustness.clearance_step = b.number("clearance_step", 0, 0, 1);
    s.robustness.max_evals = b.integer("max_evals", s.robustness.max_evals, 0, 10000);
    s.robustness.amplitude = b.boolean("amplitude", s.robustness.amplitude);
    s.robustness.amplitude_factor = b.number("amplitude_factor", s.robustness.amplitude_factor, 1, 100, true);
    s.robustness.amplitude_evals = b.integer("amplitude_evals", s.robustness.amplitude_evals, 0, 10000);
    b.finish();
  }
  {
    Reader p = r.sub("report");
    s.curve_points = p.integer("curve_points", s.curve_points, 0, 10000);
    p.finish();
  }
  r.finish();

  // The mass must fit: at least one candidate count, at the largest container the bounds allow.
  std::string why;
  int fits = 0;
  for (int n : s.counts) {
    std::string w;
    if (s.material == Material::fixed) {
      w = misfit(d, s, n, diameter_for(d, s.mass_ratio, n, s.density.lo), s.length.hi);
    } else {
      const double lo = std::max(s.diameter.lo, diameter_for(d, s.mass_ratio, n, s.density.hi));
      const double hi = std::min(s.diameter.hi, diameter_for(d, s.mass_ratio, n, s.density.lo));
      if (lo > hi * (1 + 1e-12))
        w = fmt::format("{} particles: no diameter in [{:.4g}, {:.4g}] mm gives a density in [{}, {}] kg/m^3",
                        n, 1e3 * s.diameter.lo, 1e3 * s.diameter.hi, s.density.lo, s.density.hi);
      else
        w = misfit(d, s, n, lo, s.length.hi);
    }
    if (w.empty())
      ++fits;
    else
      why = w;
  }
  if (fits == 0)
    r.fail("search.mass_ratio", fmt::format("the particle mass cannot fit: {}", why), json(s.mass_ratio));
  return s;
}

nlohmann::json to_json(const SearchSpec& s) {
  json j = {{"mass_ratio", s.mass_ratio},
            {"material", s.material == Material::fixed ? "fixed" : "free"},
            {"length", {s.length.lo, s.length.hi}},
            {"counts", s.counts},
            {"filling_max", s.filling_max},
            {"algorithm", algorithm_name(s.algorithm)},
            {"max_evals", s.max_evals},
            {"time_limit", s.time_limit},
            {"length_tolerance", s.length_tolerance},
            {"noise_factor", s.noise_factor},
            {"stall", s.stall},
            {"presample", s.presample},
            {"confirm_replicates", s.confirm_replicates},
            {"confirm_candidates", s.confirm_candidates},
            {"peak",
             {{"method", s.peak.method == PeakMethod::model ? "model" : "bracket"},
              {"step", s.peak.step},
              {"resolution", s.peak.resolution},
              {"max_points", s.peak.max_points},
              {"grid", s.peak.grid},
              {"flat", s.peak.flat},
              {"guard", s.peak.guard},
              {"screen", s.peak.screen},
              {"refine", s.peak.refine},
              {"warm_transient", s.peak.warm_transient},
              {"bed_particles", s.peak.bed_particles},
              {"vertex_replicates", s.peak.vertex_replicates},
              {"screen_steps_per_contact", s.peak.screen_steps_per_contact},
              {"window_particles", s.peak.window_particles},
              {"vertex_flank", s.peak.vertex_flank},
              {"vertex_screen", s.peak.vertex_screen},
              {"sharp_points", s.peak.sharp_points},
              {"estimate", s.peak.estimate == PeakEstimate::fit ? "fit" : "max"}}},
            {"robustness",
             {{"tolerance", s.robustness.tolerance},
              {"clearance_step", s.robustness.clearance_step},
              {"max_evals", s.robustness.max_evals},
              {"amplitude", s.robustness.amplitude},
              {"amplitude_factor", s.robustness.amplitude_factor},
              {"amplitude_evals", s.robustness.amplitude_evals}}},
            {"report", {{"curve_points", s.curve_points}}}};
  json sim = json::object();
  if (s.simulation.periods > 0) sim["periods"] = s.simulation.periods;
  if (s.simulation.transient_periods >= 0) sim["transient_periods"] = s.simulation.transient_periods;
  if (s.simulation.replicates > 0) sim["replicates"] = s.simulation.replicates;
  if (s.simulation.steps_per_contact > 0) sim["steps_per_contact"] = s.simulation.steps_per_contact;
  j["simulation"] = sim;
  if (s.material == Material::free) {
    j["diameter"] = {s.diameter.lo, s.diameter.hi};
    j["density"] = {s.density.lo, s.density.hi};
    j["diameter_tolerance"] = s.diameter_tolerance;
  }
  return j;
}

Design search_design(const Design& d, const SearchSpec& s) {
  Design t = d;
  if (s.simulation.periods > 0) t.simulation.periods = s.simulation.periods;
  if (s.simulation.transient_periods >= 0)
    t.simulation.transient_periods = s.simulation.transient_periods;
  else
    t.simulation.transient_periods = std::min(d.simulation.transient_periods, 0.5 * t.simulation.periods);
  if (s.simulation.replicates > 0) t.simulation.replicates = s.simulation.replicates;
  if (s.simulation.steps_per_contact > 0) t.simulation.steps_per_contact = s.simulation.steps_per_contact;
  return t;
}

}  // namespace pdamp::opt
