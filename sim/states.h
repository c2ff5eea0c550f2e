// Seeds that fall into different states: the runs of one frequency whose sigma_x separate into
// two groups further apart than the seed-to-seed noise within each group allows (a ball bed
// jammed between the walls from some starts, moving from others). Their mean describes neither
// state, so the output gives the states instead (docs/model.md section 3).
#pragma once

#include <cstdint>
#include <vector>

#include "sim/run.h"

namespace pdamp {

struct SeedGroup {
  std::vector<std::uint64_t> seeds;
  double sigma_x = 0;          // mean over the group's runs [m]
  double contact_damping = 0;  // mean energy its runs dissipated in contact dashpots [J]
};

struct SeedStates {
  bool split = false;
  double t = 0;          // the gap between the two groups' means over its standard error
  double threshold = 0;  // the one-sided 0.999 quantile of Student's t at the pooled degrees of freedom
  std::vector<SeedGroup> groups;  // lower sigma_x first; two when split, one otherwise
};

// The rule: sort the runs by sigma_x and cut at the largest gap; the within-state variance is
// pooled over the groups of two or more runs and never below the runs' mean squared batch
// error; the seeds are split when the gap between the group means exceeds its standard error
// by the 0.999 quantile of Student's t at the pooled degrees of freedom (a group of one seed
// borrows the other's spread). Fewer than three runs, or no group of two, cannot tell a state
// from noise: not split.
SeedStates seed_states(const std::vector<RunResult>& runs);

}  // namespace pdamp
