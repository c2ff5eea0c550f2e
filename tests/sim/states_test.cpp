// Seeds that fall into different states (sim/states.h), on runs whose sigma_x and batch errors
// are set by hand: two states are reported as such, one state's scatter is not.
#include "sim/states.h"

#include <gtest/gtest.h>

#include <vector>

namespace pdamp {
namespace {

std::vector<RunResult> runs(const std::vector<double>& sigma, double batch_se,
                            const std::vector<double>& contact = {}) {
  std::vector<RunResult> out;
  for (size_t i = 0; i < sigma.size(); ++i) {
    RunResult r;
    r.seed = 100 + i;
    r.sigma_x = sigma[i];
    r.sigma_x_stderr = batch_se;
    r.energy.contact_damping = contact.empty() ? 0.05 : contact[i];
    out.push_back(r);
  }
  return out;
}

// The paper's Figure 12 light-ball point at 4 seeds: two jam between the x-walls (3.25 mm,
// 0.003 J dissipated in contacts), two do not (2.51 and 2.56 mm, 0.078 J).
TEST(SeedStates, TwoJammedSeedsAndTwoMovingOnesAreTwoStates) {
  const SeedStates s =
      seed_states(runs({3.25e-3, 2.51e-3, 3.26e-3, 2.56e-3}, 2e-5, {0.003, 0.078, 0.003, 0.079}));
  ASSERT_TRUE(s.split) << "t " << s.t << " threshold " << s.threshold;
  ASSERT_EQ(s.groups.size(), 2u);
  EXPECT_EQ(s.groups[0].seeds, (std::vector<std::uint64_t>{101, 103}));
  EXPECT_NEAR(s.groups[0].sigma_x, 2.535e-3, 1e-9);
  EXPECT_NEAR(s.groups[1].sigma_x, 3.255e-3, 1e-9);
  EXPECT_NEAR(s.groups[0].contact_damping, 0.0785, 1e-12);
  EXPECT_NEAR(s.groups[1].contact_damping, 0.003, 1e-12);
}

// One state's scatter (8 seeds about 1 mm, 2 % apart, a largest gap of 2 % at the top) is not a
// split, though the gap is seven batch errors: the seeds' own spread explains it.
TEST(SeedStates, OneStatesScatterIsNotASplit) {
  const SeedStates s =
      seed_states(runs({0.98e-3, 0.99e-3, 1.00e-3, 1.005e-3, 1.01e-3, 1.02e-3, 1.03e-3, 1.05e-3}, 3e-6));
  EXPECT_FALSE(s.split) << "t " << s.t << " threshold " << s.threshold;
  ASSERT_EQ(s.groups.size(), 1u);
  EXPECT_EQ(s.groups[0].seeds.size(), 8u);
}

// Two seeds cannot tell a state from noise, however far apart; identical seeds are one state.
TEST(SeedStates, TwoSeedsOrIdenticalSeedsAreNeverSplit) {
  EXPECT_FALSE(seed_states(runs({1e-3, 3e-3}, 1e-6)).split);
  EXPECT_FALSE(seed_states(runs({2e-3, 2e-3, 2e-3, 2e-3}, 0)).split);
}

}  // namespace
}  // namespace pdamp
