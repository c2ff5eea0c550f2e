#include "bench/soak.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <numbers>
#include <random>

#include "exec/limits.h"
#include "sim/design.h"
#include "sim/state.h"

namespace pdamp::soak {

using nlohmann::json;

namespace {

constexpr double kPi = std::numbers::pi;

// splitmix64 of (seed, index): design i's own stream, unrelated to its neighbours'.
std::uint64_t mix(std::uint64_t seed, int index) {
  std::uint64_t z = seed * 0x9E3779B97F4A7C15ULL + static_cast<std::uint64_t>(index) + 0x632BE59BD9B4E019ULL;
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
  return z ^ (z >> 31);
}

class Draw {
 public:
  explicit Draw(std::uint64_t seed) : rng_(seed) {}
  double uniform(double lo, double hi) { return std::uniform_real_distribution<double>(lo, hi)(rng_); }
  double log_uniform(double lo, double hi) { return std::exp(uniform(std::log(lo), std::log(hi))); }
  bool chance(double p) { return uniform(0, 1) < p; }
  int integer(int lo, int hi) { return std::uniform_int_distribution<int>(lo, hi)(rng_); }
  // Log-uniform over the integers lo .. hi, each end as likely as its neighbours.
  int log_integer(int lo, int hi) {
    const int n = static_cast<int>(std::floor(log_uniform(lo, hi + 1.0)));
    return std::clamp(n, lo, hi);
  }

