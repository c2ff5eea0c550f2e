#include "optimize/peak_model.h"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>

namespace pdamp::opt {

PeakModel::PeakModel(const std::vector<ModelSample>& s, double min_scale, double max_scale) : s_(s) {
  const int n = static_cast<int>(s.size());
  // Work in units of the largest sample, about a constant mean.
  double top = 0;
  for (const ModelSample& x : s) top = std::max(top, x.y);
  scale_ = top > 0 ? top : 1;
  double mean = 0;
  for (const ModelSample& x : s) mean += x.y / scale_;
  mu_ = mean / n;
  double var = 0;
  for (const ModelSample& x : s) var += std::pow(x.y / scale_ - mu_, 2);
  var = std::max(var / n, 1e-6);

  Eigen::VectorXd y(n), noise(n);
  for (int i = 0; i < n; ++i) {
    y(i) = s[i].y / scale_ - mu_;
    noise(i) = std::pow(s[i].se / scale_, 2);
  }
  // The marginal likelihood over a grid: 12 length scales, 5 signal variances, 5 nuggets (relative
  // to the largest sample; a chaotic response scatters by several per cent between frequencies).
  // The best fit's factor and weights are kept for mean() and sd().
  double best = -std::numeric_limits<double>::infinity();
  const double lo = std::max(min_scale, 1e-9), hi = std::max(max_scale, lo);
  Eigen::MatrixXd shape(n, n), K(n, n);
  for (int a = 0; a < 12; ++a) {
    const double ell = lo * std::pow(hi / lo, a / 11.0);
    for (int i = 0; i < n; ++i)
      for (int j = 0; j < n; ++j) shape(i, j) = std::exp(-0.5 * std::pow((s[i].f - s[j].f) / ell, 2));
    for (double sf : {0.25, 0.5, 1.0, 2.0, 4.0}) {
      for (double nug : {0.0, 3e-3, 1e-2, 3e-2, 0.1}) {
        K = sf * var * shape;
        for (int i = 0; i < n; ++i) K(i, i) += noise(i) + nug * nug + 1e-10;
        const Eigen::LLT<Eigen::MatrixXd> llt(K);
        if (llt.info() != Eigen::Success) continue;
        const Eigen::VectorXd al = llt.solve(y);
        double logdet = 0;
        for (int i = 0; i < n; ++i) logdet += 2 * std::log(llt.matrixL()(i, i));
        const double ll = -0.5 * y.dot(al) - 0.5 * logdet;
        if (ll > best) {
          best = ll;
          ell_ = ell;
          signal_ = sf * var;
          alpha_ = al;
          L_ = llt.matrixL();
        }
      }
    }
  }
  if (alpha_.size() == 0) {  // no grid point factorised: unit scales, as a last resort
    ell_ = signal_ = 1;
    for (int i = 0; i < n; ++i)
      for (int j = 0; j < n; ++j) K(i, j) = k(s[i].f, s[j].f);
    for (int i = 0; i < n; ++i) K(i, i) += noise(i) + 1e-10;
    const Eigen::LLT<Eigen::MatrixXd> llt(K);
    alpha_ = llt.solve(y);
    L_ = llt.matrixL();
  }
}

double PeakModel::k(double a, double b) const {
  return signal_ * std::exp(-0.5 * std::pow((a - b) / ell_, 2));
}

double PeakModel::mean(double f) const {
  double m = mu_;
  for (size_t i = 0; i < s_.size(); ++i) m += k(f, s_[i].f) * alpha_(static_cast<Eigen::Index>(i));
  return m * scale_;
}

double PeakModel::sd(double f) const {
  // var = k(f, f) - v.v with L v = k_*.
  const size_t n = s_.size();
  std::vector<double> v(n);
  double vv = 0;
  for (size_t i = 0; i < n; ++i) {
    double r = k(f, s_[i].f);
    const auto ii = static_cast<Eigen::Index>(i);
    for (size_t j = 0; j < i; ++j) r -= L_(ii, static_cast<Eigen::Index>(j)) * v[j];
    v[i] = r / L_(ii, ii);
    vv += v[i] * v[i];
  }
  return std::sqrt(std::max(signal_ - vv, 0.0)) * scale_;
}

}  // namespace pdamp::opt
