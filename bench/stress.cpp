#include "bench/stress.h"

#include <fmt/format.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <exception>
#include <limits>
#include <numbers>
#include <random>

#include "sim/design.h"
#include "sim/forces.h"
#include "sim/model.h"
#include "sim/parallel.h"
#include "sim/state.h"

namespace pdamp::stress {

using nlohmann::json;

namespace {

constexpr double kDiameter = 0.0061863582;    // the baseline's spheres [m]
constexpr double kAmplitude = 5.3838533e-05;  // the baseline's base amplitude [m]

// A container contact's overlap / radius.
double wall_overlap(const Model& m, const State& s, int i) {
  const Vec3& q = s.p[i];
  const double r = m.radius[i], lx = q.x() - s.x;
  double d = std::max(r - q.z(), q.z() + r - m.dz);
  if (m.shape == ContainerShape::box)
    d = std::max({d, r - lx, lx + r - m.dx, r - q.y(), q.y() + r - m.dy});
  else
    d = std::max(d, std::hypot(lx - 0.5 * m.dx, q.y() - 0.5 * m.dy) + r - 0.5 * m.dx);
  return d / r;
}

std::string g(double x) {
  return fmt::format("{:g}", x);
}

}  // namespace

json base_scene() {
  return json::parse(R"({
    "name": "stress",
    "structure":  { "mass": 0.573, "natural_frequency": 11.4, "damping_ratio": 0.004 },
    "excitation": { "amplitude": 5.3838533e-05, "band": [9.12, 13.68] },
    "container":  { "length": 0.040, "width": 0.0476, "height": 0.100 },
    "particles":  { "count": 16, "diameter": 0.0061863582, "density": 7800 },
    "contact":    { "restitution": 0.75, "friction": 0.05, "wall_stiffness": 1.3e5, "particle_stiffness": 1.0e5 },
    "gravity": 9.81,
    "simulation": { "periods": 10, "transient_periods": 0, "seed": 1, "replicates": 1 }
  })");
}

std::string Outcome::fault(const Case& c) const {
  if (!error.empty()) return "threw: " + error;
  if (!first_bad.empty()) return first_bad;
  if (checks == 0) return "never watched";
  if (!(std::isfinite(r.sigma_x) && std::isfinite(r.eme) && std::isfinite(r.energy.base_work)))
    return "a result is not finite";
  if (!(worst_overlap < c.overlap))
    return fmt::format("overlap {:.3g} r over the limit {:.3g} r", worst_overlap, c.overlap);
  if (!(r.energy.closing_error() < c.ledger))
    return fmt::format("ledger {:.3g} over the limit {:.3g}", r.energy.closing_error(), c.ledger);
  return "";
}

bool Outcome::sound(const Case& c) const {
  return fault(c).empty();
}

