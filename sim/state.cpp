#include "sim/state.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <complex>
#include <numeric>
#include <random>

namespace pdamp {
namespace {

// Uniform double in [0, 1) from 53 random bits: the same on every standard library.
double uniform01(std::mt19937_64& rng) {
  return static_cast<double>(rng() >> 11) * 0x1.0p-53;
}

bool inside_cavity(ContainerShape shape, double dx, double dy, double dz, const Vec3& q, double r) {
  if (q.z() < r || q.z() > dz - r) return false;
  if (shape == ContainerShape::cylinder) {
    const double R = 0.5 * dx;
    const double ex = q.x() - R, ey = q.y() - R;
    return std::sqrt(ex * ex + ey * ey) <= R - r;
  }
  return q.x() >= r && q.x() <= dx - r && q.y() >= r && q.y() <= dy - r;
}

bool inside_cavity(const Model& m, const Vec3& q, double r) {
  return inside_cavity(m.shape, m.dx, m.dy, m.dz, q, r);
}

constexpr double kPlacementGap = 1.02;  // centres at least 2.04 r apart: no initial overlap

// The start's cubic lattice: sites 2.04 r apart that hold a particle of radius r inside the cavity.
std::vector<Vec3> lattice_sites(ContainerShape shape, double dx, double dy, double dz, double r) {
  std::vector<Vec3> sites;
  const double h = 2 * r * kPlacementGap;
  for (double z = r * kPlacementGap; z <= dz - r * kPlacementGap; z += h)
    for (double y = r * kPlacementGap; y <= dy - r * kPlacementGap; y += h)
      for (double x = r * kPlacementGap; x <= dx - r * kPlacementGap; x += h) {
        Vec3 q(x, y, z);
        if (inside_cavity(shape, dx, dy, dz, q, r * kPlacementGap)) sites.push_back(q);
      }
  return sites;
}

// Places one cavity's particles. Random sequential addition first; if the cavity is too full
// for that to succeed, random sites of a cubic lattice (the same seed gives the same sites).
std::vector<Vec3> place_cavity(const Model& m, int count, double r, std::mt19937_64& rng) {
  std::vector<Vec3> out;
  out.reserve(count);
  const double gap = kPlacementGap;
  const double d2 = (2 * r * gap) * (2 * r * gap);
  const long long max_tries = 2000LL * std::max(count, 1) + 10000;
  long long tries = 0;
  while (static_cast<int>(out.size()) < count && tries < max_tries) {
    ++tries;
    Vec3 q(r + (m.dx - 2 * r) * uniform01(rng), r + (m.dy - 2 * r) * uniform01(rng),
           r + (m.dz - 2 * r) * uniform01(rng));
    if (!inside_cavity(m, q, r * gap)) continue;
    bool ok = true;
    for (const Vec3& o : out)
      if ((o - q).squaredNorm() < d2) {
        ok = false;
        break;
      }
    if (ok) out.push_back(q);
  }
  if (static_cast<int>(out.size()) == count) return out;

  std::vector<Vec3> sites = lattice_sites(m.shape, m.dx, m.dy, m.dz, r);
  if (static_cast<int>(sites.size()) < count)
    throw DesignError(
        fmt::format("particles.count: {} particles of diameter {} m do not fit in the cavity "
                    "(at most {} on a lattice)",
                    count, 2 * r, sites.size()));
  // Fisher-Yates with our own uniform draw, so the order is library-independent.
  for (size_t i = sites.size() - 1; i > 0; --i) {
    size_t j = static_cast<size_t>(uniform01(rng) * static_cast<double>(i + 1));
    std::swap(sites[i], sites[std::min(j, i)]);
  }
  sites.resize(count);
  // Fill from the bottom up so a dense bed starts settled rather than suspended.
  std::sort(sites.begin(), sites.end(), [](const Vec3& a, const Vec3& b) { return a.z() < b.z(); });
  return sites;
}

}  // namespace

// Six for either shape: the slot is the Wall index, and a cylinder's floor and roof are 4 and 5
// (with three slots they would run into the next particle's episodes, and past the array for
// the last particle).
int wall_slots(const Model&) {
  return 6;
}

long lattice_capacity(ContainerShape shape, double dx, double dy, double dz, double r) {
  if (!(r > 0) || !(dx > 2 * r) || !(dy > 2 * r) || !(dz > 2 * r)) return 0;
  return static_cast<long>(lattice_sites(shape, dx, dy, dz, r).size());
}

void save_step(const Model& m, const State& s, StepSnapshot& out) {
  out.scalars = s;
  out.particles = s;
  out.wall_active = s.wall_active;
  out.open.clear();
  const int slots = wall_slots(m);
  for (int i = 0; i < m.n; ++i)
    if (s.wall_active[i])
      for (int k = 0; k < slots; ++k)
        if (s.wall_active[i] & (1u << k)) {
          const size_t at = static_cast<size_t>(i) * slots + k;
          out.open.emplace_back(at, s.wall[at]);
        }
}

void restore_step(const Model& m, const StepSnapshot& in, State& s) {
  static_cast<StateScalars&>(s) = in.scalars;
  static_cast<ParticleArrays&>(s) = in.particles;
  // An episode the step opened was inactive at the save (not in `open`, so cleared here); one
  // it closed was active (in `open`, so put back).
  const int slots = wall_slots(m);
  for (int i = 0; i < m.n; ++i)
    if (s.wall_active[i] != in.wall_active[i])
      for (int k = 0; k < slots; ++k) s.wall[static_cast<size_t>(i) * slots + k].active = false;
  s.wall_active = in.wall_active;
  for (const auto& [at, ep] : in.open) s.wall[at] = ep;
  std::fill(s.n_now.begin(), s.n_now.end(), 0);
}

State initial_state(const Model& m, std::uint64_t seed) {
  State s;
  s.p.resize(m.n);
  s.vel.assign(m.n, Vec3::Zero());
  s.spin.assign(m.n, Vec3::Zero());
  s.force.assign(m.n, Vec3::Zero());
  s.torque.assign(m.n, Vec3::Zero());
  s.wall.assign(static_cast<size_t>(m.n) * wall_slots(m), WallEpisode{});
  s.wall_active.assign(m.n, 0);
  s.partners_before.assign(static_cast<size_t>(m.n) * State::kPartners, -1);
  s.partners_now.assign(static_cast<size_t>(m.n) * State::kPartners, -1);
  s.n_before.assign(m.n, 0);
  s.n_now.assign(m.n, 0);
  std::mt19937_64 rng(seed);
  const int per_unit = m.units > 0 ? m.n / m.units : 0;
  for (int u = 0; u < m.units; ++u) {
    if (per_unit == 0) break;
    std::vector<Vec3> q = place_cavity(m, per_unit, m.r_max, rng);
    for (int i = 0; i < per_unit; ++i) s.p[u * per_unit + i] = q[i];
  }
  if (m.start_on_orbit && !m.fixed) {
    // The bare structure's steady state under the base motion u = a sin(w t), at t = 0:
    // x = Im(X), v = w Re(X), X = a (k + i c w) / (k - M w^2 + i c w) (docs/model.md section 1).
    const double w = m.omega;
    const std::complex<double> X = m.a * std::complex<double>(m.k, m.c_orbit * w) /
                                   std::complex<double>(m.k - m.M * w * w, m.c_orbit * w);
    s.x = X.imag();
    s.v = w * X.real();
    for (int i = 0; i < m.n; ++i) {  // placed in the container, moving with it
      s.p[i].x() += s.x;
      s.vel[i].x() = s.v;
    }
  }
  return s;
}

double stored_energy(const Model& m, const State& s) {
  double e = 0.5 * m.M * s.v * s.v;
  const double u = m.a * std::sin(m.omega * s.t);
  e += 0.5 * m.k * (u - s.x) * (u - s.x);
  for (int i = 0; i < m.n; ++i) {
    e += 0.5 * m.mass[i] * s.vel[i].squaredNorm();
    e += 0.5 / m.inv_inertia[i] * s.spin[i].squaredNorm();
    e += m.mass[i] * m.g * s.p[i].z();
  }
  // Contact springs.
  auto spring = [](double k, double delta) { return delta > 0 ? 0.5 * k * delta * delta : 0.0; };
  for (int i = 0; i < m.n; ++i) {
    const Vec3& q = s.p[i];
    const double r = m.radius[i];
    const double lx = q.x() - s.x;
    e += spring(m.k_wall, r - q.z()) + spring(m.k_wall, q.z() + r - m.dz);
    if (m.shape == ContainerShape::box) {
      e += spring(m.k_wall, r - lx) + spring(m.k_wall, lx + r - m.dx);
      e += spring(m.k_wall, r - q.y()) + spring(m.k_wall, q.y() + r - m.dy);
    } else {
      const double R = 0.5 * m.dx;
      const double rho = std::hypot(lx - R, q.y() - R);
      e += spring(m.k_wall, rho + r - R);
    }
    for (int j = i + 1; j < m.n; ++j) {
      if (m.unit[j] != m.unit[i]) continue;
      e += spring(m.k_part, r + m.radius[j] - (s.p[j] - q).norm());
    }
  }
  return e;
}

}  // namespace pdamp
