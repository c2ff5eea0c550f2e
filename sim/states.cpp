#include "sim/states.h"

#include <algorithm>
#include <array>
#include <cmath>

namespace pdamp {
namespace {

// Student's t, one-sided 0.999 quantile, for 1 to 30 degrees of freedom; the normal's beyond.
double t999(int dof) {
  static constexpr std::array<double, 30> t = {318.31, 22.327, 10.215, 7.173, 5.893, 5.208, 4.785, 4.501,
                                               4.297,  4.144,  4.025,  3.930, 3.852, 3.787, 3.733, 3.686,
                                               3.646,  3.610,  3.579,  3.552, 3.527, 3.505, 3.485, 3.467,
                                               3.450,  3.435,  3.421,  3.408, 3.396, 3.385};
  if (dof < 1) return INFINITY;
  return dof <= 30 ? t[static_cast<size_t>(dof - 1)] : 3.090;
}

SeedGroup group_of(const std::vector<const RunResult*>& runs, size_t lo, size_t hi) {
  SeedGroup g;
  for (size_t i = lo; i < hi; ++i) {
    g.seeds.push_back(runs[i]->seed);
    g.sigma_x += runs[i]->sigma_x / static_cast<double>(hi - lo);
    g.contact_damping += runs[i]->energy.contact_damping / static_cast<double>(hi - lo);
  }
  return g;
}

}  // namespace

SeedStates seed_states(const std::vector<RunResult>& runs) {
  SeedStates out;
  std::vector<const RunResult*> sorted;
  for (const RunResult& r : runs) sorted.push_back(&r);
  std::sort(sorted.begin(), sorted.end(), [](auto* a, auto* b) { return a->sigma_x < b->sigma_x; });
  const size_t k = sorted.size();
  out.groups.push_back(group_of(sorted, 0, k));
  if (k < 3) return out;
  size_t cut = 1;
  for (size_t i = 1; i < k; ++i)
    if (sorted[i]->sigma_x - sorted[i - 1]->sigma_x > sorted[cut]->sigma_x - sorted[cut - 1]->sigma_x)
      cut = i;
  SeedGroup lo = group_of(sorted, 0, cut), hi = group_of(sorted, cut, k);
  double ss = 0, se2 = 0;
  int dof = 0;
  auto add = [&](size_t a, size_t b, double mean) {
    if (b - a < 2) return;
    for (size_t i = a; i < b; ++i) ss += (sorted[i]->sigma_x - mean) * (sorted[i]->sigma_x - mean);
    dof += static_cast<int>(b - a) - 1;
  };
  add(0, cut, lo.sigma_x);
  add(cut, k, hi.sigma_x);
  for (const RunResult* r : sorted) se2 += r->sigma_x_stderr * r->sigma_x_stderr / static_cast<double>(k);
  if (dof == 0) return out;
  const double var = std::max(ss / dof, se2);
  const double se_gap =
      std::sqrt(var * (1.0 / static_cast<double>(cut) + 1.0 / static_cast<double>(k - cut)));
  out.threshold = t999(dof);
  const double gap = hi.sigma_x - lo.sigma_x;
  out.t = se_gap > 0 ? gap / se_gap : (gap > 0 ? INFINITY : 0.0);
  if (out.t > out.threshold) {
    out.split = true;
    out.groups = {lo, hi};
  }
  return out;
}

}  // namespace pdamp
