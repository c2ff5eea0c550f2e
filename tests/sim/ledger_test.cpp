// The energy ledger (RunResult::energy): the work of the base must equal what the structure's
// damper, the contact dashpots and friction dissipated plus the change of stored energy, on a
// driven run with several particles, impacts on every wall, particle collisions and friction.
#include <fmt/format.h>
#include <gtest/gtest.h>

#include <cmath>
#include <complex>
#include <numbers>

#include "sim/run.h"
#include "tests/physics_scene.h"

namespace pdamp {
namespace {

using nlohmann::json;
constexpr double pi = std::numbers::pi;

// The paper's structure and cavity with six 6 mm steel spheres, friction 0.3 on walls and
// between particles, driven at fn with an amplitude that gives 12 mm of steady motion against
// 34 mm of clearance, for 5 periods. The structure starts in the bare steady state (not at
// rest) so that the particles, dropped from random heights, meet moving walls at once.
Design scene(double steps_per_contact, const char* integrator) {
  json j = json::parse(R"({
    "structure":  { "mass": 0.573, "natural_frequency": 11.4, "damping_ratio": 0.02 },
    "excitation": { "amplitude": 5.0e-4 },
    "container":  { "length": 0.04, "width": 0.064, "height": 0.1 },
    "particles":  { "count": 6, "diameter": 0.006, "density": 7800 },
    "contact":    { "restitution": 0.75, "friction": 0.3,
                    "wall_stiffness": 1.3e5, "particle_stiffness": 1.0e5 },
    "simulation": { "periods": 5, "transient_periods": 0, "seed": 3 }
  })");
  j["simulation"]["steps_per_contact"] = steps_per_contact;
  j["simulation"]["integrator"] = integrator;
  return design_from_json(j, "<ledger scene>");
}

RunResult driven_run(const Design& d) {
  const double f = d.structure.natural_frequency, w = 2 * pi * f;
  const Model m = compile_model(d, f);
  State s = initial_state(m, d.simulation.seed);
  // Bare steady state x = a |H| sin(w t + arg H) at t = 0.
  const double q = 2 * d.structure.damping_ratio;  // r = 1
  const std::complex<double> H = std::complex<double>(1, q) / std::complex<double>(0, q);
  const double X = d.excitation.amplitude * std::abs(H), phi = std::arg(H);
  s.x = X * std::sin(phi);
  s.v = X * w * std::cos(phi);
  for (Vec3& p : s.p) p.x() += s.x;  // positions are absolute in x: keep them in the cavity
  return run_from(m, s, d.simulation.seed);
}

// The ledger closes only as well as the step integrates the motion. Verlet's energy error in a
// contact is second order, of order (omega dt)^2 = 4e-3 of the energy a contact exchanges at 50
// steps per contact, and the dissipated energy is sampled once per step at the predicted
// velocities (integrate.cpp), also to second order. Contacts dissipate about 0.1 of the base
// work here, so we ask for 1e-3 of the work (measured: 1.0e-4) and for the residual to fall by
// 8x or more at 4x the resolution, as a second-order scheme's should (16x; measured 15x).
// Measured channels of the residual at 50 steps: 2e-7 of W with e = 1 and no friction; 1e-5
// with friction alone; the rest from the dashpots. (Friction power taken at the half-step slip
// velocity instead would leave a residual of 7.6e-4, first order, ratio 4.0.)
TEST(Ledger, ClosesOnADrivenFrictionalRunAndConvergesWithTheStep) {
  const RunResult coarse = driven_run(scene(50, "verlet"));
  const EnergyLedger& e = coarse.energy;
  const double dissipated = e.structure_damping + e.contact_damping + e.friction;
  fmt::print(
      "  ledger (50 steps/contact): W = {:.4e} J, structure {:.3e}, contacts {:.3e}, friction {:.3e}, "
      "stored change {:.3e}; closing error {:.2e}; {} impacts\n",
      e.base_work, e.structure_damping, e.contact_damping, e.friction, e.stored_change, e.closing_error(),
      coarse.impacts.total());
  // The scene must exercise what the ledger accounts for: every channel carries energy.
  ASSERT_GT(coarse.impacts.useful + coarse.impacts.harmful, 20);
  ASSERT_GT(coarse.impacts.particle, 5);
  ASSERT_GT(e.contact_damping, 0.05 * dissipated);
  ASSERT_GT(e.friction, 0.01 * dissipated);
  EXPECT_LT(e.closing_error(), 1e-3);

  const RunResult fine = driven_run(scene(200, "verlet"));
  fmt::print("  ledger (200 steps/contact): closing error {:.2e} (ratio {:.1f})\n",
             fine.energy.closing_error(), e.closing_error() / fine.energy.closing_error());
  EXPECT_LT(fine.energy.closing_error(), e.closing_error() / 8);
}

// RK4 integrates the powers with its own weights, so its ledger closes as well as its
// trajectory; at 500 steps per contact (what its restitution needs, contact_test) the
// contact's error is of order (omega dt)^4: we ask for 1e-5 (measured: 4.5e-8).
TEST(Ledger, ClosesWithRk4) {
  const RunResult r = driven_run(scene(500, "rk4"));
  fmt::print("  ledger (rk4, 500 steps/contact): closing error {:.2e}\n", r.energy.closing_error());
  EXPECT_LT(r.energy.closing_error(), 1e-5);
}

}  // namespace
}  // namespace pdamp
