#include "optimize/search.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <exception>
#include <limits>
#include <nlopt.hpp>
#include <stdexcept>

namespace pdamp::opt {
namespace {

using Clock = std::chrono::steady_clock;

const char* result_name(nlopt::result r) {
  switch (r) {
    case nlopt::SUCCESS:
      return "success";
    case nlopt::STOPVAL_REACHED:
      return "stopval reached";
    case nlopt::FTOL_REACHED:
      return "ftol reached";
    case nlopt::XTOL_REACHED:
      return "xtol reached";
    case nlopt::MAXEVAL_REACHED:
      return "maxeval reached";
    case nlopt::MAXTIME_REACHED:
      return "maxtime reached";
    default:
      return "other";
  }
}

// The state of one minimisation, shared by the NLopt callbacks.
struct Run {
  Run(const Problem& p_, const Limits& lim_, const std::function<void(const Step&)>& on_step_)
      : p(p_), lim(lim_), on_step(on_step_) {}
  const Problem& p;
  const Limits& lim;
  const std::function<void(const Step&)>& on_step;
  std::vector<int> free;     // indices of the variables that are not fixed
  std::vector<double> full;  // a full-length point, fixed variables filled in
  Outcome out;
  double best = std::numeric_limits<double>::infinity(), best_se = 0;
  double worst = -std::numeric_limits<double>::infinity();
  int since_improvement = 0;
  bool grid = false;  // a dense scan does not stall
  std::exception_ptr error;

