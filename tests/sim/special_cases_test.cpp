// The paper's special tests (section 3.1, Tests 1 to 5), with the numbers the paper only shows
// as plots turned into assertions. All scenes hold the container still (structure.fixed) and
// use the default Verlet integrator at its default resolution unless they say otherwise.
#include <fmt/format.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <numbers>
#include <vector>

#include "tests/physics_scene.h"

namespace pdamp {
namespace {

using nlohmann::json;
using test::Stepper;
constexpr double pi = std::numbers::pi;
constexpr double g = 9.81;

// A vertical drop: particle 0 falls from rest through `fall` metres onto the floor (count 1) or
// onto an immobile particle of the same size placed below it (count 2). Both scenes use the same
// step, that of the single contact (reduced mass m against the immobile partner), so their
// trajectories can be compared step by step. Records z(t) of particle 0, measured from the
// height at which its contact begins.
struct Drop {
  std::vector<double> z;  // centre height above the contact height [m], every step
  Stepper st;
};

Drop drop(double e, double mu, bool on_particle, double fall, double seconds) {
  json patch = {{"gravity", g},
                {"particles", {{"count", on_particle ? 2 : 1}}},
                {"contact", {{"restitution", e}, {"friction", mu}}}};
  const Design probe = test::scene(patch);
  const double m = particle_mass(probe), k = probe.contact.wall_stiffness;
  patch["simulation"] = {{"time_step", pi / std::sqrt(k / m) / 50}};
  Drop out{{}, Stepper(compile_model(test::scene(patch), 10.0))};
  Stepper& st = out.st;
  const double r = st.m.radius[0];
  double contact_height = r;  // the floor
  if (on_particle) {
    test::make_immobile(st.m, 1);
    st.s.p[1] = Vec3(0.05, 0.05, 0.02);
    contact_height = 0.02 + 2 * r;
  }
  st.s.p[0] = Vec3(0.05, 0.05, contact_height + fall);
  st.start();
  const auto steps = static_cast<std::int64_t>(seconds / st.m.dt);
  out.z.reserve(steps);
  for (std::int64_t k = 0; k < steps; ++k) {
    st.advance();
    out.z.push_back(st.s.p[0].z() - contact_height);
    // No x-y motion, no spin, ever (a head-on impact has no tangential slip to rub).
    if (st.s.p[0].x() != 0.05 || st.s.p[0].y() != 0.05 || st.s.spin[0].norm() != 0) {
      ADD_FAILURE() << "x-y motion or spin at step " << k << ": p = " << st.s.p[0].transpose()
                    << ", spin = " << st.s.spin[0].transpose();
      break;
    }
  }
  if (on_particle) {
    EXPECT_EQ(st.s.p[1], Vec3(0.05, 0.05, 0.02)) << "the partner must not move";
  }
  return out;
}

// Apexes of the flights after each bounce: the largest z between two contacts (z < 0 is
// contact). Sampling at the step misses an apex by at most g dt^2 / 8 ~ 2e-10 m.
std::vector<double> apexes(const std::vector<double>& z) {
  std::vector<double> out;
  bool touched = false;
  double best = -1;
  for (double v : z) {
    if (v <= 0) {
      if (touched && best > 0) out.push_back(best);
      touched = true;
      best = -1;
    } else if (touched) {
      best = std::max(best, v);
    }
  }
  return out;
}

// The restitution of a drop with gravity acting during the contact: m delta'' + c delta' +
// k delta = m g, delta(0) = 0, delta'(0) = v_in, until delta returns to 0. Gravity shifts the
// oscillation centre by m g / k, so the returned speed differs slightly from the gravity-free e.
double restitution_with_gravity(double e, double omega, double v_in, double gravity) {
  const double z = damping_ratio_from_restitution(e), wd = omega * std::sqrt(1 - z * z);
  const double ds = gravity / (omega * omega);  // static overlap m g / k
  const double A = -ds, B = (v_in - z * omega * ds) / wd;
  auto delta = [&](double t) {
    return ds + std::exp(-z * omega * t) * (A * std::cos(wd * t) + B * std::sin(wd * t));
  };
  auto rate = [&](double t) {
    const double ex = std::exp(-z * omega * t), c = std::cos(wd * t), s = std::sin(wd * t);
    return ex * ((-z * omega * A + wd * B) * c + (-z * omega * B - wd * A) * s);
  };
  double lo = 0.5 * pi / wd, hi = 1.5 * pi / wd;  // delta > 0 at lo, < 0 at hi
  EXPECT_GT(delta(lo), 0);
  EXPECT_LT(delta(hi), 0);
  for (int it = 0; it < 200; ++it) {
    const double mid = 0.5 * (lo + hi);
    (delta(mid) > 0 ? lo : hi) = mid;
  }
  return -rate(lo) / v_in;
}

// How well Verlet keeps the energy of an elastic impact. It conserves a shadow energy that
// differs from the true one by terms in dt^2 V''; a contact switches V'' between 0 and k, so in
// free flight after an impact the energy is off by a bounded, phase-dependent amount of order
// (omega dt)^2 / 12 of the kinetic energy (3.3e-4 at 50 steps per contact) that does not
// accumulate: over 40 impacts it oscillates between 0 and -5.8e-5 (horizontal scene) and
// falls as dt^2 (1e-5 at 200 steps per contact in the drop).
double elastic_energy_bound(const Model& m) {
  const double wdt = std::sqrt(m.k_wall / m.mass[0]) * m.dt;
  return wdt * wdt / 12;
}

// Test 1: elastic (e = 1), frictionless drop onto the floor from 45 mm. The particle must come
// back to its height at every bounce, to elastic_energy_bound (3.3e-4; measured: worst
// 1.8e-4, at the first bounce). A drop onto an immobile particle of the same stiffness (k3 =
// k2, reduced mass = m to 1e-12) is the same equation of motion, so the two trajectories may
// differ only by the rounding of their different offsets (bound 1e-12 m; measured 9e-15).
TEST(SpecialCases, Test1ElasticDropReturnsToItsHeightOnFloorAndOnParticle) {
  const double fall = 0.045, seconds = 0.7;  // contacts at 0.096 s and every 0.19 s
  Drop wall = drop(1.0, 0.0, false, fall, seconds);
  const std::vector<double> a = apexes(wall.z);
  ASSERT_GE(a.size(), 3u);
  double worst = 0;
  for (double h : a) worst = std::max(worst, std::fabs(h / fall - 1));
  fmt::print("  elastic drop: {} bounces, worst apex error {:.2e} of the height\n", a.size(), worst);
  EXPECT_LT(worst, elastic_energy_bound(wall.st.m));

  Drop part = drop(1.0, 0.0, true, fall, seconds);
  ASSERT_EQ(part.z.size(), wall.z.size());
  double diff = 0;
  for (size_t k = 0; k < wall.z.size(); ++k) diff = std::max(diff, std::fabs(part.z[k] - wall.z[k]));
  fmt::print("  drop on a particle vs on the floor: largest difference {:.2e} m\n", diff);
  EXPECT_LT(diff, 1e-12);

  // With friction on (mu = 0.3) a head-on impact has no tangential slip: nothing changes, and
  // drop() has checked that no spin appears.
  Drop rough = drop(1.0, 0.3, false, fall, seconds);
  EXPECT_EQ(rough.z, wall.z);
}

// Test 2: no gravity, elastic, frictionless: a particle flies along x (and, separately, along
// y) between two walls 0.09 m of free travel apart. Its kinetic energy must be kept after every
// one of 10 impacts to elastic_energy_bound (3.3e-4; measured 5.8e-5), without accumulating.
// Nothing moves off the axis of flight: the other two coordinates stay exactly where they
// were, and no spin appears.
//
// At 50 steps per contact, where Verlet's energy error is the bound's: at the default step rule's
// 16.6 an elastic impact's own error (within 0.5 % of e, Contact.TheDefaultStepKeepsEveryImpact-
// WithinHalfAPercent) is larger, and of either sign, so the energy wanders by a few tenths of a
// percent an impact instead.
TEST(SpecialCases, Test2HorizontalElasticBounceKeepsEnergyAndItsLine) {
  for (int axis : {0, 1}) {
    Stepper st(compile_model(test::scene({{"simulation", {{"steps_per_contact", 50}}}}), 10.0));
    const double v0 = 0.5;
    const Vec3 p0(0.05, 0.05, 0.05);
    st.s.p[0] = p0;
    st.s.vel[0] = Vec3::Zero();
    st.s.vel[0][axis] = v0;
    st.start();
    const double travel = st.m.dx - 2 * st.m.radius[0];
    const int impacts_wanted = 10;
    const auto steps = static_cast<std::int64_t>((impacts_wanted + 0.5) * travel / v0 / st.m.dt);
    int impacts = 0;
    double worst = 0;
    bool in_contact = false;
    for (std::int64_t k = 0; k < steps; ++k) {
      st.advance();
      const double q = st.s.p[0][axis], r = st.m.radius[0];
      const bool touching = q < r || q > st.m.dx - r;
      if (in_contact && !touching) {
        ++impacts;
        worst = std::max(worst, std::fabs(st.s.vel[0].squaredNorm() / (v0 * v0) - 1));
      }
      in_contact = touching;
      for (int other = 0; other < 3; ++other)
        if (other != axis) {
          ASSERT_EQ(st.s.p[0][other], p0[other]);
          ASSERT_EQ(st.s.vel[0][other], 0.0);
        }
      ASSERT_EQ(st.s.spin[0].norm(), 0.0);
    }
    fmt::print("  horizontal bounce along {}: {} impacts, worst |KE/KE0 - 1| = {:.2e}\n", "xy"[axis], impacts,
               worst);
    EXPECT_EQ(impacts, impacts_wanted);
    EXPECT_LT(worst, elastic_energy_bound(st.m));
  }
}

// Test 3: the paper's normal damping ratio 0.3 (e = exp(-0.3 pi / sqrt(0.91)) = 0.3725), drop
// from 45 mm. The first rebound must return the requested e within the 0.5 % of docs/model.md
// (measured from the apex: e = sqrt(h1 / h0)). With gravity acting during the 0.68 ms contact
// the linear law itself returns e_g (closed form, restitution_with_gravity), here 0.47 % below
// e (the static overlap m g / k is 2e-3 of the contact's amplitude v / omega), so the simulated
// value is compared with e_g (measured: -0.22 %). Then the
// particle must come to rest at the static overlap m g / k2 (centre at r - m g / k2): Verlet's
// fixed point is the exact equilibrium, and after 1 s the residual motion has decayed by
// exp(-zeta omega t) < 1e-300, so the bound is rounding, 1e-6 of the overlap (measured: 0).
// The same drop onto an immobile particle (k3 = k2) must give the same trajectory (the
// dashpot's reduced mass differs by 1e-12, so 1e-12 m).
TEST(SpecialCases, Test3DampedDropReturnsEThenRestsAtTheStaticOverlap) {
  const double zeta = 0.3, e = std::exp(-zeta * pi / std::sqrt(1 - zeta * zeta));
  ASSERT_NEAR(damping_ratio_from_restitution(e), zeta, 1e-12);
  const double fall = 0.045;
  Drop wall = drop(e, 0.0, false, fall, 1.0);
  const Model& m = wall.st.m;
  const double omega = std::sqrt(m.k_wall / m.mass[0]);
  const double e_g = restitution_with_gravity(e, omega, std::sqrt(2 * g * fall), g);
  // The reference itself: without gravity it is the closed form e.
  EXPECT_NEAR(restitution_with_gravity(e, omega, std::sqrt(2 * g * fall), 0.0), e, 1e-12);
  const std::vector<double> a = apexes(wall.z);
  ASSERT_GE(a.size(), 2u);
  const double e1 = std::sqrt(a[0] / fall), e2 = std::sqrt(a[1] / a[0]);
  fmt::print(
      "  damped drop: e = {:.5f}, with gravity e_g = {:.5f}, first rebound {:.5f} ({:+.3f} %), second "
      "{:.5f}\n",
      e, e_g, e1, 100 * (e1 / e_g - 1), e2);
  EXPECT_NEAR(e1 / e_g, 1.0, 0.005);
  // The heights fall every bounce (paper Fig. 6): a smaller impact speed returns a smaller e,
  // as gravity matters more, but never more than the first.
  for (size_t i = 1; i < a.size(); ++i) EXPECT_LT(a[i], a[i - 1]);
  const double static_overlap = m.mass[0] * g / m.k_wall;
  const double z_end = wall.st.s.p[0].z();
  fmt::print("  damped drop at rest: overlap {:.6e} m, m g / k2 = {:.6e} m\n", m.radius[0] - z_end,
             static_overlap);
  EXPECT_NEAR(m.radius[0] - z_end, static_overlap, 1e-6 * static_overlap);
  EXPECT_LT(wall.st.s.vel[0].norm(), 1e-12);

  Drop part = drop(e, 0.0, true, fall, 1.0);
  double diff = 0;
  for (size_t k = 0; k < wall.z.size(); ++k) diff = std::max(diff, std::fabs(part.z[k] - wall.z[k]));
  fmt::print("  damped drop on a particle vs on the floor: largest difference {:.2e} m\n", diff);
  EXPECT_LT(diff, 1e-12);
}

// Test 4: two particles of different radii (6 mm below, 4 mm above, same steel, masses 7.06 g
// and 2.09 g) dropped at the same time from 30 mm and 60 mm, damping ratio 0.3, particle
// stiffness k3 = 0.6 k2 so that a mix-up of the two laws would show. They must end stacked:
// the lower one on the floor compressed by the weight of both, (m1 + m2) g / k2, the upper
// one on it compressed by its own, m2 g / k3, centres r1 + r2 - m2 g / k3 apart. Same bounds
// as Test 3 (exact equilibrium of the scheme, decayed motion): 1e-6 of each overlap.
TEST(SpecialCases, Test4UnequalSpheresStackUnderTheirWeights) {
  json patch = json::parse(R"({
    "gravity": 9.81,
    "particles": { "count": 2, "diameter": 0.008 },
    "contact": { "wall_stiffness": 1.0e5, "particle_stiffness": 0.6e5 }
  })");
  patch["contact"]["restitution"] = std::exp(-0.3 * pi / std::sqrt(0.91));
  // The design's particle is the small one, so compile_model sizes the step for the stiffest
  // contact that can occur (the small sphere's); the large one is set by hand.
  Stepper st(compile_model(test::scene(patch), 10.0));
  const double r1 = 0.006, r2 = st.m.radius[1];
  test::set_particle(st.m, 0, r1, 7800);
  const double m1 = st.m.mass[0], m2 = st.m.mass[1];
  st.s.p[0] = Vec3(0.05, 0.05, 0.03);
  st.s.p[1] = Vec3(0.05, 0.05, 0.06);
  st.start();
  const auto steps = static_cast<std::int64_t>(2.0 / st.m.dt);
  for (std::int64_t k = 0; k < steps; ++k) {
    st.advance();
    if (k % 1000 == 0)
      for (int i = 0; i < 2; ++i) {
        ASSERT_EQ(st.s.p[i].x(), 0.05);
        ASSERT_EQ(st.s.p[i].y(), 0.05);
        ASSERT_EQ(st.s.spin[i].norm(), 0.0);
      }
  }
  const double floor_overlap = (m1 + m2) * g / st.m.k_wall;
  const double pair_overlap = m2 * g / st.m.k_part;
  const double got_floor = r1 - st.s.p[0].z();
  const double got_pair = r1 + r2 - (st.s.p[1].z() - st.s.p[0].z());
  fmt::print("  stack: floor overlap {:.6e} m (expected {:.6e}), pair overlap {:.6e} m (expected {:.6e})\n",
             got_floor, floor_overlap, got_pair, pair_overlap);
  EXPECT_NEAR(got_floor, floor_overlap, 1e-6 * floor_overlap);
  EXPECT_NEAR(got_pair, pair_overlap, 1e-6 * pair_overlap);
  EXPECT_LT(st.s.vel[0].norm() + st.s.vel[1].norm(), 1e-9);
}

// Test 5: a particle at the centre of a square container, moving along the diagonal, meets two
// resting particles (three times heavier, same size) placed beside it along x and along y at
// the same moment, rebounds to the south-west, meets the x_lo and y_lo walls at the same moment
// and comes back north-east. The scene is symmetric under x <-> y and every force the step
// computes is too (the sums involved are commutative in floating point), so the track must stay
// on the diagonal exactly: x - x0 == y - y0 at every step, with and without friction (the two
// contacts' torques then cancel exactly: no spin). Without friction the rebounds are as the 1D
// laws say per axis: from the walls e exactly, to the contact law's 0.5 %; from the heavy
// particles (m0 - e m1) / (m0 + m1) v, up to the tilt of the contact normals while particle 0
// moves sideways during the contact, theta <= v T_c / (2 r) = 5.5e-3: each contact's normal
// then takes theta of the other axis, which changes the rebound by theta (v - v_1d) / v_1d =
// 4.2 theta = 2.3 % at most (measured: 0.42 %).
TEST(SpecialCases, Test5SimultaneousDoubleImpactKeepsTheDiagonal) {
  for (double mu : {0.0, 0.3}) {
    json patch = json::parse(R"({
      "container": { "length": 0.04, "width": 0.04, "height": 0.04 },
      "particles": { "count": 3 },
      "contact": { "restitution": 0.75 }
    })");
    patch["contact"]["friction"] = mu;
    Stepper st(compile_model(test::scene(patch), 10.0));
    const double v = 0.1, r = st.m.radius[0], c = 0.02;
    const double gap = 0.5 * v * st.m.dt;  // touching: the contact begins half a step in
    test::set_particle(st.m, 1, r, 3 * 7800);
    test::set_particle(st.m, 2, r, 3 * 7800);
    st.s.p[0] = Vec3(c, c, c);
    st.s.p[1] = Vec3(c + 2 * r + gap, c, c);
    st.s.p[2] = Vec3(c, c + 2 * r + gap, c);
    st.s.vel[0] = Vec3(v, v, 0);
    st.start();
    // Phases of particle 0's flight: 0 out (north-east), 1 back (south-west), 2 out again.
    int phase = 0;
    double v_back = 0, v_again = 0;
    const auto steps = static_cast<std::int64_t>(1.5 / st.m.dt);
    for (std::int64_t k = 0; k < steps && phase < 2; ++k) {
      st.advance();
      const Vec3& p = st.s.p[0];
      ASSERT_EQ(p.x() - c, p.y() - c) << "left the diagonal at step " << k << " (mu = " << mu << ")";
      ASSERT_EQ(st.s.vel[0].x(), st.s.vel[0].y());
      ASSERT_EQ(p.z(), c);
      ASSERT_EQ(st.s.spin[0].norm(), 0.0) << "the two contacts' torques must cancel";
      const bool free = st.s.force[0].norm() == 0;
      if (phase == 0 && free && st.s.vel[0].x() < 0) {
        phase = 1;
        v_back = st.s.vel[0].x();
      } else if (phase == 1 && free && st.s.vel[0].x() > 0) {
        phase = 2;
        v_again = st.s.vel[0].x();
      }
    }
    ASSERT_EQ(phase, 2) << "the particle did not come back from the walls";
    const double m0 = st.m.mass[0], m1 = st.m.mass[1], e = 0.75;
    const double v_back_1d = (m0 - e * m1) / (m0 + m1) * v;
    fmt::print(
        "  diagonal (mu = {}): rebound from the particles {:.5f} m/s (1D {:.5f}), from the walls {:.5f} "
        "(e = {:.4f})\n",
        mu, v_back, v_back_1d, v_again, -v_again / v_back);
    if (mu == 0) {
      const double t_c = pi * std::sqrt(m0 * m1 / (m0 + m1) / st.m.k_part);  // pair contact duration
      const double theta = v * t_c / (2 * r);
      EXPECT_NEAR(v_back / v_back_1d, 1.0, theta * (v - v_back_1d) / -v_back_1d);
      EXPECT_NEAR(-v_again / v_back, e, 0.005 * e);
    }
  }
}

}  // namespace
}  // namespace pdamp
