// The skips of stages a scene does not need (simulation.pair_search, skip_walls, skip_rotation):
// each is a switch so that the bench can measure what it buys, and turning it either way must
// change the cost only. Where the skipped stage adds nothing but zeros (a wall test of a particle out of
// reach, a tangential force at zero friction) the run must be the same to the last bit; a pair
// search of another kind sums the same forces in another order, so there the runs agree to
// rounding over a horizon short enough that chaos has not yet amplified it.
#include <gtest/gtest.h>

#include <bit>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <string>

#include "sim/design.h"
#include "sim/model.h"
#include "sim/run.h"

namespace pdamp {
namespace {

using nlohmann::json;

// The bench's baseline-16 (16 steel balls in the paper's cavity), driven ten times harder so
// that the balls meet the x walls within the first periods, over a short window; `patch` merges
// on top.
Design scene(const json& patch) {
  std::ifstream in(std::filesystem::path(PDAMP_SOURCE_DIR) / "bench/scenes/baseline-16.json");
  json j = json::parse(in);
  j.merge_patch(json::parse(R"({
    "excitation": { "amplitude": 5.0e-4 },
    "simulation": { "periods": 6, "transient_periods": 2, "seed": 3, "batches": 2 }
  })"));
  if (!patch.is_null()) j.merge_patch(patch);  // {} in a call is null, the scene as it is
  return design_from_json(j, "<skips scene>");
}

RunResult run(const json& patch, double f = 11.4) {
  const Design d = scene(patch);
  return run_one(compile_model(d, f), d.simulation.seed);
}

void expect_same_bits(const RunResult& a, const RunResult& b) {
  EXPECT_EQ(std::bit_cast<std::uint64_t>(a.sigma_x), std::bit_cast<std::uint64_t>(b.sigma_x))
      << a.sigma_x << " vs " << b.sigma_x;
  EXPECT_EQ(std::bit_cast<std::uint64_t>(a.energy.contact_damping),
            std::bit_cast<std::uint64_t>(b.energy.contact_damping));
  EXPECT_EQ(a.impacts.total(), b.impacts.total());
}

TEST(Skips, TheModelSkipsWhatTheSceneDoesNotNeed) {
  const Model one = compile_model(scene({{"particles", {{"count", 1}, {"diameter", 0.015}}}}), 11.4);
  EXPECT_EQ(one.pairs, PairSearch::none);
  const Model few = compile_model(scene({{"particles", {{"count", 3}}}}), 11.4);
  EXPECT_EQ(few.pairs, PairSearch::brute);
  const Model many = compile_model(scene({}), 11.4);
  EXPECT_EQ(many.pairs, PairSearch::list);
  EXPECT_TRUE(many.friction && many.wall_friction && many.part_friction);
  // 16 balls of 6.19 mm cover a quarter of the 40 x 47.6 mm floor: no ball is clear of every
  // wall at rest, and the early-out would cost more than it saves; 200 cover it 3 times over.
  EXPECT_FALSE(many.skip_walls);
  EXPECT_TRUE(compile_model(scene({{"particles", {{"count", 200}}}}), 11.4).skip_walls);
  EXPECT_TRUE(compile_model(scene({{"simulation", {{"skip_walls", true}}}}), 11.4).skip_walls);
  EXPECT_FALSE(
      compile_model(scene({{"particles", {{"count", 200}}}, {"simulation", {{"skip_walls", false}}}}), 11.4)
          .skip_walls);
  const Model smooth = compile_model(scene({{"contact", {{"friction", 0.0}}}}), 11.4);
  EXPECT_FALSE(smooth.friction || smooth.wall_friction || smooth.part_friction);
  // Each forced on.
  const Model spun = compile_model(
      scene({{"contact", {{"friction", 0.0}}}, {"simulation", {{"skip_rotation", false}}}}), 11.4);
  EXPECT_TRUE(spun.friction && spun.wall_friction && spun.part_friction);
  EXPECT_EQ(compile_model(scene({{"simulation", {{"pair_search", "brute"}}}}), 11.4).pairs,
            PairSearch::brute);
  EXPECT_EQ(compile_model(scene({{"particles", {{"count", 1}, {"diameter", 0.015}}},
                                 {"simulation", {{"pair_search", "list"}}}}),
                          11.4)
                .pairs,
            PairSearch::list);
}

TEST(Skips, WallTestsOfParticlesOutOfReachAddNothing) {
  // 16 balls with friction: floor, side walls and the x walls all in play, and the early-out
  // taken by every particle in flight.
  const RunResult culled = run({{"simulation", {{"skip_walls", true}}}});
  const RunResult all = run({{"simulation", {{"skip_walls", false}}}});
  ASSERT_GT(culled.impacts.total(), 100);
  expect_same_bits(culled, all);
}

TEST(Skips, RotationAtZeroFrictionAddsNothing) {
  const json smooth = {{"contact", {{"friction", 0.0}}}};
  json spun = smooth;
  spun["simulation"] = {{"skip_rotation", false}};
  const RunResult skipped = run(smooth), computed = run(spun);
  ASSERT_GT(skipped.impacts.total(), 100);
  expect_same_bits(skipped, computed);
  EXPECT_EQ(computed.energy.friction, 0.0);
}

TEST(Skips, EveryPairSearchFindsTheSameContacts) {
  // One period and a half from rest (the balls fall, land and meet). At 64 balls a cavity or
  // fewer the list holds the pairs in brute force's order, so the run is the same to the bit.
  const json shortrun = {{"simulation", {{"periods", 1.5}, {"transient_periods", 0.5}}}};
  json brute = shortrun, list = shortrun;
  brute["simulation"]["pair_search"] = "brute";
  list["simulation"]["pair_search"] = "list";
  const RunResult a = run(brute), b = run(list);
  ASSERT_GT(a.impacts.total(), 20);
  expect_same_bits(a, b);
  // 128 smaller balls (the cell grid's list, in another order): the same pair forces summed
  // otherwise, so sigma_x agrees to rounding grown over the run, far below a seed's spread (a
  // few %), and the episodes are the same.
  json many = {{"particles", {{"count", 128}, {"diameter", 0.0030931791}}}};
  many.merge_patch(shortrun);
  json many_brute = many, many_list = many;
  many_brute["simulation"]["pair_search"] = "brute";
  many_list["simulation"]["pair_search"] = "list";
  const RunResult c = run(many_brute), d = run(many_list);
  ASSERT_GT(c.impacts.total(), 100);
  EXPECT_NEAR(c.sigma_x / d.sigma_x, 1.0, 1e-9);
  EXPECT_EQ(c.impacts.total(), d.impacts.total());
  // One particle a cavity: no pair exists, and a forced search finds none.
  const json one = {{"particles", {{"count", 1}, {"diameter", 0.015}}}};
  json one_list = one;
  one_list["simulation"] = {{"pair_search", "list"}};
  expect_same_bits(run(one), run(one_list));
}

TEST(Skips, NoPairSearchIsRefusedWhereParticlesCanTouch) {
  try {
    scene({{"simulation", {{"pair_search", "none"}}}});
    FAIL() << "accepted";
  } catch (const DesignError& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("simulation.pair_search"), std::string::npos) << what;
    EXPECT_NE(what.find("one particle per cavity"), std::string::npos) << what;
  }
  try {
    scene({{"simulation", {{"pair_search", "grid"}}}});
    FAIL() << "accepted";
  } catch (const DesignError& e) {
    EXPECT_NE(std::string(e.what()).find("\"grid\""), std::string::npos) << e.what();
  }
  try {
    scene({{"simulation", {{"skip_walls", "yes"}}}});
    FAIL() << "accepted";
  } catch (const DesignError& e) {
    EXPECT_NE(std::string(e.what()).find("simulation.skip_walls: must be \"auto\", true or false"),
              std::string::npos)
        << e.what();
  }
  EXPECT_NO_THROW(
      scene({{"particles", {{"count", 1}, {"diameter", 0.015}}}, {"simulation", {{"pair_search", "none"}}}}));
}

TEST(Skips, TheSwitchesRoundTripThroughTheDesignsJson) {
  const Design d =
      scene({{"simulation", {{"pair_search", "brute"}, {"skip_walls", false}, {"skip_rotation", false}}}});
  const Design back = design_from_json(design_to_json(d), "<round trip>");
  EXPECT_EQ(back.simulation.pair_search, PairChoice::brute);
  EXPECT_EQ(back.simulation.skip_walls, WallSkip::off);
  EXPECT_FALSE(back.simulation.skip_rotation);
  // The defaults are not written, so a design that leaves them keeps the identity of one without them.
  const json plain = design_to_json(scene({}));
  EXPECT_FALSE(plain["simulation"].contains("pair_search"));
  EXPECT_FALSE(plain["simulation"].contains("skip_walls"));
  EXPECT_FALSE(plain["simulation"].contains("skip_rotation"));
}

}  // namespace
}  // namespace pdamp
