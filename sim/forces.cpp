#include "sim/forces.h"

#include <algorithm>
#include <cmath>

namespace pdamp {
namespace {

// Weight of the dashpot over the steps around a contact's onset and end (velocity Verlet).
//
// Verlet applies the force evaluated at t_n as the impulse over [t_n - dt/2, t_n + dt/2]. The
// spring force is continuous at the onset and the end (delta = 0), but the dashpot jumps
// between 0 and c delta', so each step of a contact must carry the dashpot for the part of its
// window the contact covers. `gained` is the overlap gained over the step that led to t_n,
// delta_n - delta_{n-1} = delta'(t_n - dt/2) dt: exact for a plane wall (Verlet drifts with the
// half-step velocities), to O(dt^2 / distance) for a pair. Both rules look back, so they are
// decided from what did happen, not from a prediction:
// - onset: the first step in contact has delta_{n-1} <= 0, i.e. 0 < theta = delta / gained <= 1;
//   the contact began theta dt before t_n and the dashpot is due for (theta + 1/2) dt (for
//   theta > 1/2 this includes the part of the previous window that step could not see).
//   Later steps, and any separating contact, get weight 1.
// - end: the first step out of contact (delta_n <= 0 < delta_{n-1}) settles the account of the
//   last one: the contact ended phi dt after t_{n-1}, phi = delta_{n-1} / (delta_{n-1} -
//   delta_n), so the dashpot owed for [t_{n-1} + dt/2, t_end] (negative when phi < 1/2: the
//   last step's full weight overran the end) is applied now with weight phi - 1/2 and the
//   delta' of the step just taken, centred on t_{n-1} + dt/2: the tail's error is then
//   (phi - 1/2)^2 c delta'' dt^2, continuous in phi. See dashpot_tail.
// Without them the returned restitution depends on where the onset and end fall between two
// steps by about 2 zeta omega dt (3 % at e = 0.3 and 50 steps per contact); with them the
// total dashpot time is exact and the error second order. Predicting the end from the current
// approach speed instead fails within a band of end phases about 0.04 step wide, where the
// prediction and the next step disagree and half a step of damping is counted twice or lost
// (-2.5 % at e = 0.3). A boundary within rounding of a step (|delta| ~ 1e-12 of the
// travel, which only hand-placed scenes hit) is still a coin toss between the two sides.
inline double dashpot_weight(double delta, double gained) {
  if (delta > gained) return 1.0;
  return delta / gained + 0.5;
}

// The weight phi - 1/2 of a contact's first step out (delta <= 0), or 0 if it was not in
// contact one step ago either.
inline double dashpot_tail(double delta, double gained) {
  const double before = delta - gained;  // delta_{n-1}
  if (before <= 0) return 0.0;
  return before / (before - delta) - 0.5;
}

// Regularised Coulomb friction (paper Eq. 5): F_t = -min(mu |F_n|, gamma |v_t|) v_t / |v_t|.
//
// The sign function is replaced near v_t = 0 by a tangential dashpot gamma = m_t / (s dt),
// m_t the effective mass of the contact point's tangential motion (m / 3.5 for a sphere, whose
// contact point also moves by spin: 1/m + r^2/I = 3.5/m), s = Model::friction_steps. The dashpot
// stops a slip within about s steps, so a particle on a moving floor sticks (no chatter: the
// dashpot's rate gamma dt / m_t = 1/s is well inside the explicit schemes' stability limit
// even with several contacts per particle), and its residual creep is the force it transmits
// over gamma, a few micrometres per cycle back and forth with no drift. A fixed small v_eps
// instead would make the slope mu |F_n| / v_eps grow with the impact force and blow up.
//
// The contact arithmetic is written on P3, three plain doubles, not on Eigen's Vector3d: there
// the temporaries (a - Vec3(V, 0, 0), a normal built at the call) go through the stack as
// scalars and are read back at once as packets, which stalls on store forwarding (perf puts
// half of a wall contact's time on baseline-16 on those loads). Plain scalars stay in registers.
struct P3 {
  double x, y, z;
};
inline P3 p3(const Vec3& v) {
  return {v.x(), v.y(), v.z()};
}
inline P3 operator+(P3 a, P3 b) {
  return {a.x + b.x, a.y + b.y, a.z + b.z};
}
inline P3 operator-(P3 a, P3 b) {
  return {a.x - b.x, a.y - b.y, a.z - b.z};
}
inline P3 operator*(double k, P3 a) {
  return {k * a.x, k * a.y, k * a.z};
}
inline P3 operator/(P3 a, double k) {
  return {a.x / k, a.y / k, a.z / k};
}
inline double dot(P3 a, P3 b) {
  return a.x * b.x + a.y * b.y + a.z * b.z;
}
inline P3 cross(P3 a, P3 b) {
  return {a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x};
}
inline void add_to(Vec3& v, P3 a) {
  v.x() += a.x;
  v.y() += a.y;
  v.z() += a.z;
}
inline void subtract_from(Vec3& v, P3 a) {
  v.x() -= a.x;
  v.y() -= a.y;
  v.z() -= a.z;
}
// a - (vx, 0, 0): a velocity relative to the container.
inline P3 minus_x(const Vec3& a, double vx) {
  return {a.x() - vx, a.y(), a.z()};
}

inline P3 friction_force(P3 vt, double fn_abs, double mu, double gamma) {
  const double s = std::sqrt(dot(vt, vt));
  if (s == 0) return {0, 0, 0};
  const double f = std::min(mu * fn_abs, gamma * s);
  return (-f / s) * vt;
}

// The planes' normals, as constants in memory.
const Vec3 kUp(0, 0, 1), kDown(0, 0, -1), kPlusX(1, 0, 0), kMinusX(-1, 0, 0), kPlusY(0, 1, 0),
    kMinusY(0, -1, 0);

// The contact loops. Every constant the loops read is copied in by value, so that writes to
// the force arrays cannot alias it and the compiler keeps it in a register.
struct Kernel {
  Kernel(const Model& m, const Config& c, ForceOut& out, Tracker* t)
      : track(t),
        dt_weight(m.onset_correction ? m.dt : 0.0),
        gamma_scale(1.0 / (m.friction_steps * m.dt)),
        slots(wall_slots(m)),
        box(m.shape == ContainerShape::box),
        wall_friction(m.wall_friction),
        part_friction(m.part_friction),
        // clang-format off
        dx(m.dx), dy(m.dy), dz(m.dz), X(c.x), V(c.v), V_damp(c.v_damp),
        k_wall(m.k_wall), k_part(m.k_part), mu_wall(m.mu_wall), mu_part(m.mu_part), zeta_part(m.zeta_part),
        radius(m.radius.data()), mass(m.mass.data()), wall_damping(m.wall_damping.data()),
        p(c.p), vel(c.vel), spin(c.spin), vel_damp(c.vel_damp), spin_damp(c.spin_damp), force(out.force),
        torque(out.torque) {}
  // clang-format on

