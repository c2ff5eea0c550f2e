#include "optimize/peak_fit.h"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>

namespace pdamp::opt {

PeakFit fit_peak(const std::vector<PeakPoint>& pts, double half_width, int per_side) {
  PeakFit out;
  const int n = static_cast<int>(pts.size());
  if (n == 0) return out;
  int top = 0;
  for (int k = 1; k < n; ++k)
    if (pts[k].value > pts[top].value) top = k;
  out.value = pts[top].value;
  out.se = pts[top].se;
  out.frequency = pts[top].frequency;
  const double f0 = pts[top].frequency;
  int lo = top, hi = top;
  while (lo > 0 && top - lo < per_side && f0 - pts[lo - 1].frequency <= half_width) --lo;
  while (hi < n - 1 && hi - top < per_side && pts[hi + 1].frequency - f0 <= half_width) ++hi;
  if (lo == top || hi == top) return out;  // the top is not bracketed: nothing to interpolate
  const int m = hi - lo + 1;
  // u = (f - f0) / h keeps the normal equations well scaled.
  const double h = std::max(f0 - pts[lo].frequency, pts[hi].frequency - f0);
  // Weights 1 / se^2; a zero error (a deterministic run) gets the smallest non-zero one's,
  // or all equal weights when every error is zero.
  double se_min = 0;
  for (int k = lo; k <= hi; ++k)
    if (pts[k].se > 0 && (se_min == 0 || pts[k].se < se_min)) se_min = pts[k].se;
  Eigen::Matrix3d A = Eigen::Matrix3d::Zero();
  Eigen::Vector3d b = Eigen::Vector3d::Zero();
  for (int k = lo; k <= hi; ++k) {
    const double u = (pts[k].frequency - f0) / h;
    const double se = pts[k].se > 0 ? pts[k].se : (se_min > 0 ? se_min : 1.0);
    const double w = 1 / (se * se);
    const Eigen::Vector3d g(1, u, u * u);
    A += w * g * g.transpose();
    b += w * pts[k].value * g;
  }
  const Eigen::LDLT<Eigen::Matrix3d> ldlt(A);
  if (ldlt.info() != Eigen::Success) return out;
  const Eigen::Vector3d c = ldlt.solve(b);
  if (!c.allFinite()) return out;
  double chi2 = 0;
  for (int k = lo; k <= hi; ++k) {
    const double u = (pts[k].frequency - f0) / h;
    const double se = pts[k].se > 0 ? pts[k].se : (se_min > 0 ? se_min : 1.0);
    const double r = (pts[k].value - (c[0] + c[1] * u + c[2] * u * u)) / se;
    chi2 += r * r;
  }
  const double u_lo = (pts[lo].frequency - f0) / h, u_hi = (pts[hi].frequency - f0) / h;
  double u_best;
  if (c[2] < 0 && -c[1] / (2 * c[2]) >= u_lo && -c[1] / (2 * c[2]) <= u_hi) {
    u_best = -c[1] / (2 * c[2]);
  } else {
    u_best = u_lo;
    for (int k = lo; k <= hi; ++k) {
      const double u = (pts[k].frequency - f0) / h;
      if (c[0] + c[1] * u + c[2] * u * u > c[0] + c[1] * u_best + c[2] * u_best * u_best) u_best = u;
    }
  }
  const Eigen::Vector3d g(1, u_best, u_best * u_best);
  out.chi2_dof = m > 3 ? chi2 / (m - 3) : 0;
  const double scale = std::max(1.0, out.chi2_dof);
  // With all errors zero the weights were arbitrary: the residuals alone measure the noise.
  const double var = g.dot(ldlt.solve(g)) * (se_min > 0 ? scale : out.chi2_dof);
  out.used = true;
  out.value = g.dot(c);
  out.se = std::sqrt(std::max(0.0, var));
  out.frequency = f0 + h * u_best;
  out.points = m;
  return out;
}

}  // namespace pdamp::opt
