// NLopt, wrapped in one small file: minimise a noisy function over a box with inequality
// constraints, by COBYLA, Sbplx or a dense grid of the same function.
//
// What the wrapper does that NLopt does not:
// - Keeps its own best-so-far over feasible points: COBYLA may return its last point rather than
//   its best, or report success at an infeasible one.
// - Counts its own evaluations and stops at max_evals (COBYLA can run past maxeval), at its own
//   wall-clock deadline, on a stop flag, or when `stall` evaluations in a row brought no
//   improvement larger than noise_factor standard errors (stopping finer than the noise is
//   wasted work). A sample the function took from its cache ("fresh" false) costs nothing and
//   is not counted against max_evals.
// - Never calls the function at an infeasible point. COBYLA gets the constraints as NLopt
//   inequality constraints and, at an infeasible point it proposes, a penalty value; Sbplx only
//   takes bounds, so for it the constraints are enforced by the same documented penalty:
//   worst feasible value seen + 1 + 10 x the summed (normalised) violation. The caller should
//   express every constraint it can as a bound and scale the rest to order one.
// - Lets no exception cross NLopt: one thrown by the function stops the search and is rethrown.
#pragma once

#include <atomic>
#include <chrono>
#include <functional>
#include <string>
#include <vector>

#include "optimize/search_spec.h"

namespace pdamp::opt {

struct Sample {
  double value = 0, se = 0;  // the estimate and its standard error
  bool fresh = true;         // false: the function had it cached; free
};

struct Problem {
  std::vector<double> lower, upper, start;
  std::vector<double> step;  // initial step per variable (default: a quarter of the box)
  std::vector<double> xtol;  // absolute tolerance per variable (default: 1e-4 of the box)
  std::function<Sample(const std::vector<double>&)> f;
  std::vector<std::function<double(const std::vector<double>&)>> constraints;  // feasible: c(x) <= 0
  // A point that satisfies the constraints but cannot be built (its particles cannot be placed):
  // the function is not called there; the search sees the penalty of a unit violation.
  std::function<bool(const std::vector<double>&)> buildable;
};

struct Limits {
  int max_evals = 20;  // fresh evaluations
  std::chrono::steady_clock::time_point deadline = std::chrono::steady_clock::time_point::max();
  const std::atomic<bool>* stop = nullptr;
  double noise_factor = 1;
  int stall = 0;  // 0: off
  // Coarse start: k points at the centres of k equal cells along the first variable (the others
  // at their start values) are evaluated first, and the local search starts from the best of
  // them with a first step of half a cell. A local method on a V-shaped, noisy R(clearance)
  // otherwise follows the slope it sees at its start. 0: start at Problem::start.
  int presample = 0;
};

struct Step {
  std::vector<double> x;
  Sample f;
  bool feasible = true;
  double best = 0;  // best feasible value so far (after this step)
};

struct Outcome {
  bool found = false;  // at least one feasible point was evaluated
  std::vector<double> x;
  Sample f;
  int evaluations = 0;        // fresh evaluations
  int calls = 0;              // function calls, cached ones included
  int proposals = 0;          // points proposed, infeasible ones included
  int unbuildable = 0;        // proposals Problem::buildable refused
  std::vector<Step> history;  // every feasible call, in order
  std::string stop_reason;
  std::string nlopt_result;  // what NLopt itself said
};

Outcome minimize(const Problem& p, Algorithm a, const Limits& lim,
                 const std::function<void(const Step&)>& on_step = {});

}  // namespace pdamp::opt
