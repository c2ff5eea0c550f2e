#include "sim/design.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <numbers>
#include <set>
#include <sstream>
#include <utility>
#include <vector>

#include "sim/suggest.h"

namespace pdamp {
namespace {

using nlohmann::json;

// A value as it appears in a message: JSON text, cut short. dump() would print a non-finite
// double as "null", which hides the problem.
std::string shown(const json& v) {
  if (v.is_number_float() && !std::isfinite(v.get<double>())) return fmt::format("{}", v.get<double>());
  // Invalid UTF-8 (a --set value is any bytes) is shown with replacement characters, not thrown.
  std::string s = v.dump(-1, ' ', false, json::error_handler_t::replace);
  if (s.size() > 60) s = s.substr(0, 57) + "...";
  return s;
}

// Whether `s` is valid UTF-8: JSON strings must be, and every key and value of a design is.
bool valid_utf8(const std::string& s) {
  try {
    (void)json(s).dump();
    return true;
  } catch (const json::type_error&) {
    return false;
  }
}

std::string join(const std::string& path, const std::string& key) {
  return path.empty() ? key : path + "." + key;
}

// Reads one JSON object; every key must be taken, or finish() reports it as unknown.
// simulation.pair_search's names, for reading and writing a design.
constexpr std::pair<const char*, PairChoice> kPairChoices[] = {{"auto", PairChoice::automatic},
                                                               {"none", PairChoice::none},
                                                               {"brute", PairChoice::brute},
                                                               {"list", PairChoice::list}};

class Section {
 public:
  Section(const json& j, std::string path, const std::string& source,
          std::set<std::string>* keys_read = nullptr)
      : j_(j), path_(std::move(path)), source_(source), keys_read_(keys_read) {
    if (!j_.is_object()) fail(path_.empty() ? "<root>" : path_, "must be a JSON object", j_);
  }

  [[noreturn]] void fail(const std::string& path, const std::string& what, const json& v) const {
    throw DesignError(fmt::format("{}: {}: {} (got {})", source_, path, what, shown(v)), path);
  }
  std::string at(const std::string& key) const { return join(path_, key); }
  bool has(const std::string& key) const { return j_.contains(key); }
  // The value as written (for messages about a value checked against another); `fallback` when absent.
  json written(const std::string& key, const json& fallback) const {
    return j_.contains(key) ? j_.at(key) : fallback;
  }

  const json* find(const std::string& key) {
    seen_.insert(key);
    if (keys_read_) keys_read_->insert(at(key));
    auto it = j_.find(key);
    return it == j_.end() ? nullptr : &*it;
  }
  const json& need(const std::string& key) {
    const json* v = find(key);
    if (!v) throw DesignError(fmt::format("{}: {}: required key is missing", source_, at(key)), at(key));
    return *v;
  }

