// The bare primary structure (paper Eq. 1, no particles) against its closed-form steady state
// sigma_x0 (docs/model.md section 1), for both integrators; and sigma_x0's band maximum against a
// dense scan.
#include <fmt/format.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <complex>
#include <numbers>
#include <vector>

#include "sim/response.h"
#include "sim/run.h"
#include "sim/state.h"
#include "tests/physics_scene.h"

namespace pdamp {
namespace {

using nlohmann::json;
constexpr double pi = std::numbers::pi;

// The paper's structure (M = 0.573 kg, fn = 11.4 Hz) with zeta = 0.02 and no particles.
//
// Start-up transient: from rest the free motion has an amplitude comparable to the steady one
// (equal at resonance) and decays as exp(-zeta omega_n t). It enters sigma_x through the cross
// term, at most its relative amplitude, so 0.1 % needs it below 1e-3 and we ask for 1e-4:
// zeta omega_n t >= 9.2, t >= 6.4 s, i.e. 100 periods even at the band's lowest frequency
// (0.8 fn: 11 s). The window, 100 whole periods, then averages sin^2 exactly.
Design bare(double zeta, const char* integrator, double steps_per_contact) {
  json j = json::parse(R"({
    "structure":  { "mass": 0.573, "natural_frequency": 11.4 },
    "excitation": { "amplitude": 1.0e-4 },
    "container":  { "length": 0.04, "width": 0.064, "height": 0.1 },
    "particles":  { "count": 0, "diameter": 0.006, "density": 7800 },
    "contact":    { "restitution": 0.75, "wall_stiffness": 1.3e5, "particle_stiffness": 1.0e5 },
    "simulation": { "periods": 200, "transient_periods": 100, "batches": 10 }
  })");
  j["structure"]["damping_ratio"] = zeta;
  j["simulation"]["integrator"] = integrator;
  j["simulation"]["steps_per_contact"] = steps_per_contact;
  return design_from_json(j, "<bare structure>");
}

const std::vector<double> kRatios = {0.8, 0.9, 0.95, 1.0, 1.05, 1.1, 1.2};

// With no particles the step is (pi / omega_n) / steps_per_contact: the default 50 gives 100
// steps per natural period, too coarse for 0.1 % off resonance with Verlet (below), so this
// test asks for 1000 steps per period (steps_per_contact = 500). Then Verlet's frequency
// error (omega_n dt)^2 / 24 = 1.6e-6 times the response's sensitivity d ln|H| / d ln r (at
// most 1 / zeta = 50 in the band) is 1e-4, and RK4's is far smaller.
// Measured worst |sigma_x / sigma_x0 - 1| over the 7 frequencies: Verlet 3.1e-5, RK4 3.1e-7.
TEST(Structure, BareStructureReproducesSigmaX0) {
  for (const char* integ : {"verlet", "rk4"}) {
    const Design d = bare(0.02, integ, 500);
    double worst = 0;
    for (double r : kRatios) {
      const double f = r * d.structure.natural_frequency;
      const RunResult res = run_one(compile_model(d, f), 1);
      const double expected =
          sigma_x0(f, d.structure.natural_frequency, d.structure.damping_ratio, d.excitation.amplitude);
      EXPECT_NEAR(res.sigma_x / expected, 1.0, 1e-3) << integ << " at f/fn = " << r;
      worst = std::max(worst, std::fabs(res.sigma_x / expected - 1));
    }
    fmt::print("  bare structure, {}: worst |sigma_x / sigma_x0 - 1| = {:.2e}\n", integ, worst);
  }
}

// At the default step (100 steps per natural period) Verlet is 0.3 % off near resonance (its
// numerical frequency is 1.6e-4 high, and |H| is steep), and the error must fall as dt^2:
// halving the step divides it by 4 (measured 3.98 and 3.97; a first-order term, such as a
// damper fed with the half-step velocity, gave 2.2 and 2.3). Bound: a ratio above 3.5, as the
// next order is (omega_n dt)^2 = 4e-3 of the leading one.
TEST(Structure, VerletBareStructureConvergesAtSecondOrder) {
  const double fn = 11.4, zeta = 0.02, a = 1e-4;
  for (double r : {0.9, 1.05}) {
    const double f = r * fn, exact = sigma_x0(f, fn, zeta, a);
    const double coarse = run_one(compile_model(bare(zeta, "verlet", 50), f), 1).sigma_x / exact - 1;
    const double fine = run_one(compile_model(bare(zeta, "verlet", 100), f), 1).sigma_x / exact - 1;
    fmt::print(
        "  verlet bare structure at f/fn = {}: error {:.3e} (100 steps per period), {:.3e} (200), ratio "
        "{:.2f}\n",
        r, coarse, fine, coarse / fine);
    EXPECT_GT(coarse / fine, 3.5) << "f/fn = " << r;
    EXPECT_LT(coarse / fine, 4.5) << "f/fn = " << r;
  }
}

// simulation.start = "orbit" puts the structure on its bare steady-state orbit at t = 0, so
// with no particles there is no transient at all: sigma_x over the very first 20 periods is
// sigma_x0, at zeta = 0.004 where from rest the response rings up over about 40 periods
// (time constant 1 / (zeta omega) = 3.5 s) and is still far below it. RK4 at 1000 steps per
// period, so the step's own error (about 1e-6 here) is far below the 1e-3 asked; 20 whole
// periods average sin^2 exactly. Off resonance too, where the orbit's phase differs.
TEST(Structure, OrbitStartHasNoTransient) {
  const double zeta = 0.004;
  for (double r : {0.9, 1.0, 1.1}) {
    Design d = bare(zeta, "rk4", 500);
    d.simulation.periods = 20;
    d.simulation.transient_periods = 0;
    const double f = r * d.structure.natural_frequency;
    const double exact = sigma_x0(f, d.structure.natural_frequency, zeta, d.excitation.amplitude);
    d.simulation.start = Start::orbit;
    EXPECT_NEAR(run_one(compile_model(d, f), 1).sigma_x / exact, 1.0, 1e-3) << "f/fn = " << r;
    d.simulation.start = Start::rest;
    d.simulation.settle_periods = 0;  // the paper's fixed window: no settling to move it
    if (r == 1.0) {
      EXPECT_LT(run_one(compile_model(d, f), 1).sigma_x / exact, 0.5) << "from rest, still ringing up";
    }
  }
}

// A warm start (optimize/objective.h) puts the structure on the steady orbit of an equivalent
// linear structure with another damping ratio: x(0) and x'(0) are then that structure's, whose
// amplitude is sqrt(2) sigma_x0(f; zeta_orbit) and whose phase follows from x = Im(X e^{i w t}).
// Exact to rounding, at and off resonance; and equivalent_damping_ratio inverts sigma_x0 (the
// objective picks zeta_orbit from a measured sigma_x that way).
TEST(Structure, OrbitStartAtAnEquivalentDampingRatio) {
  const double zeta = 0.004, fn = 11.4;
  for (double r : {0.9, 1.0, 1.1}) {
    for (double zo : {0.008, 0.05}) {
      Design d = bare(zeta, "verlet", 50);
      d.simulation.start = Start::orbit;
      d.simulation.orbit_damping_ratio = zo;
      const double f = r * fn, w = 2 * std::numbers::pi * f, a = d.excitation.amplitude;
      const State s = initial_state(compile_model(d, f), 1);
      const double amplitude = std::hypot(s.x, s.v / w);
      EXPECT_NEAR(amplitude / (std::sqrt(2.0) * sigma_x0(f, fn, zo, a)), 1.0, 1e-12) << r << " " << zo;
      // X = a (1 + i q) / (1 - r^2 + i q), q = 2 zeta_orbit r: x(0) = Im X, x'(0) = w Re X.
      const std::complex<double> X =
          a * std::complex<double>(1, 2 * zo * r) / std::complex<double>(1 - r * r, 2 * zo * r);
      EXPECT_NEAR(s.x, X.imag(), 1e-12 * a);
      EXPECT_NEAR(s.v / w, X.real(), 1e-12 * a);
      EXPECT_NEAR(equivalent_damping_ratio(f, fn, a, sigma_x0(f, fn, zo, a)), zo, 1e-9 * zo);
    }
  }
  const double a = 1e-4;
  // No linear structure responds with the rigid body's a / sqrt(2) or less at resonance, or
  // with more than the undamped response off it.
  EXPECT_EQ(equivalent_damping_ratio(fn, fn, a, a / std::sqrt(2.0)), 0.0);
  EXPECT_EQ(equivalent_damping_ratio(0.9 * fn, fn, a, sigma_x0(0.9 * fn, fn, 0, a) * 1.01), 0.0);
  // Without a damping ratio of its own, the orbit is the structure's (the bare start).
  Design d = bare(zeta, "verlet", 50);
  d.simulation.start = Start::orbit;
  const State s = initial_state(compile_model(d, fn), 1);
  EXPECT_NEAR(std::hypot(s.x, s.v / (2 * std::numbers::pi * fn)), std::sqrt(2.0) * sigma_x0(fn, fn, zeta, a),
              1e-12 * a);
}

// sigma_x0_band_max against a dense scan of 200001 frequencies over the band: the closed-form
// peak r_p = sqrt(sqrt(1 + 8 zeta^2) - 1) / (2 zeta), clamped to the band, must be at least
// the scan's maximum and above it by no more than the scan's resolution allows (the peak is
// quadratic: relative 1e-9 is far above that), and at the same frequency to a scan step.
// Bands that contain the peak, lie below it, lie above it, and heavy damping (r_p well below 1).
TEST(Structure, SigmaX0BandMaxMatchesADenseScan) {
  struct Case {
    double zeta, lo, hi;
  };
  const double fn = 11.4, a = 1e-4;
  for (const Case& c : {Case{0.004, 0.8, 1.2}, Case{0.02, 0.8, 1.2}, Case{0.3, 0.5, 1.5}, Case{0.6, 0.2, 2.0},
                        Case{0.02, 0.5, 0.9}, Case{0.02, 1.1, 1.5}, Case{1e-3, 0.99, 1.01}}) {
    const double f_lo = c.lo * fn, f_hi = c.hi * fn;
    const int n = 200001;
    double best = -1, best_f = 0;
    for (int i = 0; i < n; ++i) {
      const double f = f_lo + (f_hi - f_lo) * i / (n - 1);
      const double s = sigma_x0(f, fn, c.zeta, a);
      if (s > best) {
        best = s;
        best_f = f;
      }
    }
    const BandPeak p = sigma_x0_band_max(f_lo, f_hi, fn, c.zeta, a);
    const double step = (f_hi - f_lo) / (n - 1);
    EXPECT_GE(p.sigma, best * (1 - 1e-12)) << "zeta " << c.zeta << " band [" << c.lo << ", " << c.hi << "]";
    EXPECT_NEAR(p.sigma / best, 1.0, 1e-9) << "zeta " << c.zeta;
    EXPECT_NEAR(p.frequency, best_f, 1.01 * step) << "zeta " << c.zeta;
    EXPECT_GE(p.frequency, f_lo);
    EXPECT_LE(p.frequency, f_hi);
  }
}

}  // namespace
}  // namespace pdamp