 private:
  std::mt19937_64 rng_;
};

}  // namespace

stress::Case draw(std::uint64_t seed, int index) {
  Draw r(mix(seed, index));
  const bool cylinder = r.chance(0.3);
  const int units = r.chance(0.7) ? 1 : r.integer(2, 3);
  const int n = r.log_integer(1, 200);
  const double d = r.log_uniform(2e-3, 20e-3), rad = 0.5 * d;
  const double rho = r.uniform(1000, 8000);
  const double mp = rho * kPi / 6 * d * d * d;
  const double phi = r.log_uniform(0.01, 0.35);
  const double volume = n * kPi / 6 * d * d * d / phi;  // one cavity [m^3]
  const double side_min = 1.2 * d;
  json container;
  double floor_area = 0, height = 0;
  if (cylinder) {
    const double aspect = r.log_uniform(0.4, 2.5);  // height / diameter
    double dia = std::max(side_min, std::cbrt(4 * volume / (kPi * aspect)));
    height = std::max(side_min, aspect * dia);
    while (lattice_capacity(ContainerShape::cylinder, dia, dia, height, rad) < n) {
      dia *= 1.05;
      height *= 1.05;
    }
    floor_area = kPi / 4 * dia * dia;
    container = {{"shape", "cylinder"}, {"diameter", dia}, {"height", height}, {"units", units}};
  } else {
    const double ax = r.log_uniform(0.4, 2.5), ay = r.log_uniform(0.4, 2.5), az = r.log_uniform(0.4, 2.5);
    const double s = std::cbrt(volume / (ax * ay * az));
    double dx = std::max(side_min, s * ax), dy = std::max(side_min, s * ay);
    height = std::max(side_min, s * az);
    while (lattice_capacity(ContainerShape::box, dx, dy, height, rad) < n) {
      dx *= 1.05;
      dy *= 1.05;
      height *= 1.05;
    }
    floor_area = dx * dy;
    container = {{"shape", "box"}, {"length", dx}, {"width", dy}, {"height", height}, {"units", units}};
  }
  const double fn = r.log_uniform(2, 40), zeta = r.log_uniform(0.001, 0.05);
  const double mass = n * units * mp / r.log_uniform(0.01, 0.3);
  const double amplitude = r.log_uniform(1e-6, 1e-3);
  const double f = r.uniform(0.8 * fn, 1.2 * fn);
  const double gravity = r.chance(0.7) ? 9.81 : r.chance(0.5) ? 0.0 : r.uniform(0, 30);
  auto restitution = [&r] { return r.uniform(0.05, 0.99); };
  auto friction = [&r] { return r.chance(0.25) ? 0.0 : r.uniform(0, 1); };
  const double e_wall = restitution(), e_part = restitution(), mu_wall = friction(), mu_part = friction();
  const bool rk4 = r.chance(0.25);
  const int rest_steps = !rk4 && r.chance(0.2) ? r.integer(2, 8) : 1;
  const bool orbit = r.chance(0.2);
  double periods = r.uniform(2, 5);
  const std::uint64_t placement_seed = static_cast<std::uint64_t>(r.integer(1, 1 << 30));

  // The least stiffness (soak.h): fast against the structure, a small sag under the bed's weight,
  // a small overlap at the fastest impact the run can reach.
  const double wn = 2 * kPi * fn, w = 2 * kPi * f;
  const double layers = 1 + n * d * d / floor_area;  // spheres stacked on a floor contact
  const double gain = orbit ? 1 / (2 * zeta) : std::min(1 / (2 * zeta), kPi * periods + 1);
  const double v = 2 * (w * amplitude * gain + std::sqrt(2 * gravity * height));
  const double k_fast = mp * (20 * wn) * (20 * wn);
  const double k_sag = layers * mp * gravity / (0.02 * rad);
  const double k_wall = std::max({k_fast, k_sag, mp * std::pow(v / (0.05 * rad), 2)});
  // A pair meets at up to twice the speed with half the mass: 2 m (v / 0.05 r)^2.
  const double k_pair = std::max({k_fast, k_sag, 2 * mp * std::pow(v / (0.05 * rad), 2)});

  json j = {
      {"name", fmt::format("soak-{}-{}", seed, index)},
      {"description",
       fmt::format("pdamp bench --soak: design {} of the soak with seed {} (bench/soak.h), at {:.17g} Hz",
                   index, seed, f)},
      {"structure", {{"mass", mass}, {"natural_frequency", fn}, {"damping_ratio", zeta}}},
      {"excitation", {{"amplitude", amplitude}, {"band", {0.8 * fn, 1.2 * fn}}}},
      {"container", container},
      {"particles", {{"count", n}, {"diameter", d}, {"density", rho}}},
      {"contact",
       {{"wall_restitution", e_wall},
        {"particle_restitution", e_part},
        {"wall_friction", mu_wall},
        {"particle_friction", mu_part},
        {"wall_stiffness", k_wall * r.log_uniform(1, 30)},
        {"particle_stiffness", k_pair * r.log_uniform(1, 30)}}},
      {"gravity", gravity},
      {"simulation",
       {{"periods", periods},
        {"transient_periods", 0},
        {"settle_periods", 0},
        {"seed", placement_seed},
        {"replicates", 1},
        {"integrator", rk4 ? "rk4" : "verlet"},
        {"start", orbit ? "orbit" : "rest"},
        {"rest_steps", rest_steps}}}};
  // The run's length within the budget, from the reader's own design and the resource estimate.
  // A design the reader refuses is left as drawn: run_case then records the refusal as its fault.
  try {
    const Design des = design_from_json(j, j["name"].get<std::string>());
    const RunEstimate est = estimate_run(des, {f}, 1);
    if (est.particle_steps > kParticleSteps) {
      periods *= kParticleSteps / est.particle_steps;
      j["simulation"]["periods"] = periods;
    }
  } catch (const DesignError&) {
  }

  stress::Case c;
  c.name = j["name"].get<std::string>();
  c.family = "soak";
  c.design = std::move(j);
  c.frequency = f;
  c.overlap = kOverlap;
  c.ledger = kLedger;
  return c;
}

std::vector<stress::Case> designs(std::uint64_t seed, int count) {
  std::vector<stress::Case> v;
  v.reserve(static_cast<size_t>(std::max(count, 0)));
  for (int i = 0; i < count; ++i) v.push_back(draw(seed, i));
  return v;
}

Summary summarise(const std::vector<stress::Case>& cases, const std::vector<stress::Outcome>& out,
                  double seconds) {
  Summary s;
  s.designs = static_cast<int>(cases.size());
  s.seconds = seconds;
  for (size_t i = 0; i < cases.size(); ++i) {
    const stress::Outcome& o = out[i];
    s.failures += !o.sound(cases[i]);
    const double ledger = o.r.energy.closing_error();
    // A NaN counts as the worst of all.
    if (!(ledger <= s.worst_ledger)) {
      s.worst_ledger = ledger;
      s.worst_ledger_at = static_cast<int>(i);
    }
    if (!(o.worst_overlap <= s.worst_overlap)) {
      s.worst_overlap = o.worst_overlap;
      s.worst_overlap_at = static_cast<int>(i);
    }
    const double particles = cases[i].design["particles"]["count"].get<double>() *
                             cases[i].design["container"]["units"].get<double>();
    s.particle_steps += std::max(particles, 1.0) * static_cast<double>(o.r.steps);
  }
  return s;
}

namespace {

std::string rerun(const stress::Case& c) {
  return fmt::format("pdamp simulate {}.json --frequency {:.17g}", c.name, c.frequency);
}

}  // namespace

std::string table(const std::vector<stress::Case>& cases, const std::vector<stress::Outcome>& out,
                  std::uint64_t seed, double seconds) {
  const Summary s = summarise(cases, out, seconds);
  int cyl = 0, rk4 = 0, orbit = 0, coarse = 0, zero_g = 0, multi = 0, most = 0;
  for (const stress::Case& c : cases) {
    const json& j = c.design;
    cyl += j["container"]["shape"] == "cylinder";
    multi += j["container"]["units"].get<int>() > 1;
    rk4 += j["simulation"]["integrator"] == "rk4";
    orbit += j["simulation"]["start"] == "orbit";
    coarse += j["simulation"]["rest_steps"].get<int>() > 1;
    zero_g += j["gravity"].get<double>() == 0;
    most = std::max(most, j["particles"]["count"].get<int>() * j["container"]["units"].get<int>());
  }
  auto at = [&](int i) { return i < 0 ? std::string() : fmt::format(" ({})", cases[i].name); };
  std::string t = fmt::format(
      "soak: {} random valid designs, seed {} (bench/soak.h): {} cylinders, {} of 2-3 cavities, {} RK4, {} "
      "with coarse resting steps, {} from the orbit, {} without gravity, up to {} particles\n",
      s.designs, seed, cyl, multi, rk4, coarse, orbit, zero_g, most);
  t += fmt::format("  designs run          {}\n", s.designs);
  t += fmt::format("  failures             {}\n", s.failures);
  t += fmt::format("  worst ledger error   {:.3g}{} (limit {:g})\n", s.worst_ledger, at(s.worst_ledger_at),
                   kLedger);
  t += fmt::format("  worst overlap        {:.3g} r{} (limit {:g} r)\n", s.worst_overlap,
                   at(s.worst_overlap_at), kOverlap);
  t += fmt::format("  particle-steps       {:.3g}\n", s.particle_steps);
  t += fmt::format("  wall time            {:.1f} s\n", s.seconds);
  for (size_t i = 0; i < cases.size(); ++i) {
    const std::string fault = out[i].fault(cases[i]);
    if (fault.empty()) continue;
    t += fmt::format("\nFAIL {}: {}\n  rerun: save the line below as {}.json, then {}\n  {}\n", cases[i].name,
                     fault, cases[i].name, rerun(cases[i]), cases[i].design.dump());
  }
  t += fmt::format(
      "\n{} of {} designs sound: no NaN or infinity, every particle inside its cavity (overlap under {:g} r, "
      "watched every step, every K-th with coarse steps of K), energy ledger closed within {:g}.\n",
      s.designs - s.failures, s.designs, kOverlap, kLedger);
  return t;
}

json to_json(const std::vector<stress::Case>& cases, const std::vector<stress::Outcome>& out,
             std::uint64_t seed, double seconds) {
  const Summary s = summarise(cases, out, seconds);
  auto finite_or_null = [](double x) { return std::isfinite(x) ? json(x) : json(nullptr); };
  json failures = json::array();
  for (size_t i = 0; i < cases.size(); ++i) {
    const std::string fault = out[i].fault(cases[i]);
    if (fault.empty()) continue;
    failures.push_back({{"design_index", i},
                        {"name", cases[i].name},
                        {"fault", fault},
                        {"frequency_hz", cases[i].frequency},
                        {"worst_overlap", finite_or_null(out[i].worst_overlap)},
                        {"ledger", finite_or_null(out[i].r.energy.closing_error())},
                        {"rerun", rerun(cases[i])},
                        {"design", cases[i].design}});
  }
  return {
      {"seed", seed},
      {"designs", s.designs},
      {"failures", s.failures},
      {"worst_ledger", finite_or_null(s.worst_ledger)},
      {"worst_ledger_design", s.worst_ledger_at < 0 ? json(nullptr) : json(cases[s.worst_ledger_at].name)},
      {"worst_overlap", finite_or_null(s.worst_overlap)},
      {"worst_overlap_design", s.worst_overlap_at < 0 ? json(nullptr) : json(cases[s.worst_overlap_at].name)},
      {"ledger_limit", kLedger},
      {"overlap_limit", kOverlap},
      {"particle_steps", s.particle_steps},
      {"wall_seconds", s.seconds},
      {"failed", failures}};
}

}  // namespace pdamp::soak
