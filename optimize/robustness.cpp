#include "optimize/robustness.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>

namespace pdamp::opt {
namespace {

// A line through the optimum in one coordinate x, scanned in u = x or u = log x.
struct Line {
  double x0 = 0, lo = 0, hi = 0;
  bool log = false;
  std::function<DesignPoint(double x)> point;
  std::function<bool(const Evaluation&, double& x)> on_line;  // x of an evaluation on the line
  double u(double x) const { return log ? std::log(x) : x; }
  double x(double u) const { return log ? std::exp(u) : u; }
};

Margin scan(Objective& obj, const Evaluation& opt, const Line& line, double tolerance, double step_u,
            double res_u, const ScanLimits& lim, const char* phase) {
  Margin m;
  m.tolerance = tolerance;
  m.threshold = opt.ratio * (1 + tolerance);
  const double u0 = line.u(line.x0), ulo = line.u(line.lo), uhi = line.u(line.hi);
  std::map<double, const Evaluation*> pts;  // u -> evaluation
  for (const Evaluation* e : obj.evaluations()) {
    double x = 0;
    if (line.on_line(*e, x) && x > 0) pts[line.u(x)] = e;
  }
  pts[u0] = &opt;

  double edge[2] = {u0, u0};
  std::string ends[2] = {"limit", "limit"};
  double widths[2] = {0, 0};
  bool bracketed[2] = {false, false};
  for (int side = 0; side < 2; ++side) {
    const double dir = side == 0 ? -1 : 1;
    // No cap (0): each side ends on its own, bisected to the resolution or at the range's end.
    const int cap = lim.max_evals > 0 ? lim.max_evals : std::numeric_limits<int>::max();
    const int budget = side == 0 && lim.max_evals > 0 ? (cap + 1) / 2 : cap;
    int stepped = 0;
    for (;;) {
      // The nearest point outside the tolerance on this side; the farthest inside nearer than it.
      bool have_out = false;
      double inside = u0, inside_r = opt.ratio, outside = 0, outside_r = 0;
      double inside_se = opt.ratio_stderr, outside_se = 0;
      std::vector<std::pair<double, const Evaluation*>> side_pts;
      for (const auto& [u, e] : pts)
        if ((u - u0) * dir > 0) side_pts.push_back({u, e});
      std::sort(side_pts.begin(), side_pts.end(), [&](const auto& a, const auto& b) {
        return std::fabs(a.first - u0) < std::fabs(b.first - u0);
      });
      for (const auto& [u, e] : side_pts) {
        if (e->ratio > m.threshold) {
          have_out = true;
          outside = u;
          outside_r = e->ratio;
          outside_se = e->ratio_stderr;
          break;
        }
        inside = u;
        inside_r = e->ratio;
        inside_se = e->ratio_stderr;
      }
      // Ends this side: the crossing interpolated when bracketed, else the last point inside.
      auto close = [&](const char* why) {
        bracketed[side] = have_out;
        ends[side] = have_out ? (std::string(why) == "budget" ? "coarse" : "bracketed") : why;
        widths[side] = have_out ? std::fabs(line.x(outside) - line.x(inside)) : 0;
        if (have_out) {
          const double t = outside_r > inside_r ? (m.threshold - inside_r) / (outside_r - inside_r) : 0.5;
          edge[side] = inside + std::clamp(t, 0.0, 1.0) * (outside - inside);
        } else {
          edge[side] = inside;
        }
      };
      double next = 0;
      if (have_out) {
        // Bisected far enough: to the resolution, or until the bracket's two readings differ by
        // no more than two standard errors of their difference, where a reading between them
        // would fall inside or outside by the seeds' noise and not by the design.
        const double resolved = 2 * std::hypot(inside_se, outside_se);
        if (std::fabs(outside - inside) <= res_u || outside_r - inside_r <= resolved) {
          close("bracketed");
          break;
        }
        next = 0.5 * (inside + outside);
      } else {
        const double limit = side == 0 ? ulo : uhi;
        if (std::fabs(inside - limit) <= 1e-12 * (1 + std::fabs(limit))) {
          close("limit");
          break;
        }
        next = inside + dir * step_u * std::pow(1.5, stepped++);
        next = side == 0 ? std::max(next, ulo) : std::min(next, uhi);
      }
      const DesignPoint p = obj.rounded(line.point(line.x(next)));
      if (obj.cached(p) || !obj.placeable(p)) {  // nothing new to learn there
        close("limit");
        break;
      }
      const bool out_of_time =
          std::chrono::steady_clock::now() + std::chrono::duration<double>(obj.mean_evaluation_seconds()) >
          lim.deadline;
      if (m.evaluations >= budget || out_of_time) {
        m.truncated = m.truncated || out_of_time;
        close("budget");
        break;
      }
      const Evaluation& e = obj.evaluate(p);
      ++m.evaluations;
      if (lim.on_eval) lim.on_eval(e, phase);
      double x = 0;
      if (!line.on_line(e, x)) x = line.x(next);
      pts[line.u(x)] = &e;
    }
  }
  m.low = line.x(edge[0]);
  m.high = line.x(edge[1]);
  m.low_end = ends[0];
  m.high_end = ends[1];
  m.low_width = widths[0];
  m.high_width = widths[1];
  m.low_bracketed = bracketed[0];
  m.high_bracketed = bracketed[1];
  if (bracketed[0] && bracketed[1])
    m.steeper = (u0 - edge[0]) < (edge[1] - u0) ? "low" : "high";
  else if (bracketed[0])
    m.steeper = "low";
  else if (bracketed[1])
    m.steeper = "high";
  for (const auto& [u, e] : pts)
    m.points.push_back({line.x(u), e->ratio, e->ratio_stderr, e->ratio <= m.threshold});
  return m;
}

}  // namespace

Margin clearance_margin(Objective& obj, const Evaluation& opt, double length_lo, double length_hi,
                        double tolerance, double step, double resolution, const ScanLimits& lim) {
  const DesignPoint o = opt.point;
  Line line;
  line.x0 = o.clearance();
  line.lo = std::max(length_lo - o.diameter, 1e-3 * o.diameter);
  line.hi = std::max(length_hi - o.diameter, line.x0);
  line.lo = std::min(line.lo, line.x0);
  line.point = [o](double c) {
    DesignPoint p = o;
    p.length = c + o.diameter;
    return p;
  };
  line.on_line = [o](const Evaluation& e, double& x) {
    const DesignPoint& p = e.point;
    if (p.count != o.count || p.diameter != o.diameter || p.density != o.density ||
        p.amplitude != o.amplitude)
      return false;
    x = p.clearance();
    return true;
  };
  return scan(obj, opt, line, tolerance, step, resolution, lim, "clearance");
}

Margin amplitude_margin(Objective& obj, const Evaluation& opt, double tolerance, double factor,
                        const ScanLimits& lim) {
  const DesignPoint o = opt.point;
  Line line;
  line.log = true;
  line.x0 = 1;
  line.lo = std::pow(factor, -4);
  line.hi = std::pow(factor, 4);
  line.point = [o](double f) {
    DesignPoint p = o;
    p.amplitude = o.amplitude * f;
    return p;
  };
  line.on_line = [o](const Evaluation& e, double& x) {
    const DesignPoint& p = e.point;
    if (p.count != o.count || p.diameter != o.diameter || p.density != o.density || p.length != o.length)
      return false;
    x = p.amplitude / o.amplitude;
    return true;
  };
  // Bisect down to a factor of about 1.1 between the last point inside and the first outside.
  return scan(obj, opt, line, tolerance, std::log(factor), std::log(1.1), lim, "amplitude");
}

}  // namespace pdamp::opt
