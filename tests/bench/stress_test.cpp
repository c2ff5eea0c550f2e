// Numerical-stability stress tests: the cases of bench/stress.h's suite() (the
// corners of the design space a search or a user can reach), each watched all through the run
// (a watcher every step, not only at the end; every K-th with coarse steps of K):
//   - nothing non-finite (positions, velocities, the structure, every result);
//   - no particle outside its container: the overlap of any wall contact and of any pair,
//     over the radius, stays below the case's stated fraction;
//   - the energy ledger closes: RunResult::energy.closing_error() below the case's tolerance;
// and a step that cannot be kept stable is refused by compile_model with a DesignError that
// names simulation.time_step, before any work. `pdamp bench --stress` runs the same families
// over wider grids and longer runs (stress::sweep()).
//
// The tolerances are stated per case with the reason (bench/stress.cpp). Cheap: the whole
// file runs in well under two minutes in Release on one core; no timing is asserted.
#include "bench/stress.h"

#include <fmt/format.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <string>
#include <vector>

#include "sim/design.h"
#include "sim/model.h"
#include "tests/cli_run.h"

namespace pdamp {
namespace {

using nlohmann::json;
using stress::Case;

void expect_sound(const Case& c) {
  SCOPED_TRACE(c.name + (c.why.empty() ? "" : " (" + c.why + ")"));
  const stress::Outcome o = stress::run_case(c);
  ASSERT_TRUE(o.error.empty()) << "threw: " << o.error;
  EXPECT_TRUE(o.first_bad.empty()) << o.first_bad;
  EXPECT_GT(o.checks, 0);
  EXPECT_TRUE(std::isfinite(o.r.sigma_x) && std::isfinite(o.r.eme) && std::isfinite(o.r.energy.base_work));
  EXPECT_LT(o.worst_overlap, c.overlap)
      << "a particle overlapped a wall or another by " << o.worst_overlap << " of its radius";
  EXPECT_LT(o.r.energy.closing_error(), c.ledger)
      << "ledger: W = " << o.r.energy.base_work << ", structure " << o.r.energy.structure_damping
      << ", contacts " << o.r.energy.contact_damping << ", friction " << o.r.energy.friction << ", stored "
      << o.r.energy.stored_change;
  EXPECT_EQ(o.sound(c), o.fault(c).empty());
  // A coarse-step case that never took one would test nothing of them.
  if (c.family == "rest") {
    EXPECT_GT(o.r.coarse_steps, o.r.steps / 10) << "coarse steps " << o.r.coarse_steps;
  }
  ::testing::Test::RecordProperty("worst_overlap", fmt::format("{:.3g}", o.worst_overlap));
  ::testing::Test::RecordProperty("closing_error", fmt::format("{:.3g}", o.r.energy.closing_error()));
  std::printf(
      "[ stress   ] %-34s steps %8lld  worst overlap %.3g r (limit %.3g)  ledger %.2e (limit %.0e)%s\n",
      c.name.c_str(), static_cast<long long>(o.r.steps), o.worst_overlap, c.overlap,
      o.r.energy.closing_error(), c.ledger,
      o.r.coarse_steps > 0 ? fmt::format("  coarse {:.0f} %", 100.0 * o.r.coarse_steps / o.r.steps).c_str()
                           : "");
}

class Stress : public ::testing::TestWithParam<Case> {};
TEST_P(Stress, StaysFiniteContainedAndClosesTheLedger) {
  expect_sound(GetParam());
}

std::string case_name(const ::testing::TestParamInfo<Case>& i) {
  std::string s = i.param.name;
  for (char& ch : s)
    if (!std::isalnum(static_cast<unsigned char>(ch))) ch = '_';
  return s;
}

// Stiffness ratios 20 to 1e4, restitution 0.05 to 0.99, friction 0 to 1, 1 to 2000 particles,
// a column and a slot 1.03 d wide, a dense bed, zero gravity, amplitudes 1e-4 to 100 times the
// baseline's, 1e4 periods of one sphere.
INSTANTIATE_TEST_SUITE_P(Suite, Stress, ::testing::ValuesIn(stress::suite()), case_name);

// The suite spans the corners listed above, so that a shrunken suite() fails here.
TEST(StressSuite, SpansTheIssuesCorners) {
  const std::vector<Case> v = stress::suite();
  auto has = [&](const std::string& name) {
    for (const Case& c : v)
      if (c.name == name) return true;
    return false;
  };
  for (const char* n : {"stiffness_ratio_20_e0.75", "stiffness_ratio_10000_e0.75", "e0.05_mu0.05",
                        "e0.99_mu0.05", "e0.75_mu0", "e0.75_mu1", "particles_1", "particles_2000",
                        "column_1.03d", "dense_bed_0.48", "zero_gravity", "amplitude_x100_e0.75",
                        "long_10000_periods_10_per_contact", "rest_steps_15_dense_bed"})
    EXPECT_TRUE(has(n)) << n;
  // The sweep is a superset of every family, on wider grids.
  EXPECT_GT(stress::sweep().size(), 2 * v.size());
}

// `pdamp bench --stress --quick` runs the suite's cases through the CLI: every one sound, the
// JSON and the CSV one row per case; the sweep refuses what does not belong with it.
TEST(StressCli, QuickSweepReportsEveryCaseSound) {
  testing::ScratchDir dir("stress_cli");
  const auto csv = dir.path() / "stress.csv";
  const auto r =
      testing::run_cli(fmt::format("bench --stress --quick --threads 2 --json --csv {}", csv.string()));
  ASSERT_EQ(r.code, 0) << r.err;
  const json j = json::parse(r.out);
  const size_t n = stress::suite().size();
  EXPECT_EQ(j.at("total").get<size_t>(), n);
  EXPECT_EQ(j.at("sound").get<size_t>(), n);
  ASSERT_EQ(j.at("cases").size(), n);
  EXPECT_EQ(j["cases"][0].at("case"), stress::suite()[0].name);
  const std::string text = testing::slurp_file(csv);
  EXPECT_EQ(static_cast<size_t>(std::count(text.begin(), text.end(), '\n')), n + 1);
  const auto bad = testing::run_cli("bench --stress --scene baseline-16");
  EXPECT_EQ(bad.code, 2);
  EXPECT_NE(bad.err.find("--stress"), std::string::npos) << bad.err;
}

json base_scene() {
  return stress::base_scene();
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
  expect_refused({{"contact", {{"wall_stiffness", k}, {"particle_stiffness", k}}},
                  {"simulation", {{"time_step", 4.4e-6}}}},
                 "the baseline's step with contacts 1e4 times the structure's frequency");
}

// Soft contacts under an absurd amplitude (5 m at 40 Hz, k = 2000 N/m; a fuzz_simulate input)
// would let the walls pass through the particles and the run fail after the fact, so
// compile_model refuses them up front; the baseline at 100 times its amplitude (impacts at metres per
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
                         ::testing::Combine(::testing::Values("verlet", "rk4"),
                                            ::testing::Values(0.05, 0.75)),
                         [](const auto& i) {
                           return fmt::format("{}_e{}", std::get<0>(i.param),
                                              static_cast<int>(std::lround(100 * std::get<1>(i.param))));
                         });

}  // namespace
}  // namespace pdamp
