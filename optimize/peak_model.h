// A model of sigma_x(f) over the band, fitted to the samples with their seeds' noise: a Gaussian
// process (squared-exponential covariance, constant mean), so that the peak search can ask where
// the band maximum could still be and sample there, rather than follow rules about brackets.
//
// Each sample enters with its own variance (its standard error over seeds, squared) plus a
// common nugget, for what one run's batch error leaves out. The length scale, the signal
// variance and the nugget are chosen by the marginal likelihood over a grid: length scales
// geometric from `min_scale` (the narrowest top the physics allows) to the band's width, so a
// sharp top between samples keeps the model uncertain there and a smooth curve does not.
#pragma once

#include <Eigen/Core>
#include <vector>

namespace pdamp::opt {

struct ModelSample {
  double f = 0, y = 0, se = 0;  // frequency [Hz], sigma_x and its standard error
};

class PeakModel {
 public:
  // `min_scale`, `max_scale`: the range of length scales tried [Hz]. Needs at least two samples.
  PeakModel(const std::vector<ModelSample>& s, double min_scale, double max_scale);
  double mean(double f) const;
  double sd(double f) const;  // of the mean response at f (no nugget)
  double length_scale() const { return ell_; }

 private:
  double k(double a, double b) const;
  std::vector<ModelSample> s_;
  double mu_ = 0, scale_ = 1, ell_ = 1, signal_ = 1;
  Eigen::VectorXd alpha_;  // K^-1 (y - mu)
  Eigen::MatrixXd L_;      // Cholesky factor of K
};

}  // namespace pdamp::opt