Outcome run_case(const Case& c, const std::atomic<bool>* stop) {
  Outcome out;
  const auto t0 = std::chrono::steady_clock::now();
  try {
    json j = c.design;
    if (j.is_null()) {
      j = base_scene();
      j.merge_patch(c.patch);
    }
    const Design d = design_from_json(j, c.name);
    Model m = compile_model(d, c.frequency);
    if (c.steps > 0) {
      m.total_steps = c.steps;
      m.transient_steps = 0;
    }
    State s = initial_state(m, d.simulation.seed);
    if (c.v0 > 0) {
      std::mt19937_64 rng(7);
      std::normal_distribution<double> gauss(0.0, c.v0);
      for (Vec3& v : s.vel) v = Vec3(gauss(rng), gauss(rng), gauss(rng));
    }
    // Walls and finiteness every step (a contact lasts some 50 steps; sampling would miss its
    // deepest point); pairs, n^2 / 2 per look, every 10 steps, or 20 looks in all for big beds.
    // With coarse steps (simulation.rest_steps) every K-th step, where a coarse step may end: a
    // watcher at every step would leave it no room. An impact is stepped at the base step there
    // too, and a look every K of its 50 steps misses its deepest point by under 1 - cos(pi K / 50).
    const std::int64_t every = m.rest_steps;
    const std::int64_t pair_every = m.n > 500 ? std::max<std::int64_t>(1, m.total_steps / 20) : 10 * every;
    RunControl ctl;
    ctl.stop = stop;
    ctl.watchers.push_back({every, [&out, pair_every](const Model& mm, const State& st) {
                              ++out.checks;
                              if (!std::isfinite(st.x) || !std::isfinite(st.v)) {
                                if (out.first_bad.empty())
                                  out.first_bad = fmt::format("structure non-finite at t = {}", st.t);
                                return;
                              }
                              for (int i = 0; i < mm.n; ++i) {
                                const bool finite =
                                    st.p[i].allFinite() && st.vel[i].allFinite() && st.spin[i].allFinite();
                                if (!finite && out.first_bad.empty())
                                  out.first_bad = fmt::format("particle {} non-finite at t = {}", i, st.t);
                                out.worst_overlap = std::max(out.worst_overlap, wall_overlap(mm, st, i));
                              }
                              if (st.step % pair_every == 0)
                                out.worst_overlap = std::max(out.worst_overlap, max_overlap_ratio(mm, st));
                            }});
    out.r = run_from(m, std::move(s), d.simulation.seed, ctl);
    out.worst_overlap = std::max(out.worst_overlap, out.r.max_overlap);
  } catch (const std::exception& e) {
    out.error = e.what();
  }
  out.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return out;
}

// ---------------------------------------------------------------------------------------------
// Families.

std::vector<Case> stiffness(const std::vector<double>& ratios, const std::vector<double>& restitutions,
                            std::int64_t steps) {
  // 16 spheres on a 4 x 2 x 2 lattice that fills its box (filling 0.49, 2 % gaps) thrown about
  // at 0.1 m/s, so that the steps hold many contacts even at 1e4, where 1e5 steps cover only
  // 0.07 period (the step is 1.4e6 per period there).
  std::vector<Case> v;
  const double m = 7800 * std::numbers::pi / 6 * std::pow(kDiameter, 3);
  const double wn = 2 * std::numbers::pi * 11.4;
  const double site = 2.04 * 0.5 * kDiameter * 1.0001;  // lattice spacing, a hair more
  for (double e : restitutions)
    for (double ratio : ratios) {
      const double k = m * (ratio * wn) * (ratio * wn);
      Case c;
      c.family = "stiffness";
      c.name = fmt::format("stiffness_ratio_{}_e{}", g(ratio), g(e));
      c.patch = {{"contact", {{"wall_stiffness", k}, {"particle_stiffness", k}, {"restitution", e}}},
                 {"container", {{"length", 4 * site}, {"width", 2 * site}, {"height", 2 * site}}}};
      c.steps = steps;
      c.v0 = 0.1;
      c.overlap = 0.1;
      c.why = "the softest contact itself overlaps about 3 % of r at 0.1 m/s: limit 0.1 r";
      v.push_back(c);
    }
  return v;
}

std::vector<Case> restitution_friction(const std::vector<double>& restitutions,
                                       const std::vector<double>& frictions, double periods) {
  std::vector<Case> v;
  for (double e : restitutions)
    for (double mu : frictions) {
      Case c;
      c.family = "restitution-friction";
      c.name = fmt::format("e{}_mu{}", g(e), g(mu));
      c.patch = {{"contact", {{"restitution", e}, {"friction", mu}}}, {"simulation", {{"periods", periods}}}};
      if (e >= 0.9 && mu == 0) {
        // Measured (pdamp simulate --dump, e = 0.99, 40 periods at 11.4 Hz): the spheres reach
        // 2.1 m/s while the container moves at 0.06 m/s, and v / omega2 is 0.058 r.
        c.overlap = 0.1;
        c.why = "a nearly elastic, frictionless bed heats up: spheres at 2 m/s overlap about 0.06 r";
      }
      v.push_back(c);
    }
  return v;
}

