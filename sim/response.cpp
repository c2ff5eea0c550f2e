#include "sim/response.h"

#include <algorithm>
#include <cmath>

namespace pdamp {

double transmissibility(double r, double zeta) {
  const double q = 2 * zeta * r;
  return std::sqrt(1 + q * q) / std::sqrt((1 - r * r) * (1 - r * r) + q * q);
}

double sigma_x0(double f, double fn, double zeta, double a) {
  return a * transmissibility(f / fn, zeta) / std::sqrt(2.0);
}

double equivalent_damping_ratio(double f, double fn, double a, double sigma) {
  // |H|^2 = s^2 = (1 + q) / (D^2 + q) with q = (2 zeta r)^2 and D = 1 - r^2, so
  // q = (1 - s^2 D^2) / (s^2 - 1).
  const double r = f / fn, s = std::sqrt(2.0) * sigma / a, D = 1 - r * r;
  if (!(r > 0) || !(s > 1) || !(s * std::fabs(D) < 1)) return 0;
  const double q = (1 - s * s * D * D) / (s * s - 1);
  return std::sqrt(q) / (2 * r);
}

BandPeak sigma_x0_band_max(double f_lo, double f_hi, double fn, double zeta, double a) {
  // |H| rises to a single peak at r_p = sqrt(sqrt(1 + 8 zeta^2) - 1) / (2 zeta) (r_p -> 1 as
  // zeta -> 0) and falls after it, so the band maximum is r_p clamped to the band.
  double rp = 1;
  if (zeta > 1e-8) rp = std::sqrt(std::sqrt(1 + 8 * zeta * zeta) - 1) / (2 * zeta);
  const double f = std::clamp(rp * fn, f_lo, f_hi);
  return {sigma_x0(f, fn, zeta, a), f};
}

}  // namespace pdamp
