#include "sim/free_flight.h"

#include <algorithm>
#include <cmath>
#include <limits>

namespace pdamp {
namespace {

// A flight shorter than this does not pay for its plan (about one force evaluation).
constexpr std::int64_t kMinSteps = 4;

// The longest time tau with speed tau + accel tau^2 / 2 <= gap (0 when the gap is closed).
double reach_time(double speed, double accel, double gap) {
  if (!(gap > 0)) return 0;
  if (accel <= 0) return speed > 0 ? gap / speed : std::numeric_limits<double>::infinity();
  return 2 * gap / (speed + std::sqrt(speed * speed + 2 * accel * gap));  // no cancellation
}

double norm1(const Vec3& v) {
  return std::fabs(v.x()) + std::fabs(v.y()) + std::fabs(v.z());
}

}  // namespace

bool FreeFlight::over(const Model& m, const State& s, std::int64_t done) const {
  // Where the next step will put the structure: the leapfrog's kick with the force just
  // evaluated, then the drift (s.v is half a step behind). An estimate from s.v alone falls
  // short by dt^2 |x''|, more than the margin when the container turns near a slow particle.
  const double a = m.fixed ? 0.0 : (s.fbase + s.fx) / m.M;
  const double x_next = s.x + m.dt * (s.v + m.dt * a);
  const double departure = x_next - x0 - v0 * (static_cast<double>(done + 1) * m.dt);
  return std::fabs(departure) > slack;
}

FreeFlight plan_free_flight(const Model& m, const State& s, const GridScratch& grid, std::int64_t max_steps) {
  FreeFlight ff;
  if (!m.free_flight || s.contacts != 0 || max_steps < kMinSteps) return ff;
  const bool list = m.pairs == PairSearch::list;
  if (list && (!grid.built || grid.p_built.size() != static_cast<size_t>(m.n))) return ff;
  const double dt = m.dt, h = 0.5 * dt;
  const double a_struct = m.fixed ? 0.0 : (s.fbase + s.fx) / m.M;
  ff.x0 = s.x;
  ff.v0 = s.v + h * a_struct;  // the structure's velocity at s.t (s.v is half a step behind)
  const double floor_time = kMinSteps * dt;
  double T = static_cast<double>(max_steps) * dt;
  // Every gap keeps a margin of one step's travel, so the first step of any contact is a full
  // one: its onset weight (forces.cpp) is then exactly what the fixed step would give.
  auto margin = [&](const Vec3& v, double r) { return dt * (norm1(v) + std::fabs(ff.v0)) + 1e-9 * r; };
  auto velocity = [&](int i) { return Vec3(s.vel[i] + (h * m.inv_mass[i]) * s.force[i]); };
  for (int i = 0; i < m.n && T >= floor_time; ++i) {
    const Vec3 a = m.inv_mass[i] * s.force[i];
    const Vec3 v = velocity(i);
    const Vec3& q = s.p[i];
    const double r = m.radius[i], gap = margin(v, r);
    const double ax = std::fabs(a.x()), ay = std::fabs(a.y()), az = std::fabs(a.z());
    T = std::min(T, reach_time(std::fabs(v.z()), az, q.z() - r - gap));
    T = std::min(T, reach_time(std::fabs(v.z()), az, m.dz - r - q.z() - gap));
    T = std::min(T, reach_time(std::fabs(v.y()), ay, q.y() - r - gap));
    T = std::min(T, reach_time(std::fabs(v.y()), ay, m.dy - r - q.y() - gap));
    const double lx = q.x() - s.x, wx = std::fabs(v.x() - ff.v0);
    T = std::min(T, reach_time(wx, ax, 0.5 * (lx - r - gap)));
    T = std::min(T, reach_time(wx, ax, 0.5 * (m.dx - r - lx - gap)));
    if (list)
      T = std::min(T, reach_time(v.norm(), a.norm(), 0.5 * m.skin - (q - grid.p_built[i]).norm() - gap));
  }
  auto pair_time = [&](int i, int j) {
    const Vec3 d = s.p[j] - s.p[i];
    const Vec3 w = velocity(j) - velocity(i);
    const Vec3 b = m.inv_mass[j] * s.force[j] - m.inv_mass[i] * s.force[i];
    const double rs = m.radius[i] + m.radius[j];
    return reach_time(w.norm(), b.norm(), d.norm() - rs - dt * w.norm() - 1e-9 * rs);
  };
  if (list) {
    for (size_t a = 0; a < grid.list.size() && T >= floor_time; ++a)
      T = std::min(T, pair_time(grid.list[a].first, grid.list[a].second));
  } else if (m.pairs == PairSearch::brute) {
    const int per = m.n / m.units;
    for (int i = 0; i < m.n && T >= floor_time; ++i)
      for (int j = i + 1; j < (m.unit[i] + 1) * per; ++j) T = std::min(T, pair_time(i, j));
  }
  if (T < floor_time) return ff;
  // Whole steps, one fewer than the bound allows (rounding of T / dt).
  const std::int64_t steps = std::min(max_steps, static_cast<std::int64_t>(T / dt) - 1);
  if (steps < kMinSteps) return ff;
  const double Ts = static_cast<double>(steps) * dt;
  double slack = std::numeric_limits<double>::infinity();
  for (int i = 0; i < m.n; ++i) {
    const Vec3 a = m.inv_mass[i] * s.force[i];
    const Vec3 v = velocity(i);
    const double r = m.radius[i], gap = margin(v, r), lx = s.p[i].x() - s.x;
    const double travel = std::fabs(v.x() - ff.v0) * Ts + 0.5 * std::fabs(a.x()) * Ts * Ts;
    slack = std::min({slack, lx - r - gap - travel, m.dx - r - lx - gap - travel});
  }
  if (!(slack > 0)) return ff;
  ff.slack = slack;
  if (ff.over(m, s, 0)) return FreeFlight{};  // the first step would already use the slack up
  ff.steps = steps;
  return ff;
}

void fly_particles(const Model& m, State& s, std::int64_t steps) {
  // K leapfrog steps under a constant acceleration a: v' = v + K dt a, and
  // p' = p + K dt v + dt^2 a (1 + 2 + ... + K).
  const double K = static_cast<double>(steps), dt = m.dt;
  const double c1 = K * dt, c2 = 0.5 * dt * dt * K * (K + 1);
  for (int i = 0; i < m.n; ++i) {
    const Vec3 a = m.inv_mass[i] * s.force[i];
    s.p[i] += c1 * s.vel[i] + c2 * a;
    s.vel[i] += c1 * a;
  }
}

}  // namespace pdamp