std::vector<Case> counts(const std::vector<int>& n, double step_scale) {
  std::vector<Case> v;
  for (int count : n) {
    Case c;
    c.family = "count";
    c.name = fmt::format("particles_{}", count);
    if (count <= 16) {
      // The baseline's box; the patch's periods.
      c.patch = {{"particles", {{"count", count}}}, {"simulation", {{"periods", 10 * step_scale}}}};
    } else if (count <= 200) {
      c.patch = {{"particles", {{"count", count}}}, {"container", {{"length", 0.060}, {"width", 0.060}}}};
      c.steps = static_cast<std::int64_t>(40000 * step_scale);  // two periods at step_scale 1
      c.v0 = 0.1;
    } else {
      // Filling 0.2 at 2000 (random placement), thrown about at 0.3 m/s.
      c.patch = {{"particles", {{"count", count}}},
                 {"container", {{"length", 0.100}, {"width", 0.100}, {"height", 0.124}}}};
      c.steps = static_cast<std::int64_t>(2000 * step_scale);
      c.v0 = 0.3;
      if (step_scale <= 1) c.why = "2000 steps only";
    }
    v.push_back(c);
  }
  return v;
}

// A densely packed bed: 64 acrylic spheres of 6 mm on a 4 x 4 x 4 lattice in a 24.5 mm cube
// (filling 0.48, the placement's lattice fallback), Figure 9's structure and contacts.
Case dense_bed(double step_scale) {
  Case dense;
  dense.family = "geometry";
  dense.name = "dense_bed_0.48";
  dense.patch = json::parse(R"({
    "structure":  { "mass": 0.29257789, "natural_frequency": 10.0, "damping_ratio": 0.0027 },
    "excitation": { "amplitude": 0.0005, "band": [8.0, 12.0] },
    "container":  { "length": 0.02450, "width": 0.02450, "height": 0.02450 },
    "particles":  { "count": 64, "diameter": 0.006, "density": 1190 },
    "contact":    { "restitution": 0.72925, "friction": 0.52 }
  })");
  dense.frequency = 10.0;
  dense.steps = static_cast<std::int64_t>(120000 * step_scale);  // two periods at step_scale 1
  return dense;
}

std::vector<Case> geometry(double step_scale) {
  std::vector<Case> v;
  const json periods = {{"periods", 10 * step_scale}};
  // A column barely wider than a sphere (1.03 d in x and y): 4 spheres stacked, rattling
  // against the x walls across a 0.19 mm gap, with friction on the side walls.
  Case column;
  column.family = "geometry";
  column.name = "column_1.03d";
  column.patch = {
      {"particles", {{"count", 4}}},
      {"container", {{"length", 1.03 * kDiameter}, {"width", 1.03 * kDiameter}, {"height", 0.050}}},
      {"contact", {{"friction", 0.5}}},
      {"simulation", periods}};
  v.push_back(column);
  Case slot;
  slot.family = "geometry";
  slot.name = "slot_1.03d";
  slot.patch = {{"container", {{"length", 1.03 * kDiameter}}},
                {"contact", {{"friction", 0.5}}},
                {"simulation", periods}};
  v.push_back(slot);
  v.push_back(dense_bed(step_scale));
  Case zero_g;
  zero_g.family = "geometry";
  zero_g.name = "zero_gravity";
  zero_g.patch = {{"gravity", 0.0}, {"simulation", periods}};
  zero_g.v0 = 0.05;
  v.push_back(zero_g);
  return v;
}

// Amplitudes from 1e-4 to 100 times the baseline's (sigma_x0 from 0.5 um to 0.48 m at the bare
// peak). From 30 times on the container swings by decimetres and hits the spheres at metres per
// second: the overlap limit is then the simulator's own refusal line, 0.5 r.
std::vector<Case> amplitude(const std::vector<double>& factors, const std::vector<double>& restitutions) {
  std::vector<Case> v;
  for (double e : restitutions)
    for (double factor : factors) {
      Case c;
      c.family = "amplitude";
      c.name = fmt::format("amplitude_x{}_e{}", g(factor), g(e));
      c.patch = {{"excitation", {{"amplitude", kAmplitude * factor}}}, {"contact", {{"restitution", e}}}};
      if (factor >= 30) {
        c.overlap = 0.5;
        c.why = "impacts at metres per second: the simulator's own limit 0.5 r";
      } else if (factor > 1) {
        c.overlap = 0.2;
        c.why = "impacts near 1 m/s overlap about 0.1 r at k2 = 1.3e5 N/m";
      }
      v.push_back(c);
    }
  return v;
}