  Tracker* track;
  const double dt_weight;    // 0: no onset correction
  const double gamma_scale;  // 1 / (friction_steps dt)
  const int slots;           // wall slots per particle
  const bool box, wall_friction, part_friction;
  const double dx, dy, dz, X, V, V_damp;
  const double k_wall, k_part, mu_wall, mu_part, zeta_part;
  const double* radius;
  const double* mass;
  const double* wall_damping;
  const Vec3* p;
  const Vec3* vel;
  const Vec3* spin;
  const Vec3* vel_damp;
  const Vec3* spin_damp;
  Vec3* force;
  Vec3* torque;
  double fx = 0;
  Powers power;
  int contacts = 0;

  // One particle-wall contact. n_w points from the wall into the cavity; delta > 0.
  // slot: the wall slot for episode tracking.
  void wall(int i, const Vec3& n_w, double delta, int local, bool x_wall) {
    const P3 n = p3(n_w);
    const P3 w = minus_x(vel[i], V);  // particle velocity relative to the wall
    const P3 w_damp = minus_x(vel_damp[i], V_damp);
    const double ddelta = -dot(w_damp, n);
    const double wgt = dt_weight > 0 ? dashpot_weight(delta, -dot(w, n) * dt_weight) : 1.0;
    const double cd = wall_damping[i] * wgt;
    const double fn = k_wall * delta + cd * ddelta;
    ++contacts;
    P3 f = fn * n;
    power.contact_damping += cd * ddelta * ddelta;
    if (wall_friction) {
      const P3 arm = -radius[i] * n;
      const P3 cp = w + cross(p3(spin[i]), arm);
      const P3 vt = cp - dot(cp, n) * n;
      const P3 ft = friction_force(vt, std::fabs(fn), mu_wall, mass[i] / 3.5 * gamma_scale);
      f = f + ft;
      add_to(torque[i], cross(arm, ft));
      // The power at the predicted velocities (see Config): with the half-step slip the ledger
      // would lag by dt/2, a first-order error of dt / (2 T_contact) of each impact's friction.
      const P3 cp_now = w_damp + cross(p3(spin_damp[i]), arm);
      power.friction -= dot(ft, cp_now);
    }
    add_to(force[i], f);
    fx -= f.x;
    if (track) {
      WallEpisode& ep = track->wall[i * slots + local];
      if (!ep.active) {
        ++track->events;
        ep.active = true;
        track->state->wall_active[i] |= static_cast<std::uint8_t>(1u << local);
        ep.impulse_x = 0;
        ep.kind = 0;
        if (track->in_window) {
          if (x_wall) {
            // Useful when the force on the container opposes its velocity (types 1 and 2).
            const bool useful = n_w.x() * V > 0;
            ep.kind = useful ? 1 : -1;
            ++(useful ? track->tally->useful : track->tally->harmful);
          } else {
            ep.kind = 2;
            ++track->tally->other_wall;
          }
        }
      }
      ep.impulse_x -= f.x * track->dt;
    }
  }

