#include "sim/integrate.h"

#include <cmath>

namespace pdamp {
namespace {

void add_flows(EnergyFlows& f, const Powers& p, double dt) {
  f.base_work += p.base * dt;
  f.structure_damping += p.structure_damping * dt;
  f.contact_damping += p.contact_damping * dt;
  f.friction += p.friction * dt;
}

// vel_damp, v_damp, spin_damp: the estimates of the velocities at s.t (Config); phase, when
// given, {sin(w t), cos(w t)}.
void evaluate(const Model& m, State& s, Scratch& scratch, Tracker* track, Powers& power, const Vec3* vel_damp,
              double v_damp, const Vec3* spin_damp, const double* phase = nullptr) {
  ForceOut out{s.force.data(), s.torque.data(), 0, 0, {}};
  Config c{s.p.data(), s.vel.data(), s.spin.data(), s.x, s.v, s.t, vel_damp, v_damp, spin_damp};
  compute_forces(m, c, out, scratch.grid, track, phase);
  s.fx = out.fx;
  s.fbase = out.fbase;
  s.contacts = out.contacts;
  power = out.power;
}

// The excitation's phase advances by a rotation of w dt (two multiplies instead of sin and
// cos); because a period is a whole number of steps, it is reset exactly once per period.
void advance_phase(const Model& m, State& s) {
  if (++s.phase_steps == m.steps_per_period) {
    s.phase_steps = 0;
    s.phase[0] = std::sin(m.omega * s.t);
    s.phase[1] = std::cos(m.omega * s.t);
  } else {
    const double sn = s.phase[0], cs = s.phase[1];
    s.phase[0] = sn * m.cos_wdt + cs * m.sin_wdt;
    s.phase[1] = cs * m.cos_wdt - sn * m.sin_wdt;
  }
}

// The coordinates of a Vec3 array as one flat array of 3 n doubles (a Vec3 is three doubles,
// no padding). Not v.data()->data(): for an empty array that calls a member through null.
static_assert(sizeof(Vec3) == 3 * sizeof(double));
double* coords(std::vector<Vec3>& v) {
  return reinterpret_cast<double*>(v.data());
}

// The leapfrog's structure part: the kick `k` with the force of the latest evaluation, the drift
// over `steps` base steps, the clock and the phase (advanced base step by base step, so that a
// whole period still resets it exactly). Returns that acceleration (the dashpot's predicted
// velocity needs it).
double advance_structure(const Model& m, State& s, double k, int steps = 1) {
  const double a_struct = m.fixed ? 0.0 : (s.fbase + s.fx) / m.M;
  s.v += k * a_struct;
  if (!m.fixed) s.x += (steps * m.dt) * s.v;
  for (int j = 0; j < steps; ++j) {
    s.t += m.dt;
    ++s.step;
    advance_phase(m, s);
  }
  return a_struct;
}

// The leapfrog's particle part: the kick `k` with the latest forces, the drift over `drift`
// seconds, and the dashpots' predicted end-of-drift velocities (and spins) into scratch, in one
// pass. Returns the spins the dashpots see.
//
// The loops run over the 3 n coordinates as flat arrays (a Vec3 is three doubles, no padding),
// with the same arithmetic per coordinate as on Vec3: the compiler then moves two coordinates
// per instruction, where per particle it stored each one alone (9 stores a particle).
const Vec3* kick_drift_particles(const Model& m, State& s, Scratch& scratch, double k, double drift) {
  const double h = 0.5 * drift;
  const int n = m.n, n3 = 3 * m.n;
  scratch.vel_damp.resize(n);
  double* __restrict vel = coords(s.vel);
  double* __restrict pos = coords(s.p);
  double* __restrict vd = coords(scratch.vel_damp);
  const double* __restrict f = coords(s.force);
  const double* __restrict im = m.inv_mass3.data();
  for (int c = 0; c < n3; ++c) {
    const double a = im[c] * f[c];
    vel[c] += k * a;
    pos[c] += drift * vel[c];
    vd[c] = vel[c] + h * a;
  }
  if (!m.friction) return s.spin.data();  // no friction: no spin, nothing to predict
  scratch.spin_damp.resize(n);
  double* __restrict spin = coords(s.spin);
  double* __restrict sd = coords(scratch.spin_damp);
  const double* __restrict tq = coords(s.torque);
  const double* __restrict ii = m.inv_inertia3.data();
  for (int c = 0; c < n3; ++c) {
    const double alpha = ii[c] * tq[c];
    spin[c] += k * alpha;
    sd[c] = spin[c] + h * alpha;
  }
  return scratch.spin_damp.data();
}

// A kick of `k` with the latest forces for particles, spins and the structure.
void kick_all(const Model& m, State& s, double k) {
  for (int i = 0; i < m.n; ++i) s.vel[i] += (k * m.inv_mass[i]) * s.force[i];
  if (m.friction)
    for (int i = 0; i < m.n; ++i) s.spin[i] += (k * m.inv_inertia[i]) * s.torque[i];
  if (!m.fixed) s.v += k * (s.fbase + s.fx) / m.M;
}

// Kick-drift-kick. When the forces at t + dt are evaluated, the state's velocity is the
// half-step one, v(t + dt/2). A dashpot fed with it (LAMMPS's nve/sphere does so) lags by
// dt/2: c v(t + dt/2) = c v(t + dt) - c (dt/2) a, a spurious spring and a change of the
// damping, both of relative size zeta omega dt, first order in dt. At 50 steps
// per contact that returned e = 0.3 as 0.296 (-1.45 %), whatever the onset phase, and it
// falls only as 1/steps. So the normal dashpots and the structure's damper see instead the
// predicted end-of-step velocity v(t) + dt a(t) = v(t + dt/2) + (dt/2) a(t), whose error is
// O(dt^2) (Groot and Warren's modified velocity Verlet with lambda = 1). Friction keeps the
// half-step slip velocity: its regularising dashpot is stiff (rate 1/friction_steps per
// step and contact), and with the prediction the explicit limit for that rate would halve
// (from 2 to 1 per step), too close for a particle with several contacts. Its power, for the
// ledger, is taken at the predicted velocities and spins.
void step_verlet(const Model& m, State& s, Scratch& scratch, Tracker* track, Powers& power) {
  const double h = 0.5 * m.dt;
  for (int i = 0; i < m.n; ++i) s.vel[i] += (h * m.inv_mass[i]) * s.force[i];
  if (m.friction)
    for (int i = 0; i < m.n; ++i) s.spin[i] += (h * m.inv_inertia[i]) * s.torque[i];
  const double a_struct = m.fixed ? 0.0 : (s.fbase + s.fx) / m.M;
  s.v += h * a_struct;

  for (int i = 0; i < m.n; ++i) s.p[i] += m.dt * s.vel[i];
  if (!m.fixed) s.x += m.dt * s.v;
  s.t += m.dt;
  ++s.step;

  // Predicted velocities for the dashpots: s.force and s.torque still hold the forces at t.
  scratch.vel_damp.resize(m.n);
  for (int i = 0; i < m.n; ++i) scratch.vel_damp[i] = s.vel[i] + (h * m.inv_mass[i]) * s.force[i];
  const Vec3* spin_damp = s.spin.data();  // no friction: no spin, nothing to predict
  if (m.friction) {
    scratch.spin_damp.resize(m.n);
    for (int i = 0; i < m.n; ++i) scratch.spin_damp[i] = s.spin[i] + (h * m.inv_inertia[i]) * s.torque[i];
    spin_damp = scratch.spin_damp.data();
  }
  evaluate(m, s, scratch, track, power, scratch.vel_damp.data(), s.v + h * a_struct, spin_damp);

  kick_all(m, s, h);
  add_flows(s.flows, power, m.dt);
}

// The paper's classical fourth-order Runge-Kutta with a fixed step. Impacts are tracked at
// the first stage (the step's starting configuration); powers are integrated with the RK4
// weights, so the energy ledger is as accurate as the trajectory.
void step_rk4(const Model& m, State& s, Scratch& sc, Tracker* track, Powers& power) {
  const int n = m.n;
  sc.p0 = s.p;
  sc.v0 = s.vel;
  sc.w0 = s.spin;
  sc.ap.assign(n, Vec3::Zero());
  sc.av.assign(n, Vec3::Zero());
  sc.aw.assign(n, Vec3::Zero());
  sc.fs.resize(n);
  sc.ts.resize(n);
  const double x0 = s.x, v0 = s.v, t0 = s.t;
  double ax = 0, avx = 0;
  Powers mean{};
  static constexpr double weight[4] = {1, 2, 2, 1};
  static constexpr double advance[4] = {0.5, 0.5, 1.0, 0};
  double xs = x0, vs = v0, ts = t0;
  for (int stage = 0; stage < 4; ++stage) {
    ForceOut out{sc.fs.data(), sc.ts.data(), 0, 0, {}};
    Config c{s.p.data(), s.vel.data(), s.spin.data(), xs, vs, ts, s.vel.data(), vs, s.spin.data()};
    compute_forces(m, c, out, sc.grid, stage == 0 ? track : nullptr);
    if (stage == 0) {
      s.fx = out.fx;
      s.fbase = out.fbase;
      s.force = sc.fs;
      s.torque = sc.ts;
    }
    const double w = weight[stage];
    mean.base += w * out.power.base;
    mean.structure_damping += w * out.power.structure_damping;
    mean.contact_damping += w * out.power.contact_damping;
    mean.friction += w * out.power.friction;
    const double dvx = m.fixed ? 0.0 : (out.fbase + out.fx) / m.M;
    const double dxx = m.fixed ? 0.0 : vs;
    ax += w * dxx;
    avx += w * dvx;
    for (int i = 0; i < n; ++i) {
      const Vec3 dv = m.inv_mass[i] * sc.fs[i];
      sc.ap[i] += w * s.vel[i];
      sc.av[i] += w * dv;
      if (m.friction) sc.aw[i] += (w * m.inv_inertia[i]) * sc.ts[i];
    }
    const double a = advance[stage] * m.dt;
    if (stage < 3) {
      for (int i = 0; i < n; ++i) {
        const Vec3 dv = m.inv_mass[i] * sc.fs[i];
        const Vec3 dp = s.vel[i];
        s.p[i] = sc.p0[i] + a * dp;
        s.vel[i] = sc.v0[i] + a * dv;
        if (m.friction) s.spin[i] = sc.w0[i] + (a * m.inv_inertia[i]) * sc.ts[i];
      }
      xs = x0 + a * dxx;
      vs = v0 + a * dvx;
      ts = t0 + a;
    }
  }
  const double h6 = m.dt / 6;
  for (int i = 0; i < n; ++i) {
    s.p[i] = sc.p0[i] + h6 * sc.ap[i];
    s.vel[i] = sc.v0[i] + h6 * sc.av[i];
    if (m.friction) s.spin[i] = sc.w0[i] + h6 * sc.aw[i];
  }
  s.x = x0 + h6 * ax;
  s.v = v0 + h6 * avx;
  s.t = t0 + m.dt;
  ++s.step;
  power.base = mean.base / 6;
  power.structure_damping = mean.structure_damping / 6;
  power.contact_damping = mean.contact_damping / 6;
  power.friction = mean.friction / 6;
  add_flows(s.flows, power, m.dt);
}

}  // namespace

void prepare(const Model& m, State& s, Scratch& scratch) {
  Powers p;
  evaluate(m, s, scratch, nullptr, p, s.vel.data(), s.v, s.spin.data());  // between steps v is v(t) itself
}

void leapfrog_begin(const Model& m, State& s) {
  s.phase_steps = s.step % m.steps_per_period;
  s.phase[0] = std::sin(m.omega * s.t);
  s.phase[1] = std::cos(m.omega * s.t);
}

void leapfrog_end(const Model& m, State& s) {
  kick_all(m, s, 0.5 * m.dt);
}

void leapfrog_step(const Model& m, State& s, Scratch& scratch, Tracker* track, Powers& power, bool first) {
  // The previous step's closing half kick and this step's opening half kick as one kick, in
  // the same pass as the drift and the dashpots' predicted velocity v(t) + dt a(t) (see
  // step_verlet): one pass over the particles.
  const double k = first ? 0.5 * m.dt : m.dt, h = 0.5 * m.dt, dt = m.dt;
  const Vec3* spin_damp = kick_drift_particles(m, s, scratch, k, dt);
  const double a_struct = advance_structure(m, s, k);
  evaluate(m, s, scratch, track, power, scratch.vel_damp.data(), s.v + h * a_struct, spin_damp, s.phase);
  add_flows(s.flows, power, dt);
}

void structure_step(const Model& m, State& s, Powers& power) {
  const double h = 0.5 * m.dt, dt = m.dt;
  const double a_struct = advance_structure(m, s, dt);
  ForceOut out{nullptr, nullptr, 0, 0, {}};
  structure_force(m, s.t, s.x, s.v + h * a_struct, s.phase, out);
  s.fx = 0;
  s.fbase = out.fbase;
  power = out.power;
  add_flows(s.flows, power, dt);
}

void step(const Model& m, State& s, Scratch& scratch, Tracker* track, Powers& last) {
  if (m.integrator == Integrator::rk4)
    step_rk4(m, s, scratch, track, last);
  else
    step_verlet(m, s, scratch, track, last);
}

void coarse_step(const Model& m, const Model& coarse, State& s, Scratch& scratch, Tracker* track,
                 Powers& power) {
  const int K = m.rest_steps;
  const double open = 0.5 * (K + 1) * m.dt, dt = coarse.dt, h = 0.5 * dt;
  const Vec3* spin_damp = kick_drift_particles(m, s, scratch, open, dt);
  const double a_struct = advance_structure(m, s, open, K);
  evaluate(coarse, s, scratch, track, power, scratch.vel_damp.data(), s.v + h * a_struct, spin_damp, s.phase);
  add_flows(s.flows, power, dt);
  // The closing kick over the flat coordinates, as the opening one (kick_all's per-particle
  // arithmetic would round differently).
  const double close = 0.5 * (K - 1) * m.dt;
  const int n3 = 3 * m.n;
  double* __restrict vel = coords(s.vel);
  const double* __restrict f = coords(s.force);
  const double* __restrict im = m.inv_mass3.data();
  for (int c = 0; c < n3; ++c) vel[c] += close * (im[c] * f[c]);
  if (m.friction) {
    double* __restrict spin = coords(s.spin);
    const double* __restrict tq = coords(s.torque);
    const double* __restrict ii = m.inv_inertia3.data();
    for (int c = 0; c < n3; ++c) spin[c] += close * (ii[c] * tq[c]);
  }
  if (!m.fixed) s.v += close * (s.fbase + s.fx) / m.M;
}

}  // namespace pdamp