// Resting contacts at reduced resolution (simulation.rest_steps), up to its bound (omega K dt <= 1
// for the stiffest contact: 15 at 50 steps per contact): the baseline, a nearly elastic bed
// with friction 1, and the dense bed, which rests the most.
std::vector<Case> rest(const std::vector<int>& ks, double step_scale) {
  std::vector<Case> v;
  for (int k : ks) {
    Case base;
    base.family = "rest";
    base.name = fmt::format("rest_steps_{}", k);
    base.patch = {{"simulation", {{"periods", 10 * step_scale}, {"rest_steps", k}}}};
    v.push_back(base);
    Case lively = base;
    lively.name = fmt::format("rest_steps_{}_e0.99_mu1", k);
    lively.patch["contact"] = {{"restitution", 0.99}, {"friction", 1.0}};
    v.push_back(lively);
    Case dense = dense_bed(step_scale);
    dense.family = "rest";
    dense.name = fmt::format("rest_steps_{}_dense_bed", k);
    dense.patch["simulation"] = {{"rest_steps", k}};
    v.push_back(dense);
  }
  return v;
}

Case long_run(double periods, double steps_per_contact) {
  // The bench's single-nograv scene: one sphere carrying the baseline's mass ratio, no gravity,
  // 10 times the baseline's amplitude. The ledger is summed over the whole run.
  Case c;
  c.family = "long";
  c.name = fmt::format("long_{}_periods_{}_per_contact", g(periods), g(steps_per_contact));
  c.patch = {{"excitation", {{"amplitude", 10 * kAmplitude}}},
             {"container", {{"length", 0.017589}}},
             {"particles", {{"count", 1}, {"diameter", 0.015588646}}},
             {"gravity", 0.0},
             {"simulation", {{"periods", periods}, {"steps_per_contact", steps_per_contact}}}};
  return c;
}

std::vector<Case> suite() {
  std::vector<Case> v;
  auto add = [&v](std::vector<Case> more) { v.insert(v.end(), more.begin(), more.end()); };
  add(stiffness({20, 100, 1000, 10000}, {0.75}, 100000));
  add(restitution_friction({0.05, 0.3, 0.75, 0.99}, {0.05}, 10));
  add(restitution_friction({0.75}, {0, 0.5, 1}, 10));
  add(counts({1, 200, 2000}, 1));
  add(geometry(1));
  add(amplitude({1e-4, 10, 30, 100}, {0.75}));
  add(rest({15}, 1));
  v.push_back(long_run(1e4, 10));
  return v;
}

std::vector<Case> sweep() {
  std::vector<Case> v;
  auto add = [&v](std::vector<Case> more) { v.insert(v.end(), more.begin(), more.end()); };
  add(stiffness({20, 50, 100, 300, 1000, 3000, 10000}, {0.05, 0.75, 0.99}, 200000));
  add(restitution_friction({0.05, 0.1, 0.3, 0.5, 0.75, 0.9, 0.99}, {0, 0.05, 0.5, 1}, 40));
  add(counts({1, 2, 4, 16, 128, 200, 500, 1000, 2000}, 10));
  add(geometry(5));
  add(amplitude({1e-4, 1e-2, 1, 3, 10, 30, 100}, {0.05, 0.75, 0.99}));
  add(rest({2, 4, 8, 15}, 5));
  for (double spc : {10.0, 50.0}) v.push_back(long_run(1e4, spc));
  // The baseline itself for 1000 periods at its default step.
  Case base;
  base.family = "long";
  base.name = "long_baseline_1000_periods";
  base.patch = {{"simulation", {{"periods", 1000}}}};
  v.push_back(base);
  return v;
}