  double number(const std::string& key, const json& v) const {
    if (!v.is_number()) fail(at(key), "must be a number", v);
    double x = v.get<double>();
    if (!std::isfinite(x)) fail(at(key), "must be finite", v);
    return x;
  }
  double positive(const std::string& key, bool required, double fallback) {
    const json* v = required ? &need(key) : find(key);
    if (!v) return fallback;
    double x = number(key, *v);
    if (!(x > 0)) fail(at(key), "must be positive", *v);
    return x;
  }
  double non_negative(const std::string& key, bool required, double fallback) {
    const json* v = required ? &need(key) : find(key);
    if (!v) return fallback;
    double x = number(key, *v);
    if (x < 0) fail(at(key), "must not be negative", *v);
    return x;
  }
  double in_range(const std::string& key, bool required, double fallback, double lo, double hi, bool lo_open,
                  const char* what) {
    const json* v = required ? &need(key) : find(key);
    if (!v) return fallback;
    double x = number(key, *v);
    if (x > hi || x < lo || (lo_open && x == lo)) fail(at(key), what, *v);
    return x;
  }
  // An integer in [lo, hi]. JSON has one number type, so 3.0 is accepted as 3; 3.5 is not. The
  // three storage kinds are range-checked before any conversion, so 1e20 or 2^64 cannot wrap.
  long long integer(const std::string& key, bool required, long long fallback, long long lo, long long hi) {
    const json* v = required ? &need(key) : find(key);
    if (!v) return fallback;
    const std::string range = fmt::format("must be an integer in [{}, {}]", lo, hi);
    if (v->is_number_unsigned()) {
      const auto u = v->get<std::uint64_t>();
      if (hi < 0 || u > static_cast<std::uint64_t>(hi) || static_cast<long long>(u) < lo)
        fail(at(key), range, *v);
      return static_cast<long long>(u);
    }
    if (v->is_number_integer()) {
      const auto x = v->get<std::int64_t>();
      if (x < lo || x > hi) fail(at(key), range, *v);
      return x;
    }
    if (v->is_number_float()) {
      const double x = v->get<double>();
      if (!std::isfinite(x) || std::floor(x) != x) fail(at(key), "must be an integer", *v);
      if (x < static_cast<double>(lo) || x > static_cast<double>(hi)) fail(at(key), range, *v);
      return static_cast<long long>(x);
    }
    fail(at(key), "must be an integer", *v);
  }
  bool boolean(const std::string& key, bool fallback) {
    const json* v = find(key);
    if (!v) return fallback;
    if (!v->is_boolean()) fail(at(key), "must be true or false", *v);
    return v->get<bool>();
  }
  // "auto" (or absent), true or false.
  WallSkip choice_or_boolean(const std::string& key) {
    const json* v = find(key);
    if (!v || (v->is_string() && v->get<std::string>() == "auto")) return WallSkip::automatic;
    if (!v->is_boolean()) fail(at(key), "must be \"auto\", true or false", *v);
    return v->get<bool>() ? WallSkip::on : WallSkip::off;
  }
  std::string text(const std::string& key, const std::string& fallback) {
    const json* v = find(key);
    if (!v) return fallback;
    if (!v->is_string()) fail(at(key), "must be a string", *v);
    return v->get<std::string>();
  }
  Section sub(const std::string& key, bool required) {
    static const json empty = json::object();
    const json* v = required ? &need(key) : find(key);
    return Section(v ? *v : empty, at(key), source_, keys_read_);
  }
  // Every key must have been read. `hint` names keys that belong to another variant of this
  // section (a box's "length" in a cylinder), with what to say about them.
  void finish(const std::vector<std::pair<std::string, std::string>>& hints = {}) const {
    for (auto it = j_.begin(); it != j_.end(); ++it) {
      if (seen_.count(it.key())) continue;
      for (const auto& [k, why] : hints)
        if (k == it.key()) fail(at(it.key()), "unknown key " + why, it.value());
      fail(at(it.key()), "unknown key" + did_you_mean(it.key(), seen_), it.value());
    }
  }

