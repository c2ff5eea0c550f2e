// The band maximum from a parabola through the samples around the largest one, instead of the
// largest sample itself.
//
// Why: R = max_f sigma_x(f) is the maximum of the mean response, but the peak search (like the
// paper's sweep) returns the largest of noisy samples. Where the top is flat within the noise
// that is biased upwards by about the noise times the expected maximum of as many standard
// normals as there are samples on the top. On the 200-ball bed (bench fig9-200) sigma_x at one
// frequency scatters by 2.6 % between seeds over a 40-period window, common random numbers do
// not correlate neighbouring frequencies, and the largest of the samples on the flat top read
// 2.5 % above their mean (docs/benchmarks.md). A weighted least-squares parabola
// through the top and its neighbours averages that noise instead of picking its extreme.
//
// Its standard error is the fit's, scaled by the fit's own residuals when there are more
// points than parameters (chi^2 per degree of freedom, never below 1): the scatter between
// neighbouring frequencies is an independent measure of the noise, which the run-level batch
// means understate on a dense bed.
#pragma once

#include <vector>

namespace pdamp::opt {

struct PeakPoint {
  double frequency = 0, value = 0, se = 0;
};

struct PeakFit {
  bool used = false;  // false: fewer than three points around the top, or no top inside
  double value = 0;   // the fitted maximum (the largest sample when !used)
  double se = 0;
  double frequency = 0;  // where it is
  int points = 0;        // points in the fit
  double chi2_dof = 0;   // residual chi^2 per degree of freedom (0 with three points)
};

// `pts` ascending in frequency. The fit takes the largest point and up to `per_side` nearest
// on each side within `half_width` [Hz] of it, at least one on each side. The maximum is the
// vertex when the parabola opens downwards with its vertex inside the fitted points' span,
// else the largest fitted value at a fitted point.
PeakFit fit_peak(const std::vector<PeakPoint>& pts, double half_width, int per_side = 2);

}  // namespace pdamp::opt
