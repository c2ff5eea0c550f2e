// Free flight (sim/free_flight.h): with no contact in reach the particles fly on their exact
// parabolas while the structure steps alone. It must give the fixed step's trajectory to
// rounding, end every flight before a contact, and close the energy ledger.
#include <gtest/gtest.h>

#include <cmath>

#include "sim/run.h"
#include "tests/physics_scene.h"

namespace pdamp {
namespace {

using nlohmann::json;

// One steel sphere in a driven box: no gravity (single-nograv's kind of scene, a 1-D impact
// damper) or with it (a sphere bouncing on the floor of a shaken box).
Design shaken(double gravity, bool free_flight) {
  return test::scene(
      {{"structure",
        {{"mass", 0.573}, {"natural_frequency", 11.4}, {"damping_ratio", 0.004}, {"fixed", false}}},
       {"excitation", {{"amplitude", 5.4e-4}, {"band", {9.12, 13.68}}}},
       {"container", {{"length", 0.0236}, {"width", 0.0476}, {"height", 0.1}}},
       {"particles", {{"diameter", 0.0156}}},
       {"contact", {{"restitution", 0.75}, {"friction", 0.05}, {"wall_stiffness", 1.3e5}}},
       {"gravity", gravity},
       // A fixed window (no settling): the tests compare two stepping paths over the same steps.
       {"simulation",
        {{"periods", 6}, {"transient_periods", 1}, {"free_flight", free_flight}, {"settle_periods", 0}}}});
}

struct Ending {
  RunResult r;
  Vec3 p, v;
};

// `speed` > 0: every particle starts with a velocity of up to that in each component (a fixed
// pseudo-random sequence), so that particles meet without waiting for the walls to throw them.
Ending run_watched(const Design& d, double f, double speed = 0) {
  const Model m = compile_model(d, f);
  State start = initial_state(m, 3);
  test::throw_particles(start, speed);
  Ending e;
  RunControl c;
  // Watched at the end of every period: a flight must land there.
  c.watchers.push_back({m.steps_per_period, [&](const Model&, const State& s) {
                          e.p = s.p[0];
                          e.v = s.vel[0];
                        }});
  e.r = run_from(m, start, 3, c);
  return e;
}

void expect_same_run(const Ending& fixed, const Ending& flown, double tol) {
  EXPECT_NEAR(flown.r.sigma_x, fixed.r.sigma_x, tol * fixed.r.sigma_x);
  EXPECT_EQ(flown.r.impacts.useful, fixed.r.impacts.useful);
  EXPECT_EQ(flown.r.impacts.harmful, fixed.r.impacts.harmful);
  EXPECT_EQ(flown.r.impacts.other_wall, fixed.r.impacts.other_wall);
  EXPECT_NEAR(flown.r.energy.base_work, fixed.r.energy.base_work, tol * std::fabs(fixed.r.energy.base_work));
  EXPECT_NEAR(flown.r.energy.contact_damping, fixed.r.energy.contact_damping,
              tol * fixed.r.energy.contact_damping);
  for (int a = 0; a < 3; ++a) {
    EXPECT_NEAR(flown.p[a], fixed.p[a], 1e-6 * 0.0156) << "axis " << a;
    EXPECT_NEAR(flown.v[a], fixed.v[a], tol * (std::fabs(fixed.v[a]) + 1e-3)) << "axis " << a;
  }
  EXPECT_LT(flown.r.energy.closing_error(), 1e-3);
  EXPECT_EQ(flown.r.steps, fixed.r.steps);
}

TEST(FreeFlight, ImpactDamperWithoutGravityFliesMostStepsAndKeepsTheTrajectory) {
  // At 12 Hz the sphere rattles between the x walls: most steps are flight. The two runs differ
  // in rounding only (a jump along the parabola instead of K steps), but impacts amplify a
  // difference about tenfold a period (1e-13 m/s after one period, 5e-11 after six, with
  // gravity), so six periods are compared, where 1e-6 is far above the rounding and far below
  // any physics tolerance.
  const Ending fixed = run_watched(shaken(0, false), 12.0);
  const Ending flown = run_watched(shaken(0, true), 12.0);
  EXPECT_EQ(fixed.r.flown_steps, 0);
  EXPECT_GT(flown.r.flown_steps, fixed.r.steps / 2);
  EXPECT_GE(fixed.r.impacts.useful + fixed.r.impacts.harmful, 5);  // flights that had to end at a wall
  expect_same_run(fixed, flown, 1e-6);
}

TEST(FreeFlight, BouncingOnTheFloorUnderGravityLandsOnTheFixedStepsTrajectory) {
  // With gravity the sphere hops on the floor and hits the x walls: parabolas that end on the
  // floor, the roof never reached. The flights must end before each landing.
  const Ending fixed = run_watched(shaken(9.81, false), 11.4);
  const Ending flown = run_watched(shaken(9.81, true), 11.4);
  EXPECT_GT(fixed.r.impacts.other_wall, 3);  // floor landings in the window
  EXPECT_GT(flown.r.flown_steps, 0);
  expect_same_run(fixed, flown, 1e-6);
}

TEST(FreeFlight, ParticlesThatMeetEachOtherEndTheFlightToo) {
  // Without gravity in a wide box, spheres started at up to 0.5 m/s meet each other: flights
  // must also end before particle-particle contacts, through all pairs (3 spheres) and through
  // the neighbour list and its skin (20).
  for (int count : {3, 20}) {
    auto design = [&](bool free_flight) {
      Design d = shaken(0, free_flight);
      d.particles.count = count;
      d.particles.diameter = 0.008;
      d.container.length = 0.06;
      d.container.width = 0.04;
      d.container.height = 0.04;
      // Collisions among 20 spheres amplify a rounding difference faster than the impacts of
      // one (1e-12 m/s after half a period, 1e-8 after two, 1e-7 after 2.5), so two periods
      // for them; three spheres meet seldom and run four.
      d.simulation.periods = count == 3 ? 4 : 2;
      return d;
    };
    const Ending fixed = run_watched(design(false), 12.0, 0.5);
    const Ending flown = run_watched(design(true), 12.0, 0.5);
    SCOPED_TRACE(count);
    EXPECT_GT(fixed.r.impacts.particle, 0);
    EXPECT_EQ(flown.r.impacts.particle, fixed.r.impacts.particle);
    EXPECT_GT(flown.r.flown_steps, fixed.r.steps / 10);
    expect_same_run(fixed, flown, 1e-6);
  }
}

TEST(FreeFlight, AContainerTurningNearASlowParticleIsSeenOnTime) {
  // The x walls move with the structure, so a flight keeps slack for its departure from uniform
  // motion and lands before the next step would use it up. The hard case: the container at a
  // turning point, x'' largest, and a particle at rest a fraction of a millimetre from the wall
  // coming at it, where one step's travel margin is nothing and a prediction that leaves out the
  // next kick falls short by dt^2 |x''|, so that the contact is first evaluated a step late
  // (contact damping off by 0.4-1.3 %). Every gap must give the fixed step's contact damping to
  // rounding.
  auto design = [](bool free_flight) {
    Design d = shaken(0, free_flight);
    d.excitation.amplitude = 0;  // the structure rings freely from its displaced start
    d.contact.wall_friction = d.contact.particle_friction = 0;
    d.simulation.periods = 0.1;
    d.simulation.transient_periods = 0;
    return d;
  };
  const Model fixed = compile_model(design(false), 12.0), flown = compile_model(design(true), 12.0);
  const double X = 0.02, r = fixed.radius[0];
  std::int64_t flights = 0;
  for (int t = 0; t < 400; ++t) {
    const double gap = 2e-4 + 1e-4 * t / 400;
    State s0 = initial_state(fixed, 1);
    s0.x = X;
    s0.v = fixed.dt * fixed.k / fixed.M * X;  // one step past the turning point
    s0.p[0] = Vec3(X + fixed.dx - r - gap, 0.02, 0.05);
    s0.vel[0] = Vec3::Zero();
    const RunResult a = run_from(fixed, s0, 1), b = run_from(flown, s0, 1);
    ASSERT_GT(a.energy.contact_damping, 0) << "gap " << gap;  // the wall does reach it
    EXPECT_NEAR(b.energy.contact_damping, a.energy.contact_damping, 1e-9 * a.energy.contact_damping)
        << "gap " << gap;
    flights += b.flown_steps;
  }
  EXPECT_GT(flights, 0);
}

TEST(FreeFlight, UnwatchedRunsWithEarlyStopAndSeveralCavitiesKeepTheFixedStepsNumbers) {
  // No watcher caps the flights here, the early stop ends the window between batch boundaries
  // of its own choosing, and two cavities share one structure: the numbers of the run (window,
  // sigma_x, impacts, energies) must be the fixed step's to rounding.
  auto design = [](bool free_flight) {
    Design d = shaken(0, free_flight);
    d.container.units = 2;
    d.simulation.periods = 6;
    d.simulation.target_stderr = 0.5;  // met at the first check: after min_batches batches
    d.simulation.batch_periods = 0.5;
    return d;
  };
  const Model mf = compile_model(design(false), 12.0), mt = compile_model(design(true), 12.0);
  const RunResult a = run_one(mf, 5), b = run_one(mt, 5);
  EXPECT_LT(a.steps, mf.total_steps);  // the early stop did end it
  EXPECT_EQ(b.steps, a.steps);
  EXPECT_GT(b.flown_steps, a.steps / 2);
  EXPECT_NEAR(b.sigma_x, a.sigma_x, 1e-9 * a.sigma_x);
  EXPECT_EQ(b.impacts.useful, a.impacts.useful);
  EXPECT_EQ(b.impacts.harmful, a.impacts.harmful);
  EXPECT_NEAR(b.energy.base_work, a.energy.base_work, 1e-9 * std::fabs(a.energy.base_work));
  EXPECT_NEAR(b.energy.structure_damping, a.energy.structure_damping, 1e-9 * a.energy.structure_damping);
  EXPECT_NEAR(b.energy.contact_damping, a.energy.contact_damping, 1e-9 * a.energy.contact_damping);
  EXPECT_NEAR(b.energy.friction, a.energy.friction, 1e-9 * std::fabs(a.energy.friction) + 1e-18);
  EXPECT_NEAR(b.energy.stored_change, a.energy.stored_change, 1e-9 * std::fabs(a.energy.base_work));
}

TEST(FreeFlight, IsOffForRk4AndInCylinders) {
  Design d = shaken(0, true);
  EXPECT_TRUE(compile_model(d, 12.0).free_flight);
  d.simulation.integrator = Integrator::rk4;
  EXPECT_FALSE(compile_model(d, 12.0).free_flight);
  Design c = shaken(0, true);
  c.container.shape = ContainerShape::cylinder;
  c.container.width = c.container.length;
  EXPECT_FALSE(compile_model(c, 12.0).free_flight);
}

TEST(FreeFlight, IsADesignSwitchWrittenOnlyWhenOn) {
  const Design on = shaken(0, true), off = shaken(0, false);
  EXPECT_TRUE(design_to_json(on)["simulation"].value("free_flight", false));
  EXPECT_TRUE(design_from_json(design_to_json(on), "back").simulation.free_flight);
  // Off is the default and is not written, so task keys of designs from before the switch hold.
  EXPECT_FALSE(design_to_json(off)["simulation"].contains("free_flight"));
  json j = design_to_json(off);
  j["simulation"]["free_flight"] = "yes";
  try {
    design_from_json(j, "d.json");
    ADD_FAILURE() << "a non-boolean free_flight was accepted";
  } catch (const DesignError& e) {
    EXPECT_NE(std::string(e.what()).find("free_flight"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace pdamp
