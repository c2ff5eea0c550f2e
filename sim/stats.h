// The one standard-error function: the mean of independent samples (seeds) and its error.
#pragma once

#include <cmath>
#include <cstddef>

namespace pdamp {

struct SampleMean {
  double mean = 0;
  double stderr_ = 0;  // sqrt(sum (x - mean)^2 / (n - 1) / n); 0 for fewer than two samples
  int n = 0;
};

// Over x[0], ..., x[n-1] in order, through get(x[i]).
template <class T, class Get>
SampleMean sample_mean(const T* x, std::size_t n, Get get) {
  SampleMean s;
  s.n = static_cast<int>(n);
  if (n == 0) return s;
  double sum = 0;
  for (std::size_t i = 0; i < n; ++i) sum += get(x[i]);
  s.mean = sum / static_cast<double>(n);
  if (n < 2) return s;
  double var = 0;
  for (std::size_t i = 0; i < n; ++i) var += (get(x[i]) - s.mean) * (get(x[i]) - s.mean);
  s.stderr_ = std::sqrt(var / static_cast<double>(n - 1) / static_cast<double>(n));
  return s;
}

inline SampleMean sample_mean(const double* x, std::size_t n) {
  return sample_mean(x, n, [](double v) { return v; });
}

}  // namespace pdamp