  // No overlap with this wall (delta <= 0). With the onset correction, a contact that ended
  // during the last step gets its dashpot tail (dashpot_weight); its impulse joins the episode.
  void no_wall(int i, const Vec3& n_w, double delta, int local) {
    const int slot = i * slots + local;
    if (dt_weight > 0) {
      const P3 n = p3(n_w);
      const double ddelta = -dot(minus_x(vel[i], V), n);  // at mid-step, where the tail is due on average
      const double wgt = dashpot_tail(delta, ddelta * dt_weight);
      if (wgt != 0) {
        ++contacts;  // a force beyond gravity all the same
        const double cd = wall_damping[i] * wgt;
        const P3 f = (cd * ddelta) * n;
        power.contact_damping += cd * ddelta * ddelta;
        add_to(force[i], f);
        fx -= f.x;
        if (track && track->wall[slot].active) track->wall[slot].impulse_x -= f.x * track->dt;
      }
    }
    if (!track || !(track->state->wall_active[i] & (1u << local))) return;
    WallEpisode& ep = track->wall[slot];
    ++track->events;
    track->state->wall_active[i] &= static_cast<std::uint8_t>(~(1u << local));
    ep.active = false;
    if (ep.kind == 1) track->tally->j_useful += std::fabs(ep.impulse_x);
    if (ep.kind == -1) track->tally->j_harmful += std::fabs(ep.impulse_x);
  }

