// How robust an optimum is (docs/model.md section 5): the interval of gap clearance around it on
// which R <= R_opt (1 + tol) with N, d and rho held, and the same for the excitation amplitude
// with the container held (the paper's Figure 16: a damper that works at one level only is a
// poor design).
//
// Both are short scans of the same objective: points already evaluated (the search's own) are
// used first; then each side steps outward from the optimum, the step growing by 1.5, until R
// leaves the tolerance or the scan reaches its limit; the crossing is then bisected and finally
// interpolated linearly between the last point inside and the first outside. A side that never
// left the tolerance is reported as not bracketed: the margin is then a lower bound.
#pragma once

#include <chrono>
#include <functional>
#include <string>
#include <vector>

#include "optimize/objective.h"

namespace pdamp::opt {

struct ScanPoint {
  double x = 0;  // clearance [m] or amplitude factor a / a_opt
  double ratio = 0, ratio_stderr = 0;
  bool inside = false;  // R <= threshold
};

struct Margin {
  double tolerance = 0, threshold = 0;  // threshold = R_opt (1 + tolerance)
  double low = 0, high = 0;             // interval edges (clearance [m] or amplitude factor)
  bool low_bracketed = false, high_bracketed = false;
  // How each side ended: "bracketed" (bisected to the resolution), "coarse" (bracketed, but
  // the budget ran out before the bisection: the edge is interpolated across `low_width` or
  // `high_width`), "limit" (R stayed within the tolerance to the end of the scan's range), or
  // "budget" (evaluations or time ran out before R left the tolerance).
  std::string low_end, high_end;
  double low_width = 0, high_width = 0;  // width of the final bracket (x units)
  std::string steeper;                   // "low", "high", or "" when neither side is bracketed
  std::vector<ScanPoint> points;         // every point on the line through the optimum, ascending
  int evaluations = 0;                   // fresh evaluations the scan cost
  bool truncated = false;                // stopped by the time budget
};

struct ScanLimits {
  int max_evals = 0;  // both sides together; 0: no cap (until bisected, within the deadline)
  std::chrono::steady_clock::time_point deadline = std::chrono::steady_clock::time_point::max();
  std::function<void(const Evaluation&, const char* phase)> on_eval;
};

// What an uncapped scan (ScanLimits::max_evals 0) is expected to cost, both sides together: a
// few steps out and a few bisections each side. For estimates ahead of a run, not a cap.
inline constexpr int kUncappedScanEvaluations = 12;
inline int expected_scan_evaluations(int max_evals) {
  return max_evals > 0 ? max_evals : kUncappedScanEvaluations;
}

// Clearance scan through `opt` (N, d, rho, a held) over lengths [length_lo, length_hi].
// step: first step [m]; resolution: stop bisecting below this [m].
Margin clearance_margin(Objective& obj, const Evaluation& opt, double length_lo, double length_hi,
                        double tolerance, double step, double resolution, const ScanLimits& lim);

// Amplitude scan through `opt` (dx, N, d, rho held): factors a / a_opt stepping by `factor`
// (geometric), within [1 / factor^4, factor^4].
Margin amplitude_margin(Objective& obj, const Evaluation& opt, double tolerance, double factor,
                        const ScanLimits& lim);

}  // namespace pdamp::opt
