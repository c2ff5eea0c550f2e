// Numerical-stability stress tests (issue 4): the corners of the design space a search or a
// user can reach. Every case runs a short simulation and checks, all through the run (a
// watcher every few steps, not only at the end):
//   - nothing non-finite (positions, velocities, the structure, every result);
//   - no particle outside its container: the overlap of any wall contact and of any pair,
//     over the radius, stays below the case's stated fraction (RunResult::max_overlap only
//     sees the last step, so the watcher computes it on the way);
//   - the energy ledger closes: RunResult::energy.closing_error() below the case's tolerance;
// and a step that cannot be kept stable is refused by compile_model with a DesignError that
// names simulation.time_step, before any work.
//
// The tolerances are stated per case with the reason; the base is the parametric baseline
// (designs/parametric-baseline.json: 16 steel spheres of 6.19 mm, k2 = 1.3e5, k3 = 1.0e5 N/m,
// e = 0.75, mu_s = 0.05), driven at fn = 11.4 Hz. Cheap: the whole file runs in well under two
// minutes in Release on one core; no timing is asserted.
#include <fmt/format.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <random>
#include <string>
#include <vector>

#include "sim/design.h"
#include "sim/forces.h"
#include "sim/model.h"
#include "sim/run.h"
#include "sim/state.h"