  // The planes of a particle's cavity; a box tests only those whose bit (Wall index) is set in
  // `planes`, which the caller has found within reach or in an open episode.
  void walls(int i, unsigned planes) {
    const Vec3& q = p[i];
    const double r = radius[i];
    const double lx = q.x() - X;
    // A plane farther than this step's travel was not touched a step ago either, so no_wall
    // has no tail to add; with no episode open there it has nothing to do at all. A particle
    // resting on the floor then pays for one plane, not six (bench/scenes/bed-1000.json). The
    // margin covers rounding: the skipped calls would have added exactly nothing.
    const P3 w = minus_x(vel[i], V);
    const double travel = 1.000001 * (std::fabs(w.x) + std::fabs(w.y) + std::fabs(w.z)) * dt_weight;
    const std::uint8_t open = track ? track->state->wall_active[i] : 0;
    auto plane = [&](double delta, const Vec3& n_w, int slot, bool x_wall) {
      if (delta > 0)
        wall(i, n_w, delta, slot, x_wall);
      else if (delta >= -travel || (open & (1u << slot)))
        no_wall(i, n_w, delta, slot);
    };
    auto on = [planes](int wall) { return (planes >> wall) & 1u; };
    if (on(wall_floor)) plane(r - q.z(), kUp, wall_floor, false);
    if (on(wall_roof)) plane(q.z() + r - dz, kDown, wall_roof, false);
    if (box) {
      if (on(wall_x_lo)) plane(r - lx, kPlusX, wall_x_lo, true);
      if (on(wall_x_hi)) plane(lx + r - dx, kMinusX, wall_x_hi, true);
      if (on(wall_y_lo)) plane(r - q.y(), kPlusY, wall_y_lo, false);
      if (on(wall_y_hi)) plane(q.y() + r - dy, kMinusY, wall_y_hi, false);
    } else {
      const double R = 0.5 * dx;
      const double ex = lx - R, ey = q.y() - R;
      const double rho = std::sqrt(ex * ex + ey * ey);
      const double delta = rho + r - R;
      if (delta > 0 && rho > 0)
        wall(i, Vec3(-ex / rho, -ey / rho, 0), delta, wall_side, true);
      else if (rho > 0)
        no_wall(i, Vec3(-ex / rho, -ey / rho, 0), delta, wall_side);
      else
        no_wall(i, kPlusX, -1, wall_side);  // at the axis: far from the side
    }
  }

  // The dashpot tail of a pair out of contact (dist2 >= rs^2), see dashpot_weight.
  void pair_tail(int i, int j, P3 d, double rs, double dist2) {
    const P3 rel = p3(vel[i]) - p3(vel[j]);
    const double sep = -dot(rel, d) * dt_weight;  // dist * (distance gained over the last step)
    // It was in contact one step ago only if it gained more than dist - rs; as dist + rs <=
    // 2 dist, sep <= (dist2 - rs^2) / 2 rules that out without a square root.
    if (sep <= 0 || sep <= 0.5 * (dist2 - rs * rs)) return;
    const double dist = std::sqrt(dist2);
    const P3 n = d / dist;
    const double ddelta = -sep / (dist * dt_weight);  // at mid-step, see no_wall
    const double wgt = dashpot_tail(rs - dist, ddelta * dt_weight);
    if (wgt == 0) return;
    ++contacts;
    const double m_red = mass[i] * mass[j] / (mass[i] + mass[j]);
    const double cd = 2 * zeta_part * std::sqrt(m_red * k_part) * wgt;
    const P3 fi = -(cd * ddelta) * n;
    power.contact_damping += cd * ddelta * ddelta;
    add_to(force[i], fi);
    subtract_from(force[j], fi);
  }

  // Counts a particle-particle episode when (i, j), i < j, was not in contact at the
  // previous tracked step.
  void track_pair(int i, int j) {
    State& s = *track->state;
    const int K = State::kPartners;
    const int* before = &s.partners_before[static_cast<size_t>(i) * K];
    bool known = false;
    for (int a = 0; a < s.n_before[i]; ++a) known |= before[a] == j;
    if (!known && track->in_window) ++track->tally->particle;
    if (known)
      ++track->pairs_kept;
    else
      ++track->events;
    ++track->pairs;
    // More than K simultaneous partners (impossible for equal spheres) would recount.
    if (s.n_now[i] < K) s.partners_now[static_cast<size_t>(i) * K + s.n_now[i]++] = j;
  }