  std::vector<double> expand(const std::vector<double>& y) {
    std::vector<double> x = full;
    for (size_t k = 0; k < free.size(); ++k)
      x[free[k]] = std::clamp(y[k], p.lower[free[k]], p.upper[free[k]]);
    return x;
  }
  double violation(const std::vector<double>& x) const {
    double v = 0;
    for (const auto& c : p.constraints) v += std::max(0.0, c(x));
    return v;
  }
  // Sets out.stop_reason when a limit of ours is reached.
  bool limit_reached() {
    if (!out.stop_reason.empty()) return true;
    if (lim.stop && lim.stop->load())
      out.stop_reason = "stopped by signal";
    else if (out.evaluations >= lim.max_evals)
      out.stop_reason = fmt::format("max_evals ({}) reached", lim.max_evals);
    else if (Clock::now() >= lim.deadline)
      out.stop_reason = "time limit reached";
    else if (lim.stall > 0 && !grid && since_improvement >= lim.stall)
      out.stop_reason = fmt::format("no improvement beyond {} standard error(s) in {} evaluations",
                                    lim.noise_factor, lim.stall);
    return !out.stop_reason.empty();
  }
  // The value NLopt sees at x (full length). Throws nlopt::forced_stop to end the search.
  double value(const std::vector<double>& x) {
    if (limit_reached()) throw nlopt::forced_stop();
    ++out.proposals;
    const double v = violation(x);
    if (v > 0) return (out.found ? worst + 1 : 1e6) + 10 * v;
    if (p.buildable && !p.buildable(x)) {
      ++out.unbuildable;
      return (out.found ? worst + 1 : 1e6) + 10;
    }
    Sample s;
    try {
      s = p.f(x);
    } catch (...) {
      error = std::current_exception();
      out.stop_reason = "the objective failed";
      throw nlopt::forced_stop();
    }
    ++out.calls;
    if (s.fresh) ++out.evaluations;
    if (!std::isfinite(s.value)) s.value = std::numeric_limits<double>::max();
    if (!out.found || s.value < best) {
      const bool real = !out.found || s.value < best - lim.noise_factor * std::hypot(s.se, best_se);
      if (real)
        since_improvement = 0;
      else if (s.fresh)
        ++since_improvement;
      best = s.value;
      best_se = s.se;
      out.x = x;
      out.f = s;
      out.found = true;
    } else if (s.fresh) {
      ++since_improvement;
    }
    worst = std::max(worst, s.value);
    Step st{x, s, true, best};
    out.history.push_back(st);
    if (on_step) on_step(st);
    return s.value;
  }
};

double nlopt_objective(const std::vector<double>& y, std::vector<double>& /*grad*/, void* data) {
  Run& r = *static_cast<Run*>(data);
  return r.value(r.expand(y));
}

struct ConstraintData {
  Run* run;
  int index;
};
double nlopt_constraint(const std::vector<double>& y, std::vector<double>& /*grad*/, void* data) {
  auto* c = static_cast<ConstraintData*>(data);
  return c->run->p.constraints[c->index](c->run->expand(y));
}

void grid_scan(Run& r) {
  const int n = static_cast<int>(r.free.size());
  const int per_axis =
      n == 1 ? r.lim.max_evals
             : std::max(2, static_cast<int>(std::floor(std::pow(r.lim.max_evals, 1.0 / n) + 1e-9)));
  std::vector<int> idx(n, 0);
  for (;;) {
    std::vector<double> y(n);
    for (int k = 0; k < n; ++k) {
      const int i = r.free[k];
      y[k] = per_axis == 1 ? 0.5 * (r.p.lower[i] + r.p.upper[i])
                           : r.p.lower[i] + (r.p.upper[i] - r.p.lower[i]) * idx[k] / (per_axis - 1);
    }
    r.value(r.expand(y));  // throws forced_stop at a limit
    int k = 0;
    while (k < n && ++idx[k] == per_axis) idx[k++] = 0;
    if (k == n) break;
  }
  r.out.stop_reason = fmt::format("grid of {} point(s) per variable done", per_axis);
}

}  // namespace

Outcome minimize(const Problem& p, Algorithm a, const Limits& lim,
                 const std::function<void(const Step&)>& on_step) {
  const size_t n = p.lower.size();
  if (p.upper.size() != n || p.start.size() != n || (!p.step.empty() && p.step.size() != n) ||
      (!p.xtol.empty() && p.xtol.size() != n))
    throw std::invalid_argument("minimize: bounds, start, step and xtol must have the same length");
  if (!p.f) throw std::invalid_argument("minimize: no objective");
  Run r(p, lim, on_step);
  r.full.resize(n);
  for (size_t i = 0; i < n; ++i) {
    if (!(p.lower[i] <= p.upper[i]))
      throw std::invalid_argument(fmt::format("minimize: empty bounds for variable {}", i));
    r.full[i] = std::clamp(p.start[i], p.lower[i], p.upper[i]);
    if (p.upper[i] > p.lower[i]) r.free.push_back(static_cast<int>(i));
  }
  std::vector<double> y;
  for (int i : r.free) y.push_back(r.full[i]);
  std::vector<double> first_step = p.step;

  try {
    if (r.free.empty()) {
      r.value(r.full);
      r.out.stop_reason = "nothing to search: every variable is fixed";
    } else if (a == Algorithm::grid) {
      r.grid = true;
      grid_scan(r);
    } else {
      if (lim.presample > 0) {
        // Coarse start along the first free variable; then the local search from the best.
        const int i0 = r.free[0];
        const double cell = (p.upper[i0] - p.lower[i0]) / lim.presample;
        for (int k = 0; k < lim.presample; ++k) {
          std::vector<double> x = r.full;
          x[i0] = p.lower[i0] + (k + 0.5) * cell;
          r.value(x);  // throws forced_stop at a limit
        }
        if (r.out.found)
          for (size_t k = 0; k < r.free.size(); ++k) y[k] = r.out.x[r.free[k]];
        if (first_step.empty()) first_step.assign(n, 0.0);
        first_step[i0] = 0.5 * cell;
        r.since_improvement = 0;
      }
      nlopt::opt o(a == Algorithm::cobyla ? nlopt::LN_COBYLA : nlopt::LN_SBPLX,
                   static_cast<unsigned>(y.size()));
      std::vector<double> lo, hi, step, xtol;
      for (int i : r.free) {
        const double box = p.upper[i] - p.lower[i];
        lo.push_back(p.lower[i]);
        hi.push_back(p.upper[i]);
        step.push_back(first_step.empty() || !(first_step[i] > 0) ? 0.25 * box
                                                                  : std::min(first_step[i], box));
        xtol.push_back(p.xtol.empty() || !(p.xtol[i] > 0) ? 1e-4 * box : p.xtol[i]);
      }
      o.set_lower_bounds(lo);
      o.set_upper_bounds(hi);
      o.set_min_objective(nlopt_objective, &r);
      std::vector<ConstraintData> cdata;
      cdata.reserve(p.constraints.size());
      if (a == Algorithm::cobyla)
        for (size_t k = 0; k < p.constraints.size(); ++k) {
          cdata.push_back({&r, static_cast<int>(k)});
          o.add_inequality_constraint(nlopt_constraint, &cdata.back(), 0.0);
        }
      o.set_initial_step(step);
      o.set_xtol_abs(xtol);
      // A backstop only: our own counters stop the search first.
      o.set_maxeval(std::max(100, 50 * lim.max_evals));
      double fy = 0;
      const nlopt::result res = o.optimize(y, fy);
      r.out.nlopt_result = result_name(res);
      if (r.out.stop_reason.empty())
        r.out.stop_reason = fmt::format("converged (NLopt: {})", result_name(res));
    }
  } catch (const nlopt::forced_stop&) {
    if (r.out.nlopt_result.empty()) r.out.nlopt_result = "forced stop";
  } catch (const nlopt::roundoff_limited&) {
    r.out.nlopt_result = "roundoff limited";
    if (r.out.stop_reason.empty()) r.out.stop_reason = "converged (NLopt: roundoff limited)";
  }
  if (r.error) std::rethrow_exception(r.error);
  return r.out;
}

}  // namespace pdamp::opt
