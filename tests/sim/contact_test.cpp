// Contact laws against closed forms (docs/model.md section 2): head-on restitution at several
// onset phases, contact duration, the damping ratio from restitution, the regularised Coulomb
// friction (sliding to rolling, sticking on a moving floor, an oblique impact against its closed
// form), and the step-size guard.
#include <fmt/format.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <complex>
#include <numbers>
#include <vector>

#include "tests/physics_scene.h"

namespace pdamp {
namespace {

using nlohmann::json;
using test::Stepper;
constexpr double pi = std::numbers::pi;

// Onset phases: the initial gap is (10 + phase) steps of travel, so the onset of contact falls
// at `phase` of a step after a step boundary. Exactly 0 is left out on purpose: an onset within
// rounding of a step boundary is a coin toss in forces.cpp's dashpot_weight (see there), a case
// only hand-placed scenes can hit.
const std::vector<double> kPhases = {0.0625, 0.1875, 0.3125, 0.4375, 0.5625, 0.6875, 0.8125, 0.9375};
const std::vector<double> kRestitutions = {0.3, 0.5, 0.75, 0.9};

const char* name(Integrator i) {
  return i == Integrator::rk4 ? "rk4" : "verlet";
}

json contact_patch(double e, Integrator integ, double steps_per_contact) {
  return {{"contact", {{"restitution", e}}},
          {"simulation", {{"integrator", name(integ)}, {"steps_per_contact", steps_per_contact}}}};
}

struct Impact {
  double e = 0;         // returned restitution: separation speed / approach speed
  double duration = 0;  // from delta turning positive to delta returning to zero [s]
};

// Advances until the contact whose overlap `delta()` reports has begun and ended, and returns
// the onset and end times, each interpolated linearly between the two steps around the zero
// crossing (delta is locally linear there: the approach speed is not zero).
template <class Delta>
std::pair<double, double> contact_times(Stepper& st, Delta delta, int max_steps) {
  double t_on = -1, t_end = -1;
  double d_prev = delta(), t_prev = st.s.t;
  for (int k = 0; k < max_steps && t_end < 0; ++k) {
    st.advance();
    const double d = delta();
    if (t_on < 0 && d > 0) t_on = t_prev + (st.s.t - t_prev) * (-d_prev) / (d - d_prev);
    if (t_on >= 0 && d <= 0 && d_prev > 0) t_end = t_prev + (st.s.t - t_prev) * d_prev / (d_prev - d);
    d_prev = d;
    t_prev = st.s.t;
  }
  EXPECT_GE(t_on, 0) << "no contact began";
  EXPECT_GE(t_end, 0) << "the contact did not end";
  return {t_on, t_end};
}

// A sphere flies at v0 = 0.5 m/s head-on into the still x_lo wall, no gravity.
Impact wall_impact(const Model& model, double phase) {
  Stepper st(model);
  const double v0 = 0.5, r = st.m.radius[0];
  st.s.p[0] = Vec3(r + (10 + phase) * v0 * st.m.dt, 0.05, 0.05);
  st.s.vel[0] = Vec3(-v0, 0, 0);
  st.start();
  const int max_steps = 10000;
  auto [t_on, t_end] = contact_times(
      st, [&] { return r - st.s.p[0].x(); }, max_steps);
  // After the contact the velocity is constant (no force): read it one step on.
  st.advance();
  return {st.s.vel[0].x() / v0, t_end - t_on};
}

// Two spheres approach head-on at relative speed v0, the centre of mass at rest, no gravity.
// Particle 1 may be larger (radius r1, same density): the law then uses the reduced mass.
Impact pair_impact(const Design& d, double freq, double phase, double r1_over_r0,
                   Vec3* momentum_change = nullptr) {
  Design dd = d;
  dd.particles.count = 2;
  Stepper st(compile_model(dd, freq));
  const double r0 = st.m.radius[0];
  test::set_particle(st.m, 1, r1_over_r0 * r0, dd.particles.density);
  const double m0 = st.m.mass[0], m1 = st.m.mass[1], r1 = st.m.radius[1];
  const double v0 = 0.5;
  st.s.p[0] = Vec3(0.03, 0.05, 0.05);
  st.s.p[1] = Vec3(0.03 + r0 + r1 + (10 + phase) * v0 * st.m.dt, 0.05, 0.05);
  st.s.vel[0] = Vec3(v0 * m1 / (m0 + m1), 0, 0);
  st.s.vel[1] = Vec3(-v0 * m0 / (m0 + m1), 0, 0);
  const Vec3 p_before = m0 * st.s.vel[0] + m1 * st.s.vel[1];
  st.start();
  auto delta = [&] { return r0 + r1 - (st.s.p[1] - st.s.p[0]).norm(); };
  auto [t_on, t_end] = contact_times(st, delta, 10000);
  st.advance();
  if (momentum_change) *momentum_change = m0 * st.s.vel[0] + m1 * st.s.vel[1] - p_before;
  return {(st.s.vel[1].x() - st.s.vel[0].x()) / v0, t_end - t_on};
}

// The closed form: zeta = -ln e / sqrt(pi^2 + ln^2 e) is the inverse of the linear
// spring-dashpot's e = exp(-zeta pi / sqrt(1 - zeta^2)) (the overlap returns to zero after half a
// damped period).
TEST(Contact, DampingRatioInvertsTheClosedForm) {
  EXPECT_EQ(damping_ratio_from_restitution(1.0), 0.0);
  double last = 0;
  for (double e : {0.999, 0.99, 0.9, 0.75, 0.5, 0.3, 0.1, 0.01, 1e-4}) {
    const double z = damping_ratio_from_restitution(e);
    EXPECT_GT(z, last) << "zeta must grow as e falls";
    EXPECT_LT(z, 1.0) << "an impact that returns must be underdamped";
    last = z;
    // Round trip in double precision: a few ulps of e.
    EXPECT_NEAR(std::exp(-z * pi / std::sqrt(1 - z * z)), e, 1e-14 * std::max(1.0, 1 / e) * e) << "e = " << e;
  }
  // The paper's test 3 uses zeta = 0.3: e = 0.3725.
  EXPECT_NEAR(damping_ratio_from_restitution(std::exp(-0.3 * pi / std::sqrt(1 - 0.09))), 0.3, 1e-14);
}

// docs/model.md section 2: a head-on impact returns the requested e to within 0.5 %, whatever the
// onset phase, at the default resolution (Verlet, 50 steps per contact).
//
// Measured (relative error, worst of the 8 phases): e = 0.3: -0.35 %, 0.5: -0.19 %,
// 0.75: -0.085 %, 0.9: -0.023 %; the phase spread at e = 0.3 is 0.09 %. (Smaller e is harder:
// e = 0.1 comes back -0.55 % at this resolution.) It holds by two choices in the simulator:
// dashpots fed with the half-step velocity would return e = 0.3 as -1.45 % for every phase
// (integrate.cpp), and a contact's end predicted rather than looked back on would lose or double
// half a step of damping in a band of phases, -2.6 % at e = 0.3 (forces.cpp, dashpot_weight).
TEST(Contact, WallRestitutionVerletAllPhases) {
  for (double e : kRestitutions) {
    const Model m = compile_model(test::scene(contact_patch(e, Integrator::verlet, 50)), 10.0);
    double worst = 0;
    for (double ph : kPhases) {
      const double got = wall_impact(m, ph).e;
      EXPECT_NEAR(got / e, 1.0, 0.005) << "e = " << e << ", onset phase " << ph;
      worst = std::max(worst, std::fabs(got / e - 1));
    }
    fmt::print("  verlet wall e = {:.2f}: worst relative error {:.3f} %\n", e, 100 * worst);
  }
}

// The onset correction is what makes the result phase-independent: without it (the dashpot
// switched on for the whole first step) the same scene spreads over more than 1 % at e = 0.3
// (measured: 4.6 %, against 0.09 % with it), so the test above can tell.
TEST(Contact, OnsetCorrectionRemovesThePhaseDependence) {
  Model m = compile_model(test::scene(contact_patch(0.3, Integrator::verlet, 50)), 10.0);
  auto spread = [&](const Model& mm) {
    double lo = 1e9, hi = -1e9;
    for (double ph : kPhases) {
      const double got = wall_impact(mm, ph).e;
      lo = std::min(lo, got);
      hi = std::max(hi, got);
    }
    return (hi - lo) / 0.3;
  };
  const double with = spread(m);
  m.onset_correction = false;
  const double without = spread(m);
  fmt::print("  e = 0.3 phase spread: corrected {:.3f} %, uncorrected {:.3f} %\n", 100 * with, 100 * without);
  EXPECT_LT(with, 0.002);
  EXPECT_GT(without, 0.01);
}

// The particle-particle law (reduced mass, k3) returns e too, for equal spheres and for a pair
// whose masses differ by 3.4 (radius ratio 1.5), and conserves momentum to rounding.
TEST(Contact, PairRestitutionVerletAllPhases) {
  for (double ratio : {1.0, 1.5}) {
    for (double e : kRestitutions) {
      const Design d = test::scene(contact_patch(e, Integrator::verlet, 50));
      double worst = 0;
      for (double ph : kPhases) {
        Vec3 dp;
        const double got = pair_impact(d, 10.0, ph, ratio, &dp).e;
        EXPECT_NEAR(got / e, 1.0, 0.005) << "e = " << e << ", radius ratio " << ratio << ", phase " << ph;
        // Pair forces are equal and opposite: momentum changes only by rounding (|p| ~ 1e-3 N s).
        EXPECT_LT(dp.norm(), 1e-15);
        worst = std::max(worst, std::fabs(got / e - 1));
      }
      fmt::print("  verlet pair (r1/r0 = {}) e = {:.2f}: worst relative error {:.3f} %\n", ratio, e,
                 100 * worst);
    }
  }
}

// docs/model.md section 7: with no step given, every head-on impact a design has returns its e
// within 0.5 % at every onset phase: a wall impact of a single particle, and with two particles
// a cavity (the pair the stiffest contact) the pair impact and the wall impact at the pair's
// step, for e = 0.02 to 0.99. The rule's margin is about 5 % of the tolerance (the worst
// measured: 0.46 % at e = 0.12), so a change to the contact arithmetic that costs accuracy
// shows here. The same scenes at half the rule's steps are off by more than 0.5 % somewhere,
// so the rule is not needlessly fine either.
TEST(Contact, TheDefaultStepKeepsEveryImpactWithinHalfAPercent) {
  double worst = 0, worst_e = 0, worst_coarse = 0;
  for (int k = 2; k <= 99; ++k) {
    const double e = 0.01 * k;
    json patch = {{"contact", {{"restitution", e}}}};
    const Design one = test::scene(patch);
    ASSERT_EQ(one.simulation.steps_per_contact, 0) << "the rule is the default";
    Design two = one;
    two.particles.count = 2;
    Design wall_at_pair = one;
    wall_at_pair.simulation.time_step = compile_model(two, 10.0).dt;
    const Model m_one = compile_model(one, 10.0), m_wall_at_pair = compile_model(wall_at_pair, 10.0);
    Design coarse = one;
    coarse.simulation.steps_per_contact = 0.5 * resolved_steps_per_contact(one);
    const Model m_coarse = compile_model(coarse, 10.0);
    for (double ph : kPhases) {
      for (double got :
           {wall_impact(m_one, ph).e, wall_impact(m_wall_at_pair, ph).e, pair_impact(two, 10.0, ph, 1.0).e}) {
        EXPECT_NEAR(got / e, 1.0, 0.005) << "e = " << e << ", onset phase " << ph;
        if (std::fabs(got / e - 1) > worst) {
          worst = std::fabs(got / e - 1);
          worst_e = e;
        }
      }
      worst_coarse = std::max(worst_coarse, std::fabs(wall_impact(m_coarse, ph).e / e - 1));
    }
  }
  fmt::print("  worst relative error at the rule's step: {:.3f} % (e = {:.2f}); at half its steps {:.3f} %\n",
             100 * worst, worst_e, 100 * worst_coarse);
  EXPECT_GT(worst_coarse, 0.005);
}

// The remaining error is second order in the step: at 4x the resolution it falls by more than
// 10x (measured: 0.30 % -> 0.019 % mean over the phases, e = 0.3).
TEST(Contact, WallRestitutionVerletConvergesAtSecondOrder) {
  auto mean_error = [](double spc) {
    const Model m = compile_model(test::scene(contact_patch(0.3, Integrator::verlet, spc)), 10.0);
    double sum = 0;
    for (double ph : kPhases) sum += std::fabs(wall_impact(m, ph).e / 0.3 - 1);
    return sum / kPhases.size();
  };
  const double coarse = mean_error(50), fine = mean_error(200);
  fmt::print("  e = 0.3 mean error: {:.4f} % at 50 steps per contact, {:.4f} % at 200\n", 100 * coarse,
             100 * fine);
  EXPECT_GT(coarse / fine, 10.0);
}

// RK4 has no onset correction: the dashpot's jump inside a step costs it a first-order error
// that depends on the phase. At 50 steps per contact it is off by up to 2 % at e = 0.3 (and
// 0.54 % at 200 steps); it needs about 400 steps per contact for 0.5 %. Tested at 500 steps:
// measured worst 0.09 % (e = 0.3), 0.008 % (0.5), 0.065 % (0.75), 0.016 % (0.9).
TEST(Contact, WallRestitutionRk4AllPhases) {
  for (double e : kRestitutions) {
    const Model m = compile_model(test::scene(contact_patch(e, Integrator::rk4, 500)), 10.0);
    double worst = 0;
    for (double ph : kPhases) {
      const double got = wall_impact(m, ph).e;
      EXPECT_NEAR(got / e, 1.0, 0.005) << "e = " << e << ", onset phase " << ph;
      worst = std::max(worst, std::fabs(got / e - 1));
    }
    fmt::print("  rk4 (500 steps/contact) wall e = {:.2f}: worst relative error {:.3f} %\n", e, 100 * worst);
  }
}

// The overlap of a linear spring-dashpot returns to zero after half a damped period,
// pi / omega_d, omega_d = omega sqrt(1 - zeta^2). Verlet's numerical frequency is high by
// (omega dt)^2 / 24 = 1.6e-4 at 50 steps per contact, and the interpolated crossings are exact
// to second order, so 0.1 % is a bound with margin (measured: worst 0.055 %, at e = 0.3).
TEST(Contact, ContactDurationIsHalfADampedPeriod) {
  for (double e : {0.3, 0.5, 0.75, 0.9, 1.0}) {
    const Model m = compile_model(test::scene(contact_patch(e, Integrator::verlet, 50)), 10.0);
    const double w = std::sqrt(m.k_wall / m.mass[0]);
    const double z = damping_ratio_from_restitution(e);
    const double expected = pi / (w * std::sqrt(1 - z * z));
    double worst = 0;
    for (double ph : kPhases) {
      const double got = wall_impact(m, ph).duration;
      EXPECT_NEAR(got / expected, 1.0, 1e-3) << "e = " << e << ", phase " << ph;
      worst = std::max(worst, std::fabs(got / expected - 1));
    }
    fmt::print("  contact duration e = {:.2f}: {:.4g} s expected, worst error {:.3f} %\n", e, expected,
               100 * worst);
  }
}

// ---------------------------------------------------------------------------------------------
// Friction.

// The classic: a sphere set sliding at v0 without spin on a still floor decelerates at mu g
// and spins up at (5/2) mu g / r until it rolls, at t* = 2 v0 / (7 mu g), with v = 5/7 v0 and
// omega_y = v / r, and then rolls on unchanged (the model has no rolling resistance).
//
// The final speed is fixed by the impulse balance alone: friction's impulse J slows the centre
// by J/m and spins the rim up by (5/2) J/m, so they meet at v0 - J/m = (5/2) J/m, v = 5/7 v0,
// however the regularised law distributes J in time. So v must be 5/7 v0 to rounding (bound
// 1e-9 over the 10^4 steps; measured 3e-13). The regularisation (a sticking dashpot that takes
// over below a slip of mu |F_n| / gamma = 14 mu g dt, a few mm/s) only sets when rolling is
// reached: the slip is below 1e-6 m/s some ln(slip ratio) ~ 8 dashpot times (4 steps each)
// after t*, i.e. within 1 % of t* (measured 0.47 %). From then on the slip must stay below
// 1e-6 m/s (no chatter around v_t = 0; measured 3e-16 m/s), and the speed may change only by
// what that last slip accounts for, (2/7) 1e-6 m/s (measured 2.8e-7; bound 1e-6 v0 = 5e-7):
// no creep.
TEST(Friction, SlidingSphereComesToRollingAtFiveSevenths) {
  const Design d = test::scene(json::parse(R"({
    "gravity": 9.81,
    "container": { "length": 0.5 },
    "contact": { "restitution": 0.5, "friction": 0.3 }
  })"));
  Stepper st(compile_model(d, 10.0));
  const double r = st.m.radius[0], mass = st.m.mass[0], g = 9.81, mu = 0.3, v0 = 0.5;
  st.s.p[0] = Vec3(0.05, 0.05, r - mass * g / st.m.k_wall);  // resting on the floor
  st.s.vel[0] = Vec3(v0, 0, 0);
  st.start();
  const double t_star = 2 * v0 / (7 * mu * g);
  double t_roll = -1;
  double max_slip_after = 0, v_roll = 0;
  const double t_total = 2.5 * t_star;
  while (st.s.t < t_total) {
    st.advance();
    const double slip = st.s.vel[0].x() - st.s.spin[0].y() * r;  // contact-point velocity
    if (t_roll < 0 && std::fabs(slip) < 1e-6) {
      t_roll = st.s.t;
      v_roll = st.s.vel[0].x();
    }
    if (t_roll >= 0 && st.s.t > t_roll + 0.1 * t_star)
      max_slip_after = std::max(max_slip_after, std::fabs(slip));
  }
  const double v_end = st.s.vel[0].x();
  fmt::print(
      "  sliding to rolling: v / (5/7 v0) - 1 = {:.2e}, t_roll / t* = {:.5f}, slip after {:.2e} m/s, "
      "speed change after {:.2e} m/s\n",
      v_end / v0 / (5.0 / 7.0) - 1, t_roll / t_star, max_slip_after, v_end - v_roll);
  EXPECT_NEAR(v_end / v0, 5.0 / 7.0, 1e-9);
  EXPECT_NEAR(st.s.spin[0].y() * r / v0, 5.0 / 7.0, 1e-9);
  EXPECT_NEAR(t_roll / t_star, 1.0, 0.01);
  EXPECT_LT(max_slip_after, 1e-6);
  EXPECT_LT(std::fabs(v_end - v_roll), 1e-6 * v0);
  // Nothing out of the x-z plane: no y motion, no spin about x or z.
  EXPECT_EQ(st.s.p[0].y(), 0.05);
  EXPECT_EQ(st.s.spin[0].x(), 0.0);
  EXPECT_EQ(st.s.spin[0].z(), 0.0);
}

// A sphere resting on a floor that moves harmonically in x, with friction enough to stick.
// Friction is the only horizontal force, so the contact point's velocity is always 7/2 of the
// centre's (the impulse J gives the centre J/m and the rim 5/2 J/m through the spin): a sphere
// that starts at rest with the floor at a turning point rolls with x_c - x_c(0) =
// (2/7)(x_f - x_f(0)) exactly, needing a friction force (2/7) m a_f <= mu m g.
//
// The regularisation lets the contact point slip at v_slip = F_t / gamma = s dt a_f (s =
// friction_steps, gamma = m_t / (s dt), F_t = m_t a_f): a slip displacement s dt (v_f - v_f(0))
// that oscillates with the floor and has zero mean over a cycle, so the centre lags the closed
// form by at most (2/7) s dt X omega (1.8 um here) and must not drift. Stated bounds: the lag
// within 2x that (a margin for the half-step velocities), the drift of the cycle-mean lag below
// 0.1 um over 20 cycles, and no chatter: the friction force changes sign twice a cycle, as a_f
// does, never from step to step.
TEST(Friction, SphereOnAHarmonicallyMovingFloorSticksWithoutCreep) {
  const Design d = test::scene(json::parse(R"({
    "structure": { "mass": 10.0, "natural_frequency": 20.0, "damping_ratio": 0.05, "fixed": false },
    "excitation": { "amplitude": 0.00375 },
    "container": { "length": 0.05 },
    "contact": { "restitution": 0.5, "friction": 0.3 },
    "gravity": 9.81
  })"));
  const double f = 5.0, w = 2 * pi * f;
  Stepper st(compile_model(d, f));
  const Model& m = st.m;
  // Start the structure in its steady state (so the floor moves harmonically from the first
  // step, without the start-up transient at fn), at a turning point: x = X, x' = 0.
  const double rr = f / d.structure.natural_frequency, q = 2 * d.structure.damping_ratio * rr;
  const std::complex<double> H = std::complex<double>(1, q) / std::complex<double>(1 - rr * rr, q);
  const double X = d.excitation.amplitude * std::abs(H);
  st.s.t = (pi / 2 - std::arg(H)) / w;
  st.s.x = X;
  st.s.v = 0;
  const double r = m.radius[0], mass = m.mass[0], g = 9.81, mu = 0.3;
  ASSERT_LT(2.0 / 7.0 * X * w * w, 0.5 * mu * g) << "the scene must stick with margin";
  st.s.p[0] = Vec3(X + 0.5 * m.dx, 0.05, r - mass * g / m.k_wall);
  st.start();
  const double xc0 = st.s.p[0].x(), xf0 = st.s.x;
  const int cycles = 20;
  const std::int64_t steps = cycles * m.steps_per_period;
  std::vector<double> cycle_mean(cycles, 0.0);
  double worst = 0;
  int sign_changes = 0;
  double f_prev = 0;
  for (std::int64_t k = 0; k < steps; ++k) {
    st.advance();
    const double lag = (st.s.p[0].x() - xc0) - 2.0 / 7.0 * (st.s.x - xf0);
    worst = std::max(worst, std::fabs(lag));
    cycle_mean[k / m.steps_per_period] += lag / m.steps_per_period;
    const double fx = st.s.force[0].x();
    if (fx != 0 && f_prev != 0 && (fx > 0) != (f_prev > 0)) ++sign_changes;
    if (fx != 0) f_prev = fx;
  }
  const double bound = 2.0 / 7.0 * m.friction_steps * m.dt * X * w;
  const double drift = std::fabs(cycle_mean.back() - cycle_mean.front());
  fmt::print(
      "  moving floor: X = {:.3g} m, worst lag {:.3g} m (regularisation bound {:.3g} m), drift {:.3g} m, "
      "{} friction sign changes in {} cycles\n",
      X, worst, bound, drift, sign_changes, cycles);
  EXPECT_LT(worst, 2 * bound);
  EXPECT_LT(drift, 1e-7);
  EXPECT_LE(sign_changes, 2 * cycles + 1);
  EXPECT_GE(sign_changes, 2 * cycles - 1);
  // The sphere stayed on the floor and in the x-z plane.
  EXPECT_NEAR(st.s.p[0].z(), r - mass * g / m.k_wall, 1e-9);
  EXPECT_EQ(st.s.p[0].y(), 0.05);
}

// Friction at impact force levels: a sphere hits the floor obliquely with mu = 0.5 at the largest
// step compile_model accepts (omega dt = 1). The sticking dashpot is sized by the step, not by a
// fixed v_eps, so it stays stable whatever the normal force: the result is finite, the tangential
// impulse is at most mu times the normal one (Coulomb), and the impact dissipates energy.
TEST(Friction, ObliqueImpactAtTheLargestAcceptedStepStaysCoulomb) {
  Design d = test::scene(json::parse(R"({ "contact": { "restitution": 0.75, "friction": 0.5 } })"));
  const Model probe = compile_model(d, 10.0);
  const double w = std::sqrt(probe.k_wall / probe.mass[0]);
  d.simulation.time_step = 0.999 / w;
  Stepper st(compile_model(d, 10.0));
  const double r = st.m.radius[0], mass = st.m.mass[0];
  const Vec3 v_in(2.0, 0.0, -1.0);
  st.s.p[0] = Vec3(0.03, 0.05, r + 0.0013);
  st.s.vel[0] = v_in;
  st.start();
  auto energy = [&] {
    return 0.5 * mass * st.s.vel[0].squaredNorm() + 0.5 / st.m.inv_inertia[0] * st.s.spin[0].squaredNorm();
  };
  const double e_in = energy();
  for (int k = 0; k < 30; ++k) st.advance();
  ASSERT_GT(st.s.vel[0].z(), 0) << "the sphere must have bounced";
  ASSERT_GT(st.s.p[0].z(), r) << "and left the floor";
  const Vec3 j = mass * (st.s.vel[0] - v_in);  // impulse of the floor
  EXPECT_TRUE(std::isfinite(st.s.vel[0].x()) && std::isfinite(st.s.spin[0].y()));
  EXPECT_LE(std::fabs(j.x()), 0.5 * j.z() * (1 + 1e-9));
  EXPECT_LT(energy(), e_in);
  // Slip or roll: the contact point never reverses (friction can stop a slip, not reverse it).
  EXPECT_GE(st.s.vel[0].x() - st.s.spin[0].y() * r, -1e-6);
}

// An oblique impact on the floor at fig9-200's contact (acrylic, d = 6 mm, e = 0.72925,
// mu = 0.52, k2 = 1.3e5 N/m), no gravity, no spin before. While the contact point slides
// throughout, friction is mu |F_n| all along (paper Eq. 5), so the contact point's x velocity
// after is vt - 3.5 mu int |F_n| dt / m (the rim gets J/m + r^2 J/I = 3.5 J/m): the integral
// includes the dashpot's tensile tail (F_n < 0 near the end, kept as in Eq. 4), 1.7 % above
// J_n = (1 + e) m vn here. From vt / vn below 3.5 mu int |F_n| dt / (m vn) = 3.20 the slip stops
// and the sphere leaves rolling: contact-point velocity zero.
//
// The step's error on an impact's outcome is what a bed's statistics inherit at the scene's
// step (a chaotic bed's trajectories part within a tenth of a period, so a step check on sigma_x
// cannot show it, docs/benchmarks.md). Asserted: the normal and the sliding outcome
// within a tenth of the 1 % accuracy target of the closed form at 50 steps per contact, the
// default, and falling about as the step squared (halving the step divides the error by more
// than 3; measured 4.0 for e_n and 3.4 for the slip, 25 -> 50 -> 100). Below about 2e-5 of the
// slip the error stops falling until 3200 steps per contact (1.8e-5 at 400-1600, 4e-7 at 3200);
// not understood, and a thousandth of the target.
struct Oblique {
  double e_n = 0, slip = 0;  // vz after / vn; contact-point vx after / vt
};
Oblique oblique_impact(double steps_per_contact, double vn, double vt, double phase) {
  const Design d = test::scene(json{{"particles", {{"diameter", 0.006}, {"density", 1190}}},
                                    {"contact",
                                     {{"restitution", 0.72925},
                                      {"friction", 0.52},
                                      {"wall_stiffness", 1.3e5},
                                      {"particle_stiffness", 1.0e5}}},
                                    {"simulation", {{"steps_per_contact", steps_per_contact}}}});
  Stepper st(compile_model(d, 10.0));
  const double r = st.m.radius[0];
  st.s.p[0] = Vec3(0.05, 0.05, r + (10 + phase) * vn * st.m.dt);
  st.s.vel[0] = Vec3(vt, 0, -vn);
  st.start();
  contact_times(
      st, [&] { return r - st.s.p[0].z(); }, 100000);
  st.advance();
  const Vec3 rim = st.s.vel[0] + st.s.spin[0].cross(Vec3(0, 0, -r));
  return {st.s.vel[0].z() / vn, rim.x() / vt};
}

TEST(Friction, ObliqueImpactMatchesTheClosedFormAndConvergesWithTheStep) {
  const double e = 0.72925, mu = 0.52, vn = 0.3;
  // int |F_n| dt / (m vn) for the linear spring-dashpot, by the midpoint rule on the closed-form
  // overlap delta = vn / w_d exp(-zeta w t) sin(w_d t) over half a damped period (w = 1).
  const double L = std::log(e), zeta = -L / std::sqrt(pi * pi + L * L), wd = std::sqrt(1 - zeta * zeta);
  const int n = 200000;
  double impulse = 0, abs_impulse = 0;
  for (int i = 0; i < n; ++i) {
    const double t = (i + 0.5) * pi / wd / n;
    const double decay = std::exp(-zeta * t);
    const double f =
        decay * std::sin(wd * t) / wd + 2 * zeta * decay * (std::cos(wd * t) - zeta * std::sin(wd * t) / wd);
    impulse += f * pi / wd / n;
    abs_impulse += std::fabs(f) * pi / wd / n;
  }
  ASSERT_NEAR(impulse, 1 + e, 1e-9);  // the quadrature: J_n = (1 + e) m vn
  auto mean = [&](double spc, double ratio) {
    Oblique o;
    for (double ph : kPhases) {
      const Oblique x = oblique_impact(spc, vn, ratio * vn, ph);
      o.e_n += x.e_n / kPhases.size();
      o.slip += x.slip / kPhases.size();
    }
    return o;
  };
  for (double ratio : {5.0, 10.0}) {  // sliding throughout
    const double slip = 1 - 3.5 * mu * abs_impulse / ratio;
    const Oblique at50 = mean(50, ratio), at100 = mean(100, ratio);
    const double en50 = std::fabs(at50.e_n / e - 1), en100 = std::fabs(at100.e_n / e - 1);
    const double s50 = std::fabs(at50.slip / slip - 1), s100 = std::fabs(at100.slip / slip - 1);
    fmt::print(
        "  vt/vn = {}: e_n error {:.2e} (50) {:.2e} (100); slip {:.6f} against {:.6f}, error {:.2e} (50) "
        "{:.2e} (100)\n",
        ratio, en50, en100, at50.slip, slip, s50, s100);
    EXPECT_LT(en50, 1e-3);
    EXPECT_LT(s50, 1e-3);
    EXPECT_GT(en50 / en100, 3.0);
    EXPECT_GT(s50 / s100, 3.0);
  }
  // Slip stops: the sphere leaves rolling, to the regularisation's few steps of creep.
  const double ratio = 2.0;
  ASSERT_LT(ratio, 3.5 * mu * abs_impulse);
  const Oblique at50 = mean(50, ratio), at200 = mean(200, ratio);
  EXPECT_LT(std::fabs(at50.slip), 1e-3);
  EXPECT_LT(std::fabs(at200.slip), 1e-6);
}

// A step the contacts cannot keep stable is refused when the model is built, with a message,
// rather than run into NaN.
TEST(Contact, TooLargeAStepIsRefused) {
  Design d = test::scene(json::parse(R"({ "contact": { "friction": 0.3 } })"));
  const Model probe = compile_model(d, 10.0);
  const double w = std::sqrt(probe.k_wall / probe.mass[0]);
  d.simulation.time_step = 1.01 / w;
  EXPECT_THROW(compile_model(d, 10.0), DesignError);
  d.simulation.time_step = 2.5 / w;  // beyond Verlet's limit omega dt = 2
  try {
    compile_model(d, 10.0);
    ADD_FAILURE() << "a step of omega dt = 2.5 was accepted";
  } catch (const DesignError& err) {
    EXPECT_NE(std::string(err.what()).find("simulation.time_step"), std::string::npos) << err.what();
  }
  d.simulation.integrator = Integrator::rk4;
  EXPECT_THROW(compile_model(d, 10.0), DesignError);
  d.simulation.time_step = 0.99 / w;
  EXPECT_NO_THROW(compile_model(d, 10.0));
}

}  // namespace
}  // namespace pdamp