  void pair(int i, int j) {
    const P3 d = p3(p[j]) - p3(p[i]);
    const double rs = radius[i] + radius[j];
    const double dist2 = dot(d, d);
    if (dist2 == 0) return;
    if (dist2 >= rs * rs) {
      if (dt_weight > 0) pair_tail(i, j, d, rs, dist2);
      return;
    }
    const double dist = std::sqrt(dist2);
    const P3 n = d / dist;  // from i to j
    const double delta = rs - dist;
    const P3 rel = p3(vel[i]) - p3(vel[j]);
    const P3 rel_damp = p3(vel_damp[i]) - p3(vel_damp[j]);
    const double ddelta = dot(rel_damp, n);
    const double m_red = mass[i] * mass[j] / (mass[i] + mass[j]);
    const double wgt = dt_weight > 0 ? dashpot_weight(delta, dot(rel, n) * dt_weight) : 1.0;
    const double cd = 2 * zeta_part * std::sqrt(m_red * k_part) * wgt;
    const double fn = k_part * delta + cd * ddelta;
    ++contacts;
    P3 fi = -fn * n;
    power.contact_damping += cd * ddelta * ddelta;
    if (part_friction) {
      const P3 cp = rel + cross(radius[i] * p3(spin[i]) + radius[j] * p3(spin[j]), n);
      const P3 vt = cp - dot(cp, n) * n;
      const P3 ft = friction_force(vt, std::fabs(fn), mu_part, m_red / 3.5 * gamma_scale);
      fi = fi + ft;
      const P3 tn = cross(n, ft);
      add_to(torque[i], radius[i] * tn);
      add_to(torque[j], radius[j] * tn);
      const P3 cp_now = rel_damp + cross(radius[i] * p3(spin_damp[i]) + radius[j] * p3(spin_damp[j]), n);
      power.friction -= dot(ft, cp_now);  // at the predicted velocities, as for walls
    }
    add_to(force[i], fi);
    subtract_from(force[j], fi);
    if (track) track_pair(i, j);
  }
};

void pairs_brute(Kernel& k, const Model& m) {
  const int per = m.n / m.units;
  for (int u = 0; u < m.units; ++u) {
    const int lo = u * per, hi = lo + per;
    for (int i = lo; i < hi; ++i)
      for (int j = i + 1; j < hi; ++j) k.pair(i, j);
  }
}

// Builds the neighbour list: every pair of one cavity closer than r_i + r_j + skin, found
// through a cell grid with a half stencil. The list is grouped by particle (LAMMPS's half
// list): each particle a in cell order, then its partners b in its own cell after it and in the
// 13 cells of the stencil, so the pair pass loads a once per group. Every entry is (min, max);
// the order depends only on the positions, and so does the force summation.
void build_list(const Model& m, const Config& c, GridScratch& g) {
  // A bed of 1000 at 2.6 g rebuilds every 30 steps or so and tests 9000 candidates for 1900
  // pairs each time. So the test appends without a branch (a taken fifth mispredicts): every
  // candidate is written at the list's end, and the end moves on only for a pair in reach. The
  // list's storage is kept `room` entries ahead of it, and cut to the pairs found at the end.
  const Vec3* __restrict p = c.p;
  const double* __restrict rad = m.radius.data();
  const double skin = m.skin;
  size_t count = 0;
  std::pair<int, int>* out = g.list.data();
  auto room = [&](size_t need) {
    if (g.list.size() < count + need) g.list.resize(std::max(2 * g.list.size(), count + need));
    out = g.list.data();
  };
  g.group_owner.clear();
  g.group_end.clear();
  // Partners of a among items[b0, b1).
  auto partners = [&](int a, const int* items, int b0, int b1) {
    const P3 pa = p3(p[a]);
    const double ra = rad[a] + skin;
    for (int b = b0; b < b1; ++b) {
      const int j = items[b];
      const double reach = ra + rad[j];
      const P3 d = p3(p[j]) - pa;
      out[count] = {std::min(a, j), std::max(a, j)};
      count += dot(d, d) < reach * reach;
    }
  };
  auto close_group = [&](int a, size_t begin) {
    if (count == begin) return;
    g.group_owner.push_back(a);
    g.group_end.push_back(static_cast<int>(count));
  };
  g.p_built.assign(c.p, c.p + m.n);
  g.built = true;
  ++g.rebuilds;
  // Few particles per cavity: all pairs is cheaper than walking a grid of mostly empty cells.
  const int per = m.n / m.units;
  if (per <= 64) {
    g.items.resize(m.n);
    for (int i = 0; i < m.n; ++i) g.items[i] = i;
    for (int u = 0; u < m.units; ++u) {
      room(static_cast<size_t>(per) * per / 2);
      for (int i = u * per; i < (u + 1) * per; ++i) {
        const size_t begin = count;
        partners(i, g.items.data(), i + 1, (u + 1) * per);
        close_group(i, begin);
      }
    }
    g.list.resize(count);
    return;
  }
  const int nx = m.ncell[0], ny = m.ncell[1], nz = m.ncell[2];
  const int per_unit_cells = nx * ny * nz;
  const int ncells = per_unit_cells * m.units;
  g.cell_of.resize(m.n);
  g.start.assign(ncells + 1, 0);
  g.items.resize(m.n);
  auto clampi = [](int v, int hi) { return v < 0 ? 0 : (v >= hi ? hi - 1 : v); };
  for (int i = 0; i < m.n; ++i) {
    const Vec3& q = c.p[i];
    const int ix = clampi(static_cast<int>((q.x() - c.x) / m.cell[0]), nx);
    const int iy = clampi(static_cast<int>(q.y() / m.cell[1]), ny);
    const int iz = clampi(static_cast<int>(q.z() / m.cell[2]), nz);
    const int id = m.unit[i] * per_unit_cells + (iz * ny + iy) * nx + ix;
    g.cell_of[i] = id;
    ++g.start[id + 1];
  }
  for (int a = 0; a < ncells; ++a) g.start[a + 1] += g.start[a];
  // Counting sort: items keep index order within a cell.
  g.cursor.assign(g.start.begin(), g.start.end() - 1);
  for (int i = 0; i < m.n; ++i) g.items[g.cursor[g.cell_of[i]]++] = i;

  // Half stencil: the cell itself (pairs a < b) and the 13 neighbours with a larger offset.
  static constexpr int off[13][3] = {{1, 0, 0},  {-1, 1, 0}, {0, 1, 0},  {1, 1, 0}, {-1, -1, 1},
                                     {0, -1, 1}, {1, -1, 1}, {-1, 0, 1}, {0, 0, 1}, {1, 0, 1},
                                     {-1, 1, 1}, {0, 1, 1},  {1, 1, 1}};
  const int* items = g.items.data();
  for (int u = 0; u < m.units; ++u)
    for (int iz = 0; iz < nz; ++iz)
      for (int iy = 0; iy < ny; ++iy)
        for (int ix = 0; ix < nx; ++ix) {
          const int id = u * per_unit_cells + (iz * ny + iy) * nx + ix;
          const int b0 = g.start[id], b1 = g.start[id + 1];
          if (b0 == b1) continue;
          // The stencil's occupied cells, as ranges of items.
          int lo[13], hi[13], cells = 0, others = 0;
          for (const auto& o : off) {
            const int jx = ix + o[0], jy = iy + o[1], jz = iz + o[2];
            if (jx < 0 || jx >= nx || jy < 0 || jy >= ny || jz >= nz) continue;
            const int jd = u * per_unit_cells + (jz * ny + jy) * nx + jx;
            if (g.start[jd] == g.start[jd + 1]) continue;
            lo[cells] = g.start[jd];
            hi[cells] = g.start[jd + 1];
            others += hi[cells] - lo[cells];
            ++cells;
          }
          room(static_cast<size_t>(b1 - b0) * (b1 - b0 + others));
          for (int a = b0; a < b1; ++a) {
            const size_t begin = count;
            partners(items[a], items, a + 1, b1);
            for (int k = 0; k < cells; ++k) partners(items[a], items, lo[k], hi[k]);
            close_group(items[a], begin);
          }
        }
  g.list.resize(count);
}

// True when two particles may have closed the skin between them since the list was built: a
// pair can close its gap by at most the sum of the two displacements, so the two largest
// decide (half as many rebuilds as a single skin / 2 per particle would take when one fast
// particle sets the pace; 23 % fewer in the bed of 1000 at 2.6 g). Free flight's bound keeps
// every particle within skin / 2, which this allows.
bool list_stale(const Model& m, const Config& c, const GridScratch& g) {
  if (!g.built || g.p_built.size() != static_cast<size_t>(m.n)) return true;
  double first = 0, second = 0;  // the two largest squared displacements
  for (int i = 0; i < m.n; ++i) {
    const double d2 = (c.p[i] - g.p_built[i]).squaredNorm();
    if (d2 > second) {
      second = std::min(first, d2);
      first = std::max(first, d2);
    }
  }
  return !(std::sqrt(first) + std::sqrt(second) <= m.skin);
}

// Most candidates of a list neither touch nor owe a dashpot tail (a bed of 1000 at 2.6 g: 2000
// candidates, 60 contacts): a first pass picks, without branches, the pairs for which
// Kernel::pair would do anything, by the same tests in the same arithmetic, and only those go
// through it, in list order, so the forces are summed in the order of a single pass, to the
// bit. A branch per candidate instead mispredicts about as often as a pair touches.
void pairs_list(Kernel& k, const Model& m, const Config& c, GridScratch& g) {
  if (list_stale(m, c, g)) build_list(m, c, g);
  g.due.resize(g.list.size());
  const std::pair<int, int>* __restrict list = g.list.data();
  const Vec3* __restrict p = c.p;
  const Vec3* __restrict vel = c.vel;
  const double* __restrict rad = m.radius.data();
  const double dt_weight = k.dt_weight;
  int* __restrict due = g.due.data();
  size_t hits = 0;
  int e = 0;
  for (size_t gi = 0; gi < g.group_owner.size(); ++gi) {
    // From a's side: d and the relative velocity change sign together, so every quantity
    // below is the same to the bit as from min's side in Kernel::pair.
    const int a = g.group_owner[gi];
    const P3 pa = p3(p[a]), va = p3(vel[a]);
    const double ra = rad[a];
    for (const int end = g.group_end[gi]; e < end; ++e) {
      const int b = list[e].first + list[e].second - a;
      const P3 d = p3(p[b]) - pa;
      const double rs = ra + rad[b];
      const double dist2 = dot(d, d);
      const double sep = -dot(va - p3(vel[b]), d) * dt_weight;  // as in pair_tail
      // Written as the complements of pair()'s and pair_tail()'s early returns, so that a
      // non-finite pair goes through pair() as it did before (and spreads its NaN).
      const bool touch = !(dist2 >= rs * rs);
      const bool tail = !((sep <= 0) | (sep <= 0.5 * (dist2 - rs * rs)));
      due[hits] = e;
      hits += touch | tail;
    }
  }
  for (size_t h = 0; h < hits; ++h) {
    const auto [i, j] = list[due[h]];
    k.pair(i, j);
  }
}

}  // namespace

void compute_forces(const Model& m, const Config& c, ForceOut& out, GridScratch& grid, Tracker* track,
                    const double* phase) {
  // Particles: gravity, then walls, then particle pairs.
  for (int i = 0; i < m.n; ++i) {
    out.force[i] = Vec3(0, 0, -m.mass[i] * m.g);
    out.torque[i].setZero();
  }
  Kernel k(m, c, out, track);
  if (m.shape == ContainerShape::box && m.skip_walls) {
    // Most particles touch no wall, touched none a step ago (no dashpot tail is due) and have
    // no episode to close: a test on local copies (the kernel's members would be reloaded
    // after every store to the force arrays). `reach` adds the step's travel. The six plane
    // tests are folded into one min and one max, which decide the same (the sign of a rounded
    // difference is that of the exact one; at a high plane, z < fl(dz - reach) against the
    // contact's fl(z + r) - dz, they could differ only where fl(z + r) == dz exactly at a
    // relative speed below about 1e-14 m/s), and a particle out of reach pays for no more. A
    // plane out of reach with no episode open is not visited: a particle of a bed's bottom
    // layer pays for the floor alone (bench/scenes/bed-1000.json).
    const double X = c.x, V = c.v, dx = m.dx, dy = m.dy, dz = m.dz, dt = m.dt;
    const double* __restrict rad = m.radius.data();
    const Vec3* __restrict p = c.p;
    const Vec3* __restrict v = c.vel;
    const std::uint8_t* active = track ? track->state->wall_active.data() : nullptr;
    for (int i = 0; i < m.n; ++i) {
      const double reach =
          rad[i] + (std::fabs(v[i].x() - V) + std::fabs(v[i].y()) + std::fabs(v[i].z())) * dt;
      const double lx = p[i].x() - X, y = p[i].y(), z = p[i].z();
      const double lo = std::min(std::min(z, lx), y);
      const double hi = std::max(std::max(z - (dz - reach), lx - (dx - reach)), y - (dy - reach));
      const unsigned open = active ? active[i] : 0u;
      if ((lo > reach) & (hi < 0) & (open == 0)) continue;
      const unsigned near = static_cast<unsigned>(!(z > reach)) << wall_floor |
                            static_cast<unsigned>(!(z < dz - reach)) << wall_roof |
                            static_cast<unsigned>(!(lx > reach)) << wall_x_lo |
                            static_cast<unsigned>(!(lx < dx - reach)) << wall_x_hi |
                            static_cast<unsigned>(!(y > reach)) << wall_y_lo |
                            static_cast<unsigned>(!(y < dy - reach)) << wall_y_hi;
      if (near | open) k.walls(i, near | open);
    }
  } else {
    for (int i = 0; i < m.n; ++i) k.walls(i, ~0u);
  }
  switch (m.pairs) {
    case PairSearch::none:
      break;
    case PairSearch::brute:
      pairs_brute(k, m);
      break;
    case PairSearch::list:
      pairs_list(k, m, c, grid);
      break;
  }
  out.fx = k.fx;
  out.power = k.power;
  out.contacts = k.contacts;
  structure_force(m, c.t, c.x, c.v_damp, phase, out);
}

void structure_force(const Model& m, double t, double x, double v_damp, const double* phase, ForceOut& out) {
  // The base acts through the spring k and damper c (paper Eq. 1).
  const double sn = phase ? phase[0] : std::sin(m.omega * t);
  const double cs = phase ? phase[1] : std::cos(m.omega * t);
  const double u = m.a * sn;
  const double ud = m.a * m.omega * cs;
  out.fbase = m.k * (u - x) + m.c * (ud - v_damp);
  out.power.base = out.fbase * ud;
  out.power.structure_damping = m.c * (ud - v_damp) * (ud - v_damp);
}

double max_overlap_ratio(const Model& m, const State& s) {
  double worst = 0;
  for (int i = 0; i < m.n; ++i) {
    const Vec3& q = s.p[i];
    const double r = m.radius[i];
    const double lx = q.x() - s.x;
    double d = std::max(r - q.z(), q.z() + r - m.dz);
    if (m.shape == ContainerShape::box) {
      d = std::max({d, r - lx, lx + r - m.dx, r - q.y(), q.y() + r - m.dy});
    } else {
      d = std::max(d, std::hypot(lx - 0.5 * m.dx, q.y() - 0.5 * m.dy) + r - 0.5 * m.dx);
    }
    worst = std::max(worst, d / r);
  }
  if (m.pairs != PairSearch::none && m.n <= 4000)
    for (int i = 0; i < m.n; ++i)
      for (int j = i + 1; j < m.n; ++j)
        if (m.unit[i] == m.unit[j])
          worst = std::max(worst, (m.radius[i] + m.radius[j] - (s.p[j] - s.p[i]).norm()) / m.radius[i]);
  return worst;
}

}  // namespace pdamp
