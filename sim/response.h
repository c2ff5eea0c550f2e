// The bare structure's closed-form steady state (docs/model.md section 1). Never simulated.
#pragma once

namespace pdamp {

// |H(r)| of base excitation: sqrt(1 + (2 zeta r)^2) / sqrt((1 - r^2)^2 + (2 zeta r)^2).
double transmissibility(double r, double zeta);

// sigma_x0(f) = a |H(f / fn)| / sqrt(2).
double sigma_x0(double f, double fn, double zeta, double a);

// The damping ratio of the linear structure (same fn) whose steady response at f is sigma: an
// equivalent linear damper, for a start near a damped steady state. 0 when none has it (for
// f / fn below sqrt(2), where damping lowers the response: sigma at or below the rigid body's
// a / sqrt(2), or at or above the undamped response; above sqrt(2) fn this inverse is not used).
double equivalent_damping_ratio(double f, double fn, double a, double sigma);

// Maximum of sigma_x0 over [f_lo, f_hi], and where it is.
struct BandPeak {
  double sigma = 0;
  double frequency = 0;
};
BandPeak sigma_x0_band_max(double f_lo, double f_hi, double fn, double zeta, double a);

}  // namespace pdamp
