#include "optimize/trade.h"

#include <fmt/format.h>

#include <algorithm>
#include <chrono>
#include <cmath>

namespace pdamp::opt {

TradeResult trade_study(const Design& d, const std::vector<double>& mass_ratios,
                        const std::function<SearchSpec(double mu)>& spec_for, const RunOptions& o,
                        const std::function<void(double mu, int k, int n)>& on_start) {
  const auto t0 = std::chrono::steady_clock::now();
  std::vector<double> mus = mass_ratios;
  std::sort(mus.begin(), mus.end());
  mus.erase(std::unique(mus.begin(), mus.end()), mus.end());
  std::vector<SearchSpec> specs;
  for (double mu : mus) specs.push_back(spec_for(mu));  // every error before any work

  TradeResult t;
  RunOptions ro = o;
  for (size_t k = 0; k < mus.size(); ++k) {
    if (on_start) on_start(mus[k], static_cast<int>(k), static_cast<int>(mus.size()));
    TradeRow row;
    row.mass_ratio = mus[k];
    row.result = optimize_design(d, specs[k], ro);
    if (row.result.found) {
      // The next mass ratio starts from this optimum's normalised clearance (Figure 12(b): the
      // optimum is mostly a matter of (dx - d) / sigma_x0).
      ro.start_clearance = row.result.best.gap_clearance;
    }
    t.rows.push_back(std::move(row));
    if (o.stop && o.stop->load()) break;
  }

  // Diminishing returns: the fall of R per unit mass ratio, against the steepest so far.
  double steepest = 0;
  for (size_t k = 1; k < t.rows.size(); ++k) {
    TradeRow& r = t.rows[k];
    const TradeRow& p = t.rows[k - 1];
    if (!r.result.found || !p.result.found) continue;
    const double drop = p.result.best.eval.ratio - r.result.best.eval.ratio;
    const double se = std::hypot(p.result.best.eval.ratio_stderr, r.result.best.eval.ratio_stderr);
    r.gain_per_mass = drop / (r.mass_ratio - p.mass_ratio);
    steepest = std::max(steepest, r.gain_per_mass);
    if (drop <= 2 * se || r.gain_per_mass < 0.3 * steepest) {
      r.diminishing = true;
      t.warnings.push_back(fmt::format(
          "from mu = {:.4g} to {:.4g} R falls only from {:.4f} to {:.4f} ({}): a larger mass buys little",
          p.mass_ratio, r.mass_ratio, p.result.best.eval.ratio, r.result.best.eval.ratio,
          drop <= 2 * se
              ? "within the noise"
              : fmt::format("{:.2f} per unit mu, against {:.2f} at best", r.gain_per_mass, steepest)));
    }
  }
  t.wall_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return t;
}

}  // namespace pdamp::opt