namespace pdamp {
namespace {

using nlohmann::json;

// The baseline as a stress scene: the design a patch (RFC 7386 merge patch) changes.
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

struct Case {
  std::string name;
  json patch;                 // on base_scene()
  double frequency = 11.4;    // [Hz]
  std::int64_t steps = 0;     // > 0: run this many steps (periods from the model); 0: the patch's periods
  double v0 = 0;              // > 0: random initial particle velocities of this r.m.s. per axis [m/s]
  double overlap = 0.05;      // largest overlap / radius allowed, any contact, any time
  double ledger = 1e-2;       // largest energy closing error allowed
  std::string why;            // where a tolerance is not the usual one, why
};

struct Outcome {
  RunResult r;
  double worst_overlap = 0;  // over the whole run
  std::int64_t checks = 0;
  std::string first_bad;     // the first non-finite or escaped particle seen
};

// A container contact's overlap / radius, and whether the particle is finite.
double wall_overlap(const Model& m, const State& s, int i) {
  const Vec3& q = s.p[i];
  const double r = m.radius[i], lx = q.x() - s.x;
  double d = std::max(r - q.z(), q.z() + r - m.dz);
  if (m.shape == ContainerShape::box) d = std::max({d, r - lx, lx + r - m.dx, r - q.y(), q.y() + r - m.dy});
  else d = std::max(d, std::hypot(lx - 0.5 * m.dx, q.y() - 0.5 * m.dy) + r - 0.5 * m.dx);
  return d / r;
}

Outcome run_case(const Case& c) {
  json j = base_scene();
  j.merge_patch(c.patch);
  const Design d = design_from_json(j, c.name);
  Model m = compile_model(d, c.frequency);
  if (c.steps > 0) {
    m.total_steps = c.steps;
    m.transient_steps = 0;
  }
  State s = initial_state(m, d.simulation.seed);
  if (c.v0 > 0) {
    std::mt19937_64 rng(7);
    std::normal_distribution<double> g(0.0, c.v0);
    for (Vec3& v : s.vel) v = Vec3(g(rng), g(rng), g(rng));
  }
  Outcome out;
  // Walls and finiteness every step (a contact lasts some 50 steps; sampling would miss its
  // deepest point); pairs, n^2 / 2 per look, every 10 steps, or 20 looks in all for big beds.
  const std::int64_t pair_every = m.n > 500 ? std::max<std::int64_t>(1, m.total_steps / 20) : 10;
  RunControl ctl;
  ctl.watchers.push_back({1, [&out, pair_every](const Model& mm, const State& st) {
                            ++out.checks;
                            if (!std::isfinite(st.x) || !std::isfinite(st.v)) {
                              if (out.first_bad.empty()) out.first_bad = fmt::format("structure non-finite at t = {}", st.t);
                              return;
                            }
                            for (int i = 0; i < mm.n; ++i) {
                              const bool finite = st.p[i].allFinite() && st.vel[i].allFinite() && st.spin[i].allFinite();
                              if (!finite && out.first_bad.empty())
                                out.first_bad = fmt::format("particle {} non-finite at t = {}", i, st.t);
                              out.worst_overlap = std::max(out.worst_overlap, wall_overlap(mm, st, i));
                            }
                            if (st.step % pair_every == 0) out.worst_overlap = std::max(out.worst_overlap, max_overlap_ratio(mm, st));
                          }});
  out.r = run_from(m, std::move(s), d.simulation.seed, ctl);
  out.worst_overlap = std::max(out.worst_overlap, out.r.max_overlap);
  return out;
}

void expect_sound(const Case& c) {
  SCOPED_TRACE(c.name + (c.why.empty() ? "" : " (" + c.why + ")"));
  Outcome o;
  try {
    o = run_case(c);
  } catch (const std::exception& e) {
    FAIL() << "threw: " << e.what();
  }
  EXPECT_TRUE(o.first_bad.empty()) << o.first_bad;
  EXPECT_GT(o.checks, 0);
  EXPECT_TRUE(std::isfinite(o.r.sigma_x) && std::isfinite(o.r.eme) && std::isfinite(o.r.energy.base_work));
  EXPECT_LT(o.worst_overlap, c.overlap) << "a particle overlapped a wall or another by " << o.worst_overlap
                                        << " of its radius";
  EXPECT_LT(o.r.energy.closing_error(), c.ledger)
      << "ledger: W = " << o.r.energy.base_work << ", structure " << o.r.energy.structure_damping << ", contacts "
      << o.r.energy.contact_damping << ", friction " << o.r.energy.friction << ", stored " << o.r.energy.stored_change;
  ::testing::Test::RecordProperty("worst_overlap", fmt::format("{:.3g}", o.worst_overlap));
  ::testing::Test::RecordProperty("closing_error", fmt::format("{:.3g}", o.r.energy.closing_error()));
  std::printf("[ stress   ] %-34s steps %8lld  worst overlap %.3g r (limit %.3g)  ledger %.2e (limit %.0e)\n",
              c.name.c_str(), static_cast<long long>(o.r.steps), o.worst_overlap, c.overlap,
              o.r.energy.closing_error(), c.ledger);
}

class Stress : public ::testing::TestWithParam<Case> {};
TEST_P(Stress, StaysFiniteContainedAndClosesTheLedger) { expect_sound(GetParam()); }

std::string case_name(const ::testing::TestParamInfo<Case>& i) {
  std::string s = i.param.name;
  for (char& ch : s)
    if (!std::isalnum(static_cast<unsigned char>(ch))) ch = '_';
  return s;
}

// Stiffness ratio omega2 / omega_n, omega2 = sqrt(k2 / m) of a particle-wall contact, from a
// soft 20 to a stiff 1e4; k3 = k2. 16 spheres on a 4 x 2 x 2 lattice that fills its box (filling
// 0.49, 2 % gaps) thrown about at 0.1 m/s, so that the 1e5 steps hold many contacts even at 1e4,
// where they cover only 0.07 period (the step is 1.4e6 per period there).
std::vector<Case> stiffness_cases() {
  std::vector<Case> v;
  const double m = 7800 * std::numbers::pi / 6 * std::pow(0.0061863582, 3);
  const double wn = 2 * std::numbers::pi * 11.4;
  for (double ratio : {20.0, 100.0, 1000.0, 10000.0}) {
    const double k = m * (ratio * wn) * (ratio * wn);
    Case c;
    c.name = fmt::format("stiffness_ratio_{:g}", ratio);
    const double site = 2.04 * 0.5 * 0.0061863582 * 1.0001;  // lattice spacing, a hair more
    c.patch = {{"contact", {{"wall_stiffness", k}, {"particle_stiffness", k}}},
               {"container", {{"length", 4 * site}, {"width", 2 * site}, {"height", 2 * site}}}};
    c.steps = 100000;
    c.v0 = 0.1;
    c.overlap = 0.1;
    c.why = "the softest contact itself overlaps about 3 % of r at 0.1 m/s: limit 0.1 r";
    v.push_back(c);
  }
  return v;
}
INSTANTIATE_TEST_SUITE_P(Stiffness, Stress, ::testing::ValuesIn(stiffness_cases()), case_name);

std::vector<Case> restitution_cases() {
  std::vector<Case> v;
  for (double e : {0.05, 0.3, 0.75, 0.99}) {
    Case c;
    c.name = fmt::format("restitution_{:g}", e);
    c.patch = {{"contact", {{"restitution", e}}}};
    v.push_back(c);
  }
  return v;
}
INSTANTIATE_TEST_SUITE_P(Restitution, Stress, ::testing::ValuesIn(restitution_cases()), case_name);

std::vector<Case> friction_cases() {
  std::vector<Case> v;
  for (double mu : {0.0, 0.05, 0.5, 1.0}) {
    Case c;
    c.name = fmt::format("friction_{:g}", mu);
    c.patch = {{"contact", {{"friction", mu}}}};
    v.push_back(c);
  }
  return v;
}
INSTANTIATE_TEST_SUITE_P(Friction, Stress, ::testing::ValuesIn(friction_cases()), case_name);

std::vector<Case> count_cases() {
  std::vector<Case> v;
  Case one;
  one.name = "particles_1";
  one.patch = {{"particles", {{"count", 1}}}};
  v.push_back(one);
  Case two_hundred;
  two_hundred.name = "particles_200";
  two_hundred.patch = {{"particles", {{"count", 200}}}, {"container", {{"length", 0.060}, {"width", 0.060}}}};
  two_hundred.steps = 40000;  // two periods
  two_hundred.v0 = 0.1;
  v.push_back(two_hundred);
  // 2000 spheres, filling 0.2 (random placement), thrown about at 0.3 m/s: 2000 steps.
  Case big;
  big.name = "particles_2000";
  big.patch = {{"particles", {{"count", 2000}}}, {"container", {{"length", 0.100}, {"width", 0.100}, {"height", 0.124}}}};
  big.steps = 2000;
  big.v0 = 0.3;
  big.why = "2000 steps only: 9 ms";
  v.push_back(big);
  return v;
}
INSTANTIATE_TEST_SUITE_P(Count, Stress, ::testing::ValuesIn(count_cases()), case_name);

std::vector<Case> geometry_cases() {
  std::vector<Case> v;
  const double dp = 0.0061863582;
  // A column barely wider than a sphere (1.03 d in x and y): 4 spheres stacked, rattling
  // against the x walls across a 0.19 mm gap, with friction on the side walls.
  Case column;
  column.name = "column_1.03d";
  column.patch = {{"particles", {{"count", 4}}},
                  {"container", {{"length", 1.03 * dp}, {"width", 1.03 * dp}, {"height", 0.050}}},
                  {"contact", {{"friction", 0.5}}}};
  v.push_back(column);
  Case slot;
  slot.name = "slot_1.03d";
  slot.patch = {{"container", {{"length", 1.03 * dp}}}, {"contact", {{"friction", 0.5}}}};
  v.push_back(slot);
  // A densely packed bed: 64 acrylic spheres of 6 mm on a 4 x 4 x 4 lattice in a 24.5 mm cube
  // (filling 0.48, the placement's lattice fallback), Figure 9's structure and contacts.
  Case dense;
  dense.name = "dense_bed_0.48";
  dense.patch = json::parse(R"({
    "structure":  { "mass": 0.29257789, "natural_frequency": 10.0, "damping_ratio": 0.0027 },
    "excitation": { "amplitude": 0.0005, "band": [8.0, 12.0] },
    "container":  { "length": 0.02450, "width": 0.02450, "height": 0.02450 },
    "particles":  { "count": 64, "diameter": 0.006, "density": 1190 },
    "contact":    { "restitution": 0.72925, "friction": 0.52 }
  })");
  dense.frequency = 10.0;
  dense.steps = 120000;  // two periods
  v.push_back(dense);
  Case zero_g;
  zero_g.name = "zero_gravity";
  zero_g.patch = {{"gravity", 0.0}};
  zero_g.v0 = 0.05;
  v.push_back(zero_g);
  return v;
}
INSTANTIATE_TEST_SUITE_P(Geometry, Stress, ::testing::ValuesIn(geometry_cases()), case_name);

// Excitation amplitudes from 1e-4 to 100 times the baseline's (sigma_x0 from 0.5 um to 0.48 m
// at the bare peak). From 30 times on the container swings by decimetres and hits the spheres at
// metres per second: the overlap limit is then the simulator's own refusal line, 0.5 r.
std::vector<Case> amplitude_cases() {
  std::vector<Case> v;
  for (double factor : {1e-4, 10.0, 30.0, 100.0}) {
    Case c;
    c.name = fmt::format("amplitude_x{:g}", factor);
    c.patch = {{"excitation", {{"amplitude", 5.3838533e-05 * factor}}}};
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
INSTANTIATE_TEST_SUITE_P(Amplitude, Stress, ::testing::ValuesIn(amplitude_cases()), case_name);

// A long run: 1e4 periods of one sphere without gravity (the bench's single-nograv scene) at a
// big step, 10 per contact (about 810 per period). The ledger is summed over the whole run.
TEST(StressLong, TenThousandPeriodsOfOneSphere) {
  Case c;
  c.name = "long_1e4_periods";
  c.patch = json::parse(R"({
    "excitation": { "amplitude": 5.3838533e-04 },
    "container":  { "length": 0.017589 },
    "particles":  { "count": 1, "diameter": 0.015588646 },
    "gravity": 0,
    "simulation": { "periods": 10000, "steps_per_contact": 10 }
  })");
  c.ledger = 1e-2;
  expect_sound(c);
}

// ---------------------------------------------------------------------------------------------
// Steps that cannot be kept stable are refused up front, with a message naming the field.

Design with(const json& patch) {
  json j = base_scene();
  j.merge_patch(patch);
  return design_from_json(j, "<stress>");
}

void expect_refused(const json& patch, const std::string& why) {
  SCOPED_TRACE(why);
  const Design d = with(patch);
  try {
    compile_model(d, 11.4);
    ADD_FAILURE() << "compile_model accepted a step it cannot keep stable";
  } catch (const DesignError& e) {
    const std::string w = e.what();
    EXPECT_NE(w.find("simulation.time_step"), std::string::npos) << w;
    EXPECT_NE(w.find("cannot be kept stable"), std::string::npos) << w;
  }
}

TEST(StressStep, TooLargeAStepIsRefusedUpFront) {
  // The baseline's stiffest contact (particle-particle, omega = 1.44e4 rad/s) needs dt <= 6.95e-5 s.
  expect_refused({{"simulation", {{"time_step", 1e-3}}}}, "1 ms at the baseline");
  expect_refused({{"simulation", {{"time_step", 1e-4}, {"integrator", "rk4"}}}}, "0.1 ms with RK4");
  // A stiff contact (omega2 / omega_n = 1e4) with a step that suits the baseline.
  const double m = 7800 * std::numbers::pi / 6 * std::pow(0.0061863582, 3);
  const double k = m * std::pow(1e4 * 2 * std::numbers::pi * 11.4, 2);
  expect_refused({{"contact", {{"wall_stiffness", k}, {"particle_stiffness", k}}}, {"simulation", {{"time_step", 4.4e-6}}}},
                 "the baseline's step with contacts 1e4 times the structure's frequency");
}

// Found by fuzz_simulate: soft contacts under an absurd amplitude (5 m at 40 Hz, k = 2000 N/m)
// let the walls pass through the particles, and the run failed after the fact. compile_model
// now refuses it up front; the baseline at 100 times its amplitude (impacts at metres per
// second, the Amplitude stress cases above) stays accepted, so the line is not drawn too close.
TEST(StressStep, ContactsThatCannotHoldTheParticlesAreRefusedUpFront) {
  const Design soft = with({{"excitation", {{"amplitude", 5.0}}},
                            {"contact", {{"wall_stiffness", 2000.0}, {"particle_stiffness", 2000.0}}}});
  try {
    compile_model(soft, 11.4);
    ADD_FAILURE() << "accepted walls that the particles pass through";
  } catch (const DesignError& e) {
    EXPECT_EQ(e.path(), "excitation.amplitude") << e.what();
    EXPECT_NE(std::string(e.what()).find("cannot hold the particles"), std::string::npos) << e.what();
  }
  EXPECT_NO_THROW(compile_model(with({{"excitation", {{"amplitude", 5.3838533e-05 * 100}}}}), 11.4));
}

TEST(StressStep, FewerThanPiStepsPerContactIsRefusedByTheReader) {
  json j = base_scene();
  j.merge_patch({{"simulation", {{"steps_per_contact", 2}}}});
  EXPECT_THROW(design_from_json(j, "<stress>"), DesignError);
}

// The largest step compile_model accepts (omega dt just below 1, about 3.2 steps per contact)
// must stay stable in both integrators, even with the most damped contacts (e = 0.05, whose
// dashpot lowers the explicit limit) and friction: it may be inaccurate, never explosive. The
// overlap limit is the simulator's refusal line; the ledger is not checked (at 3 steps per
// contact it measures the step's inaccuracy, not a fault).
class StressEdge : public ::testing::TestWithParam<std::tuple<const char*, double>> {};
TEST_P(StressEdge, TheLargestAcceptedStepStaysStable) {
  const auto [integ, e] = GetParam();
  const Design d0 = with({{"contact", {{"restitution", e}}}, {"simulation", {{"integrator", integ}}}});
  const Model m0 = compile_model(d0, 11.4);
  const double w_max = std::numbers::pi / m0.contact_duration;
  Case c;
  c.name = fmt::format("edge_{}_e{:g}", integ, e);
  c.patch = {{"contact", {{"restitution", e}, {"friction", 0.5}}},
             {"simulation", {{"integrator", integ}, {"time_step", 0.99 / w_max}}}};
  c.v0 = 0.1;
  c.overlap = 0.5;
  c.ledger = std::numeric_limits<double>::infinity();
  c.why = "omega dt = 0.99";
  expect_sound(c);
}
INSTANTIATE_TEST_SUITE_P(Edge, StressEdge,
                         ::testing::Combine(::testing::Values("verlet", "rk4"), ::testing::Values(0.05, 0.75)),
                         [](const auto& i) {
                           return fmt::format("{}_e{}", std::get<0>(i.param),
                                              static_cast<int>(std::lround(100 * std::get<1>(i.param))));
                         });

}  // namespace
}  // namespace pdamp