// ---------------------------------------------------------------------------------------------
// Running and reporting.

std::vector<Outcome> run_all(const std::vector<Case>& cases, int threads, const std::atomic<bool>* stop) {
  std::vector<Outcome> out(cases.size());
  // run_case records its own failures; a stop leaves the cases not yet begun without a run.
  if (const std::exception_ptr e = parallel_for(
          cases.size(), threads, [&](std::size_t i) { out[i] = run_case(cases[i], stop); }, stop))
    std::rethrow_exception(e);
  return out;
}

std::string table(const std::vector<Case>& cases, const std::vector<Outcome>& out) {
  std::string s = fmt::format("{:<36} {:>10} {:>8} {:>9} {:>7} {:>9} {:>7}  {}\n", "case", "steps",
                              "wall [s]", "overlap/r", "limit", "ledger", "limit", "verdict");
  int bad = 0;
  for (size_t i = 0; i < cases.size(); ++i) {
    const Case& c = cases[i];
    const Outcome& o = out[i];
    const std::string fault = o.fault(c);
    bad += !fault.empty();
    s += fmt::format("{:<36} {:>10} {:>8.2f} {:>9.3g} {:>7.3g} {:>9.2e} {:>7.0e}  {}\n", c.name, o.r.steps,
                     o.seconds, o.worst_overlap, c.overlap, o.r.energy.closing_error(), c.ledger,
                     fault.empty() ? "sound" : "FAIL: " + fault);
  }
  s += fmt::format(
      "\n{} of {} cases sound: no NaN or infinity, every particle inside its container (overlap under "
      "the case's limit, watched every step, every K-th with coarse steps of K), energy ledger closed within "
      "the case's limit.\n",
      cases.size() - bad, cases.size());
  return s;
}

std::string to_csv(const std::vector<Case>& cases, const std::vector<Outcome>& out) {
  std::string s =
      "case,family,steps,wall_seconds,worst_overlap,overlap_limit,ledger,ledger_limit,sound,fault\n";
  for (size_t i = 0; i < cases.size(); ++i) {
    const std::string fault = out[i].fault(cases[i]);
    std::string quoted = fault;
    std::replace(quoted.begin(), quoted.end(), '"', '\'');
    s += fmt::format("{},{},{},{:.4g},{:.6g},{:g},{:.6g},{:g},{},\"{}\"\n", cases[i].name, cases[i].family,
                     out[i].r.steps, out[i].seconds, out[i].worst_overlap, cases[i].overlap,
                     out[i].r.energy.closing_error(), cases[i].ledger, fault.empty() ? 1 : 0, quoted);
  }
  return s;
}

json to_json(const std::vector<Case>& cases, const std::vector<Outcome>& out) {
  json rows = json::array();
  int sound = 0;
  auto finite_or_null = [](double x) { return std::isfinite(x) ? json(x) : json(nullptr); };
  for (size_t i = 0; i < cases.size(); ++i) {
    const std::string fault = out[i].fault(cases[i]);
    sound += fault.empty();
    rows.push_back({{"case", cases[i].name},
                    {"family", cases[i].family},
                    {"patch", cases[i].patch},
                    {"frequency_hz", cases[i].frequency},
                    {"steps", out[i].r.steps},
                    {"wall_seconds", out[i].seconds},
                    {"worst_overlap", finite_or_null(out[i].worst_overlap)},
                    {"overlap_limit", cases[i].overlap},
                    {"ledger", finite_or_null(out[i].r.energy.closing_error())},
                    {"ledger_limit", finite_or_null(cases[i].ledger)},
                    {"sound", fault.empty()},
                    {"fault", fault},
                    {"why", cases[i].why}});
  }
  return {{"cases", rows}, {"sound", sound}, {"total", cases.size()}};
}

}  // namespace pdamp::stress
