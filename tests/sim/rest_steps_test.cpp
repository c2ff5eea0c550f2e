// Resting contacts at reduced resolution (SimulationSpec::rest_steps): once the set of contacts
// has not changed for a contact duration, the run takes coarse leapfrog steps of K base steps,
// and takes one back where a contact began or ended in it. Between contacts a coarse step is a
// leapfrog step under gravity alone, exact on the parabola, so there it must give the fixed
// step's trajectory to rounding; in a resting contact it is velocity Verlet at K times the step,
// whose error has a closed-form size; on a bed it must keep the response within the seed noise.
//
// The scenes run at 50 steps per contact, the resolution the bounds below are written for.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <fstream>
#include <numbers>

#include "sim/run.h"
#include "tests/physics_scene.h"

namespace pdamp {
namespace {

using nlohmann::json;

struct Ending {
  RunResult r;
  std::vector<Vec3> p, v;
};

// Runs from seed 3's start with every particle thrown at up to `speed` per component (a fixed
// pseudo-random sequence), the particles read at the last step.
Ending run_thrown(const Design& d, double f, double speed) {
  const Model m = compile_model(d, f);
  State start = initial_state(m, 3);
  test::throw_particles(start, speed);
  Ending e;
  RunControl c;
  c.watchers.push_back({m.total_steps, [&](const Model&, const State& s) {
                          e.p = s.p;
                          e.v = s.vel;
                        }});
  e.r = run_from(m, start, 3, c);
  return e;
}

TEST(RestSteps, BetweenContactsTheCoarseStepsKeepTheFixedStepsTrajectory) {
  // Spheres thrown about a still box without gravity: every contact is an impact, which the
  // coarse steps must leave to the base step (each one that met a contact taken back), and
  // between impacts a coarse step is the base steps' straight line. Collisions among spheres
  // amplify rounding (1e-12 m/s after half a period, 1e-8 after two: tests/free_flight_test.cpp),
  // so two periods at 12 Hz, where 1e-6 is far above rounding and far below any physics.
  auto design = [](int rest_steps) {
    Design d = test::scene({{"container", {{"length", 0.06}, {"width", 0.04}, {"height", 0.04}}},
                            {"particles", {{"count", 6}, {"diameter", 0.008}}},
                            {"contact", {{"restitution", 0.75}, {"friction", 0.05}}},
                            {"simulation", {{"periods", 2}, {"transient_periods", 0}}}});
    d.simulation.rest_steps = rest_steps;
    d.simulation.steps_per_contact = 50;
    return d;
  };
  const Ending fixed = run_thrown(design(1), 12.0, 0.5);
  const Ending coarse = run_thrown(design(4), 12.0, 0.5);
  EXPECT_EQ(fixed.r.coarse_steps, 0);
  EXPECT_GT(coarse.r.coarse_steps, fixed.r.steps / 2);
  EXPECT_GT(coarse.r.coarse_rejected, 0);  // contacts met inside coarse steps, redone
  EXPECT_GT(fixed.r.impacts.particle, 0);
  EXPECT_EQ(coarse.r.impacts.particle, fixed.r.impacts.particle);
  EXPECT_EQ(coarse.r.impacts.other_wall, fixed.r.impacts.other_wall);
  EXPECT_EQ(coarse.r.impacts.useful + coarse.r.impacts.harmful,
            fixed.r.impacts.useful + fixed.r.impacts.harmful);
  EXPECT_NEAR(coarse.r.energy.contact_damping, fixed.r.energy.contact_damping,
              1e-6 * fixed.r.energy.contact_damping);
  EXPECT_NEAR(coarse.r.energy.friction, fixed.r.energy.friction, 1e-6 * fixed.r.energy.friction);
  ASSERT_EQ(coarse.p.size(), fixed.p.size());
  for (size_t i = 0; i < fixed.p.size(); ++i)
    for (int a = 0; a < 3; ++a) {
      EXPECT_NEAR(coarse.p[i][a], fixed.p[i][a], 1e-6 * 0.008) << "particle " << i << " axis " << a;
      EXPECT_NEAR(coarse.v[i][a], fixed.v[i][a], 1e-6) << "particle " << i << " axis " << a;
    }
}

TEST(RestSteps, AContactAtRestKeepsItsDampedOscillationToVerletsErrorAtTheLongStep) {
  // A sphere on the floor of a still box, let go at twice its static overlap delta0 = m g / k:
  // it stays in contact (the overlap's first minimum is delta0 (1 - e) > 0) and rings down as
  // m delta'' + c delta' + k delta = m g. After one contact duration at the base step the run
  // goes to coarse steps of 4 (12.5 steps a contact instead of 50). Velocity Verlet's frequency
  // error at omega h is (omega h)^2 / 24; on a decaying oscillation of amplitude delta0 it
  // displaces the overlap by at most delta0 (omega h)^2 / (24 e zeta) = 0.011 delta0 at
  // omega h = 0.25 and zeta = 0.091 (e = 0.75), and 0.0007 delta0 at the base step. The bound
  // asserted is twice that.
  auto design = [](int rest_steps) {
    Design d = test::scene({{"gravity", 9.81},
                            {"contact", {{"restitution", 0.75}}},
                            {"simulation", {{"periods", 0.06}, {"transient_periods", 0}}}});
    d.simulation.rest_steps = rest_steps;
    d.simulation.steps_per_contact = 50;
    return d;
  };
  for (int K : {1, 4}) {
    SCOPED_TRACE(K);
    const Model m = compile_model(design(K), 10.0);
    ASSERT_EQ(m.rest_steps, K);
    const double mp = m.mass[0], k = m.k_wall, r = m.radius[0];
    const double delta0 = mp * m.g / k, w = std::sqrt(k / mp), zeta = m.zeta_wall;
    const double wd = w * std::sqrt(1 - zeta * zeta);
    State s = initial_state(m, 1);
    s.p[0] = Vec3(0.05, 0.05, r - 2 * delta0);
    s.vel[0] = Vec3::Zero();
    double worst = 0;
    int samples = 0;
    RunControl c;
    c.watchers.push_back({4, [&](const Model&, const State& st) {
                            const double t = st.t;
                            const double exact =
                                delta0 + delta0 * std::exp(-zeta * w * t) *
                                             (std::cos(wd * t) + zeta * w / wd * std::sin(wd * t));
                            worst = std::max(worst, std::fabs((r - st.p[0].z()) - exact));
                            ++samples;
                          }});
    const RunResult res = run_from(m, s, 1, c);
    EXPECT_GT(samples, 100);
    const double h = K * m.dt;
    const double bound = 2 * (w * h) * (w * h) / (24 * std::numbers::e * zeta) * delta0;
    EXPECT_LT(worst, bound) << "worst " << worst / delta0 << " delta0, bound " << bound / delta0;
    if (K > 1) {
      EXPECT_GT(res.coarse_steps, res.steps / 2);
      EXPECT_EQ(res.coarse_rejected, 0);  // the contact never ends
    }
    // The ledger of a Verlet-integrated damped oscillator closes to second order in omega h
    // (measured 0.26 (omega h)^2 at the base step, 0.15 at 4 times it).
    EXPECT_LT(res.energy.closing_error(), 0.5 * (w * h) * (w * h));
    std::printf("[ measured ] K = %d: worst overlap error %.2e delta0 (bound %.2e), ledger %.2e\n", K,
                worst / delta0, bound / delta0, res.energy.closing_error());
  }
}

TEST(RestSteps, ASlidingBallRollsAtFiveSeventhsOfItsSpeedThroughTheCoarseSteps) {
  // A sphere set sliding at v0 without spin on the floor of a still box, friction 0.3: friction
  // at the contact point leaves the angular momentum about that point, m v r + I w, unchanged,
  // so it ends rolling at v = v0 / (1 + I / (m r^2)) = 5/7 v0 with w r = v, whatever the
  // friction law, after 2 v0 / (7 mu g) = 9.7 ms. The floor contact never ends, so after its
  // first free-impact duration every step is coarse, and the kicks of velocity and spin must
  // be the same kicks for the conservation to hold (it does to rounding at every step). Each
  // comparison is to 1e-6 v0: the regularised slip decays by e every 4 K steps, 3900 of them
  // after the slide.
  for (int K : {1, 4}) {
    SCOPED_TRACE(K);
    Design d = test::scene({{"gravity", 9.81},
                            {"contact", {{"restitution", 0.75}, {"friction", 0.3}}},
                            {"simulation", {{"periods", 0.5}, {"transient_periods", 0}}}});
    d.simulation.rest_steps = K;
    d.simulation.steps_per_contact = 50;
    const Model m = compile_model(d, 10.0);  // 50 ms
    const double r = m.radius[0], v0 = 0.1;
    State s = initial_state(m, 1);
    s.p[0] = Vec3(0.03, 0.05, r - m.mass[0] * m.g / m.k_wall);  // resting at its static overlap
    s.vel[0] = Vec3(v0, 0, 0);
    s.spin[0] = Vec3::Zero();
    Vec3 v = Vec3::Zero(), w = Vec3::Zero();
    RunControl c;
    c.watchers.push_back({m.total_steps, [&](const Model&, const State& st) {
                            v = st.vel[0];
                            w = st.spin[0];
                          }});
    const RunResult res = run_from(m, s, 1, c);
    EXPECT_NEAR(v.x(), 5.0 / 7.0 * v0, 1e-6 * v0);
    EXPECT_NEAR(w.y() * r, v.x(), 1e-6 * v0);
    EXPECT_NEAR(w.x(), 0, 1e-6 * v0 / r);
    if (K > 1) {
      EXPECT_GT(res.coarse_steps, res.steps * 9 / 10);
    }
    EXPECT_GT(res.energy.friction, 0);
  }
}

TEST(RestSteps, ARestingContactThatEndsIsTakenBackAndResolvedAtTheBaseStep) {
  // Two spheres stacked on the floor of a still box, frictionless, the top one 1e-4 r off the
  // axis: it rests on the lower one for 0.236 s (every step from the first free-impact duration
  // on is coarse), then slides off and leaves it, the one contact end of the run, inside what
  // would have been a coarse step: that step must be taken back (coarse_rejected), so the
  // separation is resolved at the base step. Run to 0.25 s, before the top sphere lands. The end
  // state then differs from the fixed step's only by the resting phase's long steps: measured
  // 3e-9 m and 5e-8 m/s; with the separation left inside a coarse step, 2e-8 m and 1.3e-6 m/s.
  // The bounds are 1e-8 m and 3e-7 m/s.
  struct End {
    RunResult r;
    Vec3 p, v;
  };
  auto run = [](int K) {
    Design d = test::scene({{"gravity", 9.81},
                            {"particles", {{"count", 2}}},
                            {"contact", {{"restitution", 0.75}}},
                            {"simulation", {{"periods", 2.5}, {"transient_periods", 0}}}});
    d.simulation.rest_steps = K;
    d.simulation.steps_per_contact = 50;
    const Model m = compile_model(d, 10.0);
    const double r = m.radius[0];
    State s = initial_state(m, 1);
    s.p[0] = Vec3(0.05, 0.05, r - 2 * m.mass[0] * m.g / m.k_wall);
    s.p[1] = s.p[0] + Vec3(1e-4 * r, 0, 2 * r - m.mass[1] * m.g / m.k_part);
    s.vel[0] = s.vel[1] = Vec3::Zero();
    End e;
    RunControl c;
    c.watchers.push_back({m.total_steps, [&](const Model&, const State& st) {
                            e.p = st.p[1];
                            e.v = st.vel[1];
                            EXPECT_GT((st.p[1] - st.p[0]).norm(), 2 * r);  // apart
                            EXPECT_GT(st.p[1].z(), r);                     // not landed yet
                          }});
    e.r = run_from(m, s, 1, c);
    return e;
  };
  const End fixed = run(1), coarse = run(4);
  EXPECT_GT(coarse.r.coarse_steps, coarse.r.steps * 9 / 10);
  EXPECT_GE(coarse.r.coarse_rejected, 1);
  EXPECT_EQ(coarse.r.impacts.particle, fixed.r.impacts.particle);
  EXPECT_EQ(coarse.r.impacts.other_wall, fixed.r.impacts.other_wall);
  EXPECT_LT((coarse.p - fixed.p).norm(), 1e-8);
  EXPECT_LT((coarse.v - fixed.v).norm(), 3e-7);
}

TEST(RestSteps, TheBaselineBedKeepsItsResponseWithinTheSeedNoise) {
  // designs/parametric-baseline.json's 16 steel balls at their resonance, scaled down: 8 seeds
  // x 140 periods (20 transient) with and without coarse steps of 4. The bed is chaotic, so the
  // runs are compared as statistics: the mean sigma_x within three combined standard errors over
  // the seeds, a test that can see a shift of 3 % (the combined error is asserted below 1 %).
  // The bench row default-rest4 measures it at full length against the reference.
  std::ifstream in(std::string(PDAMP_SOURCE_DIR) + "/bench/scenes/baseline-16.json");
  const json j = json::parse(in);
  auto run = [&](int rest_steps) {
    Design d = design_from_json(j, "baseline-16.json");
    d.simulation.periods = 140;
    d.simulation.transient_periods = 20;
    d.simulation.settle_periods = 0;  // the same fixed window for both stepping paths
    d.simulation.replicates = 8;
    d.simulation.rest_steps = rest_steps;
    d.simulation.steps_per_contact = 50;
    ParallelOptions opt;
    opt.threads = 2;
    return run_frequencies(d, {11.4}, opt).front();
  };
  const FrequencyResult fixed = run(1), coarse = run(4);
  const double se = std::hypot(fixed.sigma_x_stderr, coarse.sigma_x_stderr);
  EXPECT_LT(se, 0.01 * fixed.sigma_x);
  EXPECT_NEAR(coarse.sigma_x, fixed.sigma_x, 3 * se);
  std::int64_t steps = 0, in_coarse = 0, rejected = 0;
  for (const RunResult& r : coarse.replicates) {
    steps += r.steps;
    in_coarse += r.coarse_steps;
    rejected += r.coarse_rejected;
  }
  EXPECT_GT(in_coarse, steps / 4);  // measured 54 % at 150 periods
  EXPECT_GT(rejected, 0);
  EXPECT_LT(coarse.energy_balance_error, 2 * std::max(fixed.energy_balance_error, 1e-3));
  // The episodes counted: a step taken back must leave the tally and the open episodes as they
  // were (measured -0.15 % floor and side-wall episodes, +0.2 % pair episodes; an undo that
  // keeps a closed episode closed counts +14 %, one that keeps the new partner lists -10 %).
  const auto near = [](std::int64_t a, std::int64_t b, double tol) {
    return std::fabs(static_cast<double>(a - b)) <= tol * static_cast<double>(b);
  };
  EXPECT_TRUE(near(coarse.impacts.other_wall, fixed.impacts.other_wall, 0.03))
      << coarse.impacts.other_wall << " against " << fixed.impacts.other_wall;
  EXPECT_TRUE(near(coarse.impacts.particle, fixed.impacts.particle, 0.03))
      << coarse.impacts.particle << " against " << fixed.impacts.particle;
  std::printf(
      "[ measured ] sigma_x %.5e -> %.5e (%+.2f %% +- %.2f %%), %.1f %% of the steps coarse, ledger %.1e -> "
      "%.1e\n",
      fixed.sigma_x, coarse.sigma_x, 100 * (coarse.sigma_x / fixed.sigma_x - 1), 100 * se / fixed.sigma_x,
      100.0 * static_cast<double>(in_coarse) / static_cast<double>(steps), fixed.energy_balance_error,
      coarse.energy_balance_error);
}

TEST(RestSteps, TheLongStepIsBoundedByTheContactsAndOffForRk4) {
  Design d = test::scene(json::object());
  d.simulation.steps_per_contact = 50;
  d.simulation.rest_steps = 16;  // 50 steps a contact allow 15: omega 15 dt = 0.94
  EXPECT_EQ(compile_model(d, 10.0).rest_steps, 15);
  d.simulation.steps_per_contact = 25;  // a search's screening step: 7
  EXPECT_EQ(compile_model(d, 10.0).rest_steps, 7);
  d.simulation.rest_steps = 4;
  EXPECT_EQ(compile_model(d, 10.0).rest_steps, 4);
  d.simulation.integrator = Integrator::rk4;
  EXPECT_EQ(compile_model(d, 10.0).rest_steps, 1);
  EXPECT_EQ(compile_model(test::scene(json::object()), 10.0).rest_steps, 1);  // off by default
}

TEST(RestSteps, IsADesignSettingWrittenOnlyWhenOnAndValidated) {
  Design on = test::scene({{"simulation", {{"rest_steps", 4}}}});
  EXPECT_EQ(on.simulation.rest_steps, 4);
  EXPECT_EQ(design_to_json(on)["simulation"].value("rest_steps", 0), 4);
  EXPECT_EQ(design_from_json(design_to_json(on), "back").simulation.rest_steps, 4);
  // Off is not written, so the identities (task keys, study hashes) of older designs hold.
  EXPECT_FALSE(design_to_json(test::scene(json::object()))["simulation"].contains("rest_steps"));
  for (const json& bad : {json(0), json(17), json(2.5), json("4")}) {
    json j = design_to_json(on);
    j["simulation"]["rest_steps"] = bad;
    try {
      design_from_json(j, "d.json");
      ADD_FAILURE() << "rest_steps " << bad.dump() << " was accepted";
    } catch (const DesignError& e) {
      EXPECT_NE(std::string(e.what()).find("rest_steps"), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find("d.json"), std::string::npos) << e.what();
    }
  }
}

}  // namespace
}  // namespace pdamp