 private:
  const json& j_;
  std::string path_;
  const std::string& source_;
  std::set<std::string>* keys_read_;  // every path looked up, for the design-file reference's test
  std::set<std::string> seen_;
};

}  // namespace

Override parse_override(const std::string& assignment) {
  const auto eq = assignment.find('=');
  if (eq == std::string::npos || eq == 0)
    throw DesignError(fmt::format("--set: expected PATH=VALUE (got \"{}\")", assignment));
  if (!valid_utf8(assignment))
    throw DesignError(fmt::format("--set: not valid UTF-8 (got {})", shown(json(assignment))));
  Override o;
  o.path = assignment.substr(0, eq);
  const std::string value = assignment.substr(eq + 1);
  for (size_t i = 0; i <= o.path.size(); ++i) {
    size_t dot = o.path.find('.', i);
    if (dot == std::string::npos) dot = o.path.size();
    if (dot == i)
      throw DesignError(
          fmt::format("--set: malformed path, an empty name between dots (got \"{}\")", assignment));
    i = dot;
  }
  if (value.empty())
    throw DesignError(fmt::format("--set: {}: empty value (got \"{}\")", o.path, assignment), o.path);
  o.value = json::parse(value, nullptr, /*allow_exceptions=*/false);
  if (o.value.is_discarded()) o.value = value;  // a bare word: a string
  return o;
}

void apply_overrides(json& j, const std::vector<Override>& overrides, const std::string& source) {
  for (const Override& o : overrides) {
    json* node = &j;
    std::stringstream ss(o.path);
    std::string part, walked;
    std::vector<std::string> parts;
    while (std::getline(ss, part, '.')) parts.push_back(part);
    for (size_t i = 0; i < parts.size(); ++i) {
      if (!node->is_object())
        throw DesignError(fmt::format("{}: {}: --set {} cannot descend into it, it is not an object (got {})",
                                      source, walked.empty() ? "<root>" : walked, o.path, shown(*node)),
                          walked);
      walked = join(walked, parts[i]);
      if (i + 1 == parts.size()) {
        (*node)[parts[i]] = o.value;
      } else {
        if (!node->contains(parts[i])) (*node)[parts[i]] = json::object();
        node = &(*node)[parts[i]];
      }
    }
  }
}

Design design_from_json(const json& j, const std::string& source) {
  return design_from_json(j, source, nullptr);
}

Design design_from_json(const json& j, const std::string& source, std::set<std::string>* keys_read) {
  Design d;
  d.source = source;
  d.raw = j;
  Section root(j, "", source, keys_read);
  d.name = root.text("name", "unnamed");
  d.description = root.text("description", "");

  {
    Section s = root.sub("structure", true);
    d.structure.mass = s.positive("mass", true, 0);
    d.structure.natural_frequency = s.positive("natural_frequency", true, 0);
    d.structure.damping_ratio = s.in_range("damping_ratio", true, 0, 0, 1, false, "must be in [0, 1]");
    d.structure.fixed = s.boolean("fixed", false);
    s.finish();
  }
  const double fn = d.structure.natural_frequency;
  {
    Section s = root.sub("excitation", true);
    d.excitation.amplitude = s.non_negative("amplitude", true, 0);
    d.excitation.band_lo = 0.8 * fn;
    d.excitation.band_hi = 1.2 * fn;
    if (const json* b = s.find("band")) {
      const std::string at = s.at("band");
      if (!b->is_array() || b->size() != 2) s.fail(at, "must be [f_lo, f_hi] in Hz", *b);
      for (int k = 0; k < 2; ++k) {
        const json& f = (*b)[k];
        const std::string atk = fmt::format("{}[{}]", at, k);
        if (!f.is_number()) s.fail(atk, "must be a frequency in Hz", f);
        if (!(f.get<double>() > 0) || !std::isfinite(f.get<double>()))
          s.fail(atk, "must be a positive frequency in Hz", f);
      }
      d.excitation.band_lo = (*b)[0].get<double>();
      d.excitation.band_hi = (*b)[1].get<double>();
      // An empty band ([f, f]) is refused too: a sweep over it would repeat one frequency.
      if (!(d.excitation.band_lo < d.excitation.band_hi)) s.fail(at, "must satisfy f_lo < f_hi", *b);
    }
    s.finish();
  }
  // With no structural damping the bare response is infinite at fn, and R = 0 for any damper.
  if (d.structure.damping_ratio == 0 && !d.structure.fixed && d.excitation.band_lo <= fn &&
      fn <= d.excitation.band_hi)
    root.fail(
        "structure.damping_ratio",
        fmt::format(
            "must be positive when the band [{:.6g}, {:.6g}] Hz holds fn = {:.6g} Hz: the bare response "
            "sigma_x0 is infinite there",
            d.excitation.band_lo, d.excitation.band_hi, fn),
        j.at("structure").at("damping_ratio"));
  {
    Section s = root.sub("container", true);
    const std::string shape = s.text("shape", "box");
    std::vector<std::pair<std::string, std::string>> hints;
    if (shape == "box") {
      d.container.shape = ContainerShape::box;
      d.container.length = s.positive("length", true, 0);
      d.container.width = s.positive("width", true, 0);
      hints = {{"diameter", "for a box (a cylinder has \"diameter\"; set \"shape\": \"cylinder\")"}};
    } else if (shape == "cylinder") {
      d.container.shape = ContainerShape::cylinder;
      d.container.length = s.positive("diameter", true, 0);
      d.container.width = d.container.length;
      hints = {{"length", "for a cylinder (it has \"diameter\" and \"height\")"},
               {"width", "for a cylinder (it has \"diameter\" and \"height\")"}};
    } else {
      s.fail(s.at("shape"), "must be \"box\" or \"cylinder\"", json(shape));
    }
    d.container.height = s.positive("height", true, 0);
    d.container.units = static_cast<int>(s.integer("units", false, 1, 1, 10000));
    s.finish(hints);
  }
  {
    Section s = root.sub("particles", true);
    d.particles.count = static_cast<int>(s.integer("count", true, 0, 0, max_total_particles));
    d.particles.diameter = s.positive("diameter", true, 0);
    d.particles.density = s.positive("density", true, 0);
    s.finish();
  }
  {
    Section s = root.sub("contact", true);
    const char* e_msg = "must be in (0, 1]";
    const double e = s.in_range("restitution", false, 0.75, 0, 1, true, e_msg);
    d.contact.wall_restitution = s.in_range("wall_restitution", false, e, 0, 1, true, e_msg);
    d.contact.particle_restitution = s.in_range("particle_restitution", false, e, 0, 1, true, e_msg);
    const char* mu_msg = "must be in [0, 10]";
    const double mu = s.in_range("friction", false, 0, 0, 10, false, mu_msg);
    d.contact.wall_friction = s.in_range("wall_friction", false, mu, 0, 10, false, mu_msg);
    d.contact.particle_friction = s.in_range("particle_friction", false, mu, 0, 10, false, mu_msg);
    d.contact.wall_stiffness = s.positive("wall_stiffness", true, 0);
    d.contact.particle_stiffness = s.positive("particle_stiffness", true, 0);
    s.finish();
  }
  if (const json* g = root.find("gravity")) {
    d.gravity = root.number("gravity", *g);
    if (d.gravity < 0 || d.gravity > 1000) root.fail("gravity", "must be in [0, 1000] m/s^2", *g);
  }
  {
    Section s = root.sub("simulation", false);
    d.simulation.periods = s.in_range("periods", false, 250, 0, 1e7, true, "must be in (0, 1e7]");
    d.simulation.transient_periods =
        s.in_range("transient_periods", false, std::min(50.0, 0.2 * d.simulation.periods), 0, 1e7, false,
                   "must be in [0, 1e7]");
    if (d.simulation.transient_periods >= d.simulation.periods)
      s.fail(s.at("transient_periods"),
             fmt::format("must be less than simulation.periods = {}", d.simulation.periods),
             s.written("transient_periods", json(d.simulation.transient_periods)));
    d.simulation.seed = static_cast<std::uint64_t>(s.integer("seed", false, 1, 0, (1LL << 53)));
    d.simulation.replicates = static_cast<int>(s.integer("replicates", false, 1, 1, 10000));
    const std::string integ = s.text("integrator", "verlet");
    if (integ == "verlet")
      d.simulation.integrator = Integrator::verlet;
    else if (integ == "rk4")
      d.simulation.integrator = Integrator::rk4;
    else
      s.fail(s.at("integrator"), "must be \"verlet\" or \"rk4\"", json(integ));
    const std::string start = s.text("start", "rest");
    if (start == "rest")
      d.simulation.start = Start::rest;
    else if (start == "orbit")
      d.simulation.start = Start::orbit;
    else
      s.fail(s.at("start"), "must be \"rest\" or \"orbit\"", json(start));
    d.simulation.orbit_damping_ratio =
        s.in_range("orbit_damping_ratio", false, 0, 0, 10, false, "must be in [0, 10]");
    // It picks the orbit a run starts on; from rest there is none, and it would be ignored.
    if (d.simulation.orbit_damping_ratio > 0 && d.simulation.start != Start::orbit)
      s.fail(s.at("orbit_damping_ratio"), "needs simulation.start = \"orbit\" (a run from rest has no orbit)",
             s.written("orbit_damping_ratio", json(d.simulation.orbit_damping_ratio)));
    d.simulation.time_step = s.non_negative("time_step", false, 0);
    // 0: the step rule (sim/model.h, base_time_step). Fewer than pi steps per contact is
    // omega dt > 1, which compile_model refuses anyway.
    d.simulation.steps_per_contact =
        s.in_range("steps_per_contact", false, 0, 0, 1e6, false, "must be 0 (the rule) or in [pi, 1e6]");
    if (d.simulation.steps_per_contact > 0 && d.simulation.steps_per_contact < std::numbers::pi)
      s.fail(s.at("steps_per_contact"), "must be 0 (the rule) or in [pi, 1e6]",
             s.written("steps_per_contact", json(d.simulation.steps_per_contact)));
    d.simulation.batches = static_cast<int>(s.integer("batches", false, 10, 2, 10000));
    d.simulation.points = static_cast<int>(s.integer("points", false, 21, 1, 10000));
    d.simulation.target_stderr = s.in_range("target_stderr", false, 0, 0, 1, false, "must be in [0, 1]");
    d.simulation.batch_periods = s.in_range("batch_periods", false, 0, 0, 1e6, false, "must be in [0, 1e6]");
    d.simulation.min_batches = static_cast<int>(s.integer("min_batches", false, 8, 2, 10000));
    d.simulation.settle_periods =
        s.in_range("settle_periods", false, -1, -1, 1e7, false, "must be -1 (automatic) or in [0, 1e7]");
    if (d.simulation.settle_periods < 0 && d.simulation.settle_periods != -1)
      s.fail(s.at("settle_periods"), "must be -1 (automatic) or in [0, 1e7]",
             json(d.simulation.settle_periods));
    d.simulation.free_flight = s.boolean("free_flight", false);
    // compile_model lowers it where the contacts allow fewer (omega K dt <= 1).
    d.simulation.rest_steps = static_cast<int>(s.integer("rest_steps", false, 1, 1, 16));
    const std::string pairs = s.text("pair_search", "auto");
    const auto named = std::find_if(std::begin(kPairChoices), std::end(kPairChoices),
                                    [&](const auto& c) { return pairs == c.first; });
    if (named == std::end(kPairChoices))
      s.fail(s.at("pair_search"), "must be \"auto\", \"none\", \"brute\" or \"list\"", json(pairs));
    d.simulation.pair_search = named->second;
    // Without a pair search two particles of a cavity would pass through each other.
    if (d.simulation.pair_search == PairChoice::none && d.particles.count > 1)
      s.fail(s.at("pair_search"),
             fmt::format("\"none\" needs one particle per cavity (particles.count is {}: they can touch)",
                         d.particles.count),
             json(pairs));
    d.simulation.skip_walls = s.choice_or_boolean("skip_walls");
    d.simulation.skip_rotation = s.boolean("skip_rotation", true);
    s.finish();
  }
  if (const json* sr = root.find("search")) {
    if (!sr->is_object()) root.fail("search", "must be a JSON object", *sr);
    d.search = *sr;
  } else {
    d.search = json::object();
  }
  root.finish();

  // Cross-field checks: the particles must fit in the cavity.
  const double dp = d.particles.diameter;
  const ContainerSpec& c = d.container;
  const bool cyl = c.shape == ContainerShape::cylinder;
  if (dp >= c.length)
    root.fail("particles.diameter",
              fmt::format("must be less than container.{} = {} m", cyl ? "diameter" : "length", c.length),
              json(dp));
  if (!cyl && dp >= c.width)
    root.fail("particles.diameter", fmt::format("must be less than container.width = {} m", c.width),
              json(dp));
  if (dp >= c.height)
    root.fail("particles.diameter", fmt::format("must be less than container.height = {} m", c.height),
              json(dp));
  if (static_cast<long long>(d.particles.count) * c.units > max_total_particles)
    root.fail("particles.count",
              fmt::format("{} per cavity x {} cavities is more than {} particles in all", d.particles.count,
                          c.units, max_total_particles),
              json(d.particles.count));
  // Random packing of equal spheres cannot exceed about 0.64, and the placement of a random start
  // (sim/state.cpp: random sequential addition, then a cubic lattice of pitch 1.02 d, which
  // holds at most 0.49) needs room to spare. Beyond 0.5 it would jam, so refuse it here.
  const double phi = filling_ratio(d);
  if (phi > max_filling_ratio)
    root.fail("particles.count",
              fmt::format("{} particles of {} m fill {:.3f} of the cavity; at most {:.2f} can be placed",
                          d.particles.count, dp, phi, max_filling_ratio),
              json(d.particles.count));
  return d;
}

namespace {

// Parses a file, refusing a key repeated inside one object; the error names its path.
json parse_strict(std::istream& in, const std::string& path) {
  struct Frame {
    std::set<std::string> keys;
    std::string path, last;
    bool object = false;
  };
  std::vector<Frame> stack;
  std::string duplicate;
  json::parser_callback_t cb = [&](int, json::parse_event_t ev, json& parsed) {
    using E = json::parse_event_t;
    if (ev == E::object_start || ev == E::array_start) {
      std::string p;
      if (!stack.empty())
        p = stack.back().object ? join(stack.back().path, stack.back().last) : stack.back().path + "[]";
      stack.push_back({{}, p, "", ev == E::object_start});
    } else if (ev == E::object_end || ev == E::array_end) {
      if (!stack.empty()) stack.pop_back();
    } else if (ev == E::key && !stack.empty()) {
      Frame& top = stack.back();
      top.last = parsed.get<std::string>();
      if (!top.keys.insert(top.last).second && duplicate.empty()) duplicate = join(top.path, top.last);
    }
    return true;
  };
  try {
    json j = json::parse(in, cb, /*allow_exceptions=*/true, /*ignore_comments=*/false);
    if (!duplicate.empty())
      throw DesignError(
          fmt::format("{}: {}: duplicate key (each key may appear once in an object)", path, duplicate),
          duplicate);
    return j;
  } catch (const json::exception& e) {
    // nlohmann's what() starts with "[json.exception.parse_error.101] "; the rest is the story.
    std::string what = e.what();
    if (auto close = what.find("] "); what.rfind("[json.exception", 0) == 0 && close != std::string::npos)
      what = what.substr(close + 2);
    throw DesignError(fmt::format("{}: not valid JSON: {}", path, what));
  }
}

// True when `error_path` lies at, under or above an override's path.
bool touches(const std::string& error_path, const std::string& set_path) {
  auto under = [](const std::string& a, const std::string& b) {
    return a == b || (a.size() > b.size() && a.compare(0, b.size(), b) == 0 &&
                      (a[b.size()] == '.' || a[b.size()] == '['));
  };
  return !error_path.empty() && (under(error_path, set_path) || under(set_path, error_path));
}

}  // namespace

json design_to_json(const Design& d) {
  json c = d.container.shape == ContainerShape::box
               ? json{{"shape", "box"}, {"length", d.container.length}, {"width", d.container.width}}
               : json{{"shape", "cylinder"}, {"diameter", d.container.length}};
  c["height"] = d.container.height;
  c["units"] = d.container.units;
  const SimulationSpec& s = d.simulation;
  json j = json{
      {"name", d.name},
      {"description", d.description},
      {"structure",
       {{"mass", d.structure.mass},
        {"natural_frequency", d.structure.natural_frequency},
        {"damping_ratio", d.structure.damping_ratio},
        {"fixed", d.structure.fixed}}},
      {"excitation",
       {{"amplitude", d.excitation.amplitude}, {"band", {d.excitation.band_lo, d.excitation.band_hi}}}},
      {"container", c},
      {"particles",
       {{"count", d.particles.count}, {"diameter", d.particles.diameter}, {"density", d.particles.density}}},
      {"contact",
       {{"wall_restitution", d.contact.wall_restitution},
        {"particle_restitution", d.contact.particle_restitution},
        {"wall_friction", d.contact.wall_friction},
        {"particle_friction", d.contact.particle_friction},
        {"wall_stiffness", d.contact.wall_stiffness},
        {"particle_stiffness", d.contact.particle_stiffness}}},
      {"gravity", d.gravity},
      {"simulation",
       {{"periods", s.periods},
        {"transient_periods", s.transient_periods},
        {"seed", s.seed},
        {"replicates", s.replicates},
        {"integrator", s.integrator == Integrator::rk4 ? "rk4" : "verlet"},
        {"time_step", s.time_step},
        {"steps_per_contact", s.steps_per_contact},
        {"batches", s.batches},
        {"target_stderr", s.target_stderr},
        {"batch_periods", s.batch_periods},
        {"min_batches", s.min_batches},
        {"points", s.points}}}};
  // Written only when not the default, so that a design that leaves these options at their
  // defaults keeps the identity (task keys, study hashes) of one written without them.
  if (s.start == Start::orbit) j["simulation"]["start"] = "orbit";
  if (s.settle_periods != -1) j["simulation"]["settle_periods"] = s.settle_periods;
  if (s.orbit_damping_ratio != 0) j["simulation"]["orbit_damping_ratio"] = s.orbit_damping_ratio;
  if (s.free_flight) j["simulation"]["free_flight"] = true;
  if (s.rest_steps != 1) j["simulation"]["rest_steps"] = s.rest_steps;
  if (s.pair_search != PairChoice::automatic)
    for (const auto& [name, choice] : kPairChoices)
      if (choice == s.pair_search) j["simulation"]["pair_search"] = name;
  if (s.skip_walls != WallSkip::automatic) j["simulation"]["skip_walls"] = s.skip_walls == WallSkip::on;
  if (!s.skip_rotation) j["simulation"]["skip_rotation"] = false;
  return j;
}

Design load_design(const std::string& path, const std::vector<Override>& overrides) {
  namespace fs = std::filesystem;
  std::error_code ec;
  if (!fs::exists(path, ec)) throw DesignError(fmt::format("{}: no such design file", path));
  if (fs::is_directory(path, ec))
    throw DesignError(fmt::format("{}: is a directory, not a design file", path));
  std::ifstream in(path, std::ios::binary);
  if (!in) throw DesignError(fmt::format("{}: cannot open design file (not readable)", path));
  return load_design_json(parse_strict(in, path), path, overrides);
}

Design load_design_json(nlohmann::json j, const std::string& source, const std::vector<Override>& overrides) {
  try {
    apply_overrides(j, overrides, source);
    return design_from_json(j, source);
  } catch (const DesignError& e) {
    // Name the override that put the bad value there, the last one that touched the path.
    for (auto it = overrides.rbegin(); it != overrides.rend(); ++it)
      if (touches(e.path(), it->path))
        throw DesignError(fmt::format("{} [set by --set {}]", e.what(), it->path), e.path());
    throw;
  }
}

double particle_mass(const Design& d) {
  const double r = 0.5 * d.particles.diameter;
  return d.particles.density * 4.0 / 3.0 * std::numbers::pi * r * r * r;
}
double total_particle_mass(const Design& d) {
  return particle_mass(d) * d.particles.count * d.container.units;
}
double mass_ratio(const Design& d) {
  return total_particle_mass(d) / d.structure.mass;
}
double cavity_volume(const Design& d) {
  const ContainerSpec& c = d.container;
  if (c.shape == ContainerShape::cylinder) return std::numbers::pi * 0.25 * c.length * c.length * c.height;
  return c.length * c.width * c.height;
}
double filling_ratio(const Design& d) {
  const double r = 0.5 * d.particles.diameter;
  return d.particles.count * 4.0 / 3.0 * std::numbers::pi * r * r * r / cavity_volume(d);
}

}  // namespace pdamp
