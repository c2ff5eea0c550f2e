#include "sim/model.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>

#include "sim/response.h"

namespace pdamp {

double damping_ratio_from_restitution(double e) {
  // Underdamped linear oscillator: the overlap returns to zero after half a damped period,
  // and e = exp(-zeta pi / sqrt(1 - zeta^2)), so zeta = -ln e / sqrt(pi^2 + ln^2 e).
  if (e >= 1) return 0;
  const double l = std::log(e);
  return -l / std::sqrt(std::numbers::pi * std::numbers::pi + l * l);
}

namespace {

// The accuracy the default step keeps on every impact: restitution and contact duration.
constexpr double kImpactTolerance = 0.005;

// Angular frequencies of the design's contacts (0 when a kind is absent) and of the structure.
struct Stiffest {
  double wall = 0, pair = 0, structure = 0;
  double max() const { return std::max({wall, pair, structure}); }
};
Stiffest contact_frequencies(const Design& d) {
  Stiffest w;
  const int per_unit = d.particles.count;
  const double mp = particle_mass(d);
  w.structure = 2 * std::numbers::pi * d.structure.natural_frequency;
  if (per_unit * d.container.units > 0 && mp > 0) {
    w.wall = std::sqrt(d.contact.wall_stiffness / mp);
    if (per_unit > 1) w.pair = std::sqrt(d.contact.particle_stiffness / (0.5 * mp));
  }
  return w;
}

}  // namespace

double rule_steps_per_contact(double zeta) {
  // Velocity Verlet with the onset and end correction returns e low by at most
  // (0.14 + 2.4 zeta) (pi / n)^2 at n steps per contact, over the onset phases: second order,
  // the zeta term from the dashpot and the constant from the spring's kink at zero overlap
  // (the envelope over e = 0.05 to 0.99 and n = 8 to 60, bench/restitution.h, with 5 % to
  // spare; Contact.TheDefaultStepKeepsEveryImpactWithinHalfAPercent holds the rule to it). The
  // contact's duration, lengthened by Verlet's period error (pi / n)^2 / 24, is then within
  // 0.1 %.
  constexpr double pi = std::numbers::pi;
  return pi * std::sqrt((0.14 + 2.4 * zeta) / kImpactTolerance);
}

double base_time_step(const Design& d) {
  if (d.simulation.time_step > 0) return d.simulation.time_step;
  const Stiffest w = contact_frequencies(d);
  constexpr double pi = std::numbers::pi;
  if (d.simulation.steps_per_contact > 0) return pi / w.max() / d.simulation.steps_per_contact;
  // RK4 has no onset correction, so the rule (made for velocity Verlet's second-order error)
  // does not hold for it: the reference integrator keeps 50 steps per contact.
  if (d.simulation.integrator == Integrator::rk4) return pi / w.max() / 50;
  // Each contact kind at its own rule; the structure (also the only clock with no particles)
  // at 50 steps a half period, a frequency error of 2e-4 that leaves its resonance in place.
  double dt = w.structure > 0 ? pi / w.structure / 50 : std::numeric_limits<double>::infinity();
  const double zeta_wall = damping_ratio_from_restitution(d.contact.wall_restitution);
  const double zeta_pair = damping_ratio_from_restitution(d.contact.particle_restitution);
  if (w.wall > 0) dt = std::min(dt, pi / w.wall / rule_steps_per_contact(zeta_wall));
  if (w.pair > 0) dt = std::min(dt, pi / w.pair / rule_steps_per_contact(zeta_pair));
  return dt;
}

double resolved_steps_per_contact(const Design& d) {
  return std::numbers::pi / contact_frequencies(d).max() / base_time_step(d);
}

Model compile_model(const Design& d, double frequency_hz) {
  if (!(frequency_hz > 0) || !std::isfinite(frequency_hz))
    throw DesignError(
        fmt::format("{}: frequency: must be positive and finite (got {})", d.source, frequency_hz));
  Model m;
  m.M = d.structure.mass;
  m.omega_n = 2 * std::numbers::pi * d.structure.natural_frequency;
  m.k = m.M * m.omega_n * m.omega_n;
  m.zeta = d.structure.damping_ratio;
  m.c = 2 * m.zeta * m.M * m.omega_n;
  m.fixed = d.structure.fixed;
  m.a = d.excitation.amplitude;
  m.frequency = frequency_hz;
  m.omega = 2 * std::numbers::pi * frequency_hz;

  m.shape = d.container.shape;
  m.dx = d.container.length;
  m.dy = d.container.width;
  m.dz = d.container.height;
  m.units = d.container.units;

  const int per_unit = d.particles.count;
  m.n = per_unit * m.units;
  const double r = 0.5 * d.particles.diameter;
  const double mp = particle_mass(d);
  m.k_wall = d.contact.wall_stiffness;
  m.k_part = d.contact.particle_stiffness;
  m.zeta_wall = damping_ratio_from_restitution(d.contact.wall_restitution);
  m.zeta_part = damping_ratio_from_restitution(d.contact.particle_restitution);
  m.mu_wall = d.contact.wall_friction;
  m.mu_part = d.contact.particle_friction;
  m.g = d.gravity;
  m.radius.assign(m.n, r);
  m.mass.assign(m.n, mp);
  m.inv_mass.assign(m.n, 1 / mp);
  m.inv_inertia.assign(m.n, 1 / (0.4 * mp * r * r));
  m.inv_mass3.assign(3 * static_cast<size_t>(m.n), 1 / mp);
  m.inv_inertia3.assign(3 * static_cast<size_t>(m.n), 1 / (0.4 * mp * r * r));
  // Paper Eq. 4: the particle-wall dashpot uses the particle's mass, not the reduced mass with
  // the (movable) container, so a wall impact returns slightly less than e (0.747 for 0.75 at
  // mu = 0.027).
  m.wall_damping.assign(m.n, 2 * m.zeta_wall * std::sqrt(mp * m.k_wall));
  m.unit.resize(m.n);
  for (int i = 0; i < m.n; ++i) m.unit[i] = i / std::max(per_unit, 1);
  m.r_max = r;

  // A frictionless contact kind pays no tangential force and, with neither, no spin; with
  // skip_rotation off both are computed anyway (friction_force(.., mu = 0, ..) adds zeros).
  const bool always = !d.simulation.skip_rotation;
  m.wall_friction = (m.mu_wall > 0 || always) && m.n > 0;
  m.part_friction = (m.mu_part > 0 || always) && per_unit > 1;
  m.friction = m.wall_friction || m.part_friction;
  // The early-out for particles clear of every wall costs a test a particle a step, about what
  // the wall tests it saves cost (bench/micro: 5-11 % slower a step on single-nograv, baseline-16
  // and baseline-128, whose balls cover 0.2-0.5 of the floor; 3-10 % faster on fig9-200 and
  // bed-1000, 2.7 and 5.4 floors deep). A bed has particles clear of the walls once it is more
  // than a layer deep: the automatic choice keeps the test from one floor's worth of balls.
  const double floor_layers = m.n * std::numbers::pi * r * r / (m.units * m.dx * m.dy);
  m.skip_walls = d.simulation.skip_walls == WallSkip::automatic ? floor_layers >= 1
                                                                : d.simulation.skip_walls == WallSkip::on;
  // A forced search is taken as it is (the design reader refuses none where particles can touch).
  switch (d.simulation.pair_search) {
    case PairChoice::automatic:
      m.pairs = per_unit <= 1 ? PairSearch::none : per_unit <= 4 ? PairSearch::brute : PairSearch::list;
      break;
    case PairChoice::none:
      m.pairs = PairSearch::none;
      break;
    case PairChoice::brute:
      m.pairs = PairSearch::brute;
      break;
    case PairChoice::list:
      m.pairs = PairSearch::list;
      break;
  }
  if (m.pairs == PairSearch::list) {
    // A skin of a fifth of the radius: particles rarely move that far relative to each other
    // in a few hundred steps, and the list stays short (a few candidates per particle).
    m.skin = 0.2 * m.r_max;
    const double h = 2 * m.r_max + m.skin;
    const double ext[3] = {m.dx, m.dy, m.dz};
    for (int a = 0; a < 3; ++a) {
      m.ncell[a] = std::max(1, static_cast<int>(std::floor(ext[a] / h)));
      m.cell[a] = ext[a] / m.ncell[a];
    }
  }

  // Contacts too soft for the excitation: a head-on impact at the bare structure's peak speed
  // at this frequency (an upper bound: the particles only lower it) would compress the softest
  // contact by v / omega, and beyond two radii a particle passes through the wall whatever the
  // step. A wrong answer or a failed run would follow; refuse it here, with the numbers.
  if (m.n > 0 && !m.fixed) {
    const double v =
        m.omega * std::sqrt(2.0) * sigma_x0(frequency_hz, d.structure.natural_frequency, m.zeta, m.a);
    double w_soft = std::sqrt(m.k_wall / mp);
    if (per_unit > 1) w_soft = std::min(w_soft, std::sqrt(m.k_part / (0.5 * mp)));
    if (std::isfinite(v) && v / w_soft > 2 * r)
      throw DesignError(
          fmt::format(
              "{}: excitation.amplitude: the contacts cannot hold the particles: at {:.6g} Hz the bare "
              "structure moves at up to {:.3g} m/s, and an impact at that speed compresses a contact of "
              "{:.3g} N/m by {:.3g} mm, more than a particle's diameter ({:.3g} mm); lower the amplitude or "
              "stiffen the contacts (got {})",
              d.source, frequency_hz, v, std::min(m.k_wall, per_unit > 1 ? m.k_part : m.k_wall),
              1e3 * v / w_soft, 1e3 * 2 * r, m.a),
          "excitation.amplitude");
  }

  // Time step: a fraction of the contact duration pi / omega of the stiffest contact.
  const double w_max = contact_frequencies(d).max();
  m.contact_duration = std::numbers::pi / w_max;
  m.integrator = d.simulation.integrator;
  m.start_on_orbit = d.simulation.start == Start::orbit;
  m.c_orbit =
      d.simulation.orbit_damping_ratio > 0 ? 2 * d.simulation.orbit_damping_ratio * m.M * m.omega_n : m.c;
  m.onset_correction = m.integrator == Integrator::verlet;
  m.free_flight = d.simulation.free_flight && m.integrator == Integrator::verlet &&
                  m.shape == ContainerShape::box && m.n > 0;
  double dt = base_time_step(d);
  // Stability: velocity Verlet needs w dt < 2 for an undamped spring, RK4 about 2.8; the
  // dashpot lowers both. Refuse anything beyond w dt = 1 (a contact resolved by fewer than
  // pi steps), where the answer would be noise even if it did not blow up.
  if (w_max * dt > 1.0)
    throw DesignError(
        fmt::format("{}: simulation.time_step: {:.3g} s cannot be kept stable: the stiffest contact lasts "
                    "{:.3g} s and needs "
                    "a step below {:.3g} s (omega dt <= 1)",
                    d.source, dt, m.contact_duration, 1.0 / w_max, dt));
  // Resting contacts at reduced resolution: the coarse step must itself resolve the stiffest
  // contact (the base step's bound, omega K dt <= 1), so rest_steps is an upper limit: a design's
  // own step, or a search's coarser screening step, may allow fewer.
  m.rest_steps = 1;
  if (m.integrator == Integrator::verlet && m.n > 0 && d.simulation.rest_steps > 1)
    m.rest_steps =
        std::max(1, std::min(d.simulation.rest_steps, static_cast<int>(std::floor(1.0 / (w_max * dt)))));
  // Whole steps per excitation period, so batches cover whole cycles.
  const double period = 1 / frequency_hz;
  m.steps_per_period = std::max<std::int64_t>(1, static_cast<std::int64_t>(std::ceil(period / dt - 1e-9)));
  m.dt = period / static_cast<double>(m.steps_per_period);
  // A free impact of a linear spring-dashpot lasts exactly half its damped period, pi / omega_d,
  // from first touch to zero overlap: a contact of the softest kind present that has lasted
  // longer (a tenth more, and two steps for where the onset falls in its step) is not an impact
  // in progress but one held by gravity or by other contacts.
  if (m.n > 0) {
    auto half_period = [](double w, double zeta) {
      return std::numbers::pi / (w * std::sqrt(1 - zeta * zeta));
    };
    double longest = half_period(std::sqrt(m.k_wall / mp), m.zeta_wall);
    if (per_unit > 1) longest = std::max(longest, half_period(std::sqrt(m.k_part / (0.5 * mp)), m.zeta_part));
    // In doubles first: a step far below the contacts' (a structure of absurd frequency) would
    // overflow the count, and no run takes that many steps anyway.
    const double after = std::ceil(1.1 * longest / m.dt) + 2;
    m.rest_after = after < 1e18 ? static_cast<std::int64_t>(after) : std::int64_t{1000000000000000000};
  }
  m.sin_wdt = std::sin(m.omega * m.dt);
  m.cos_wdt = std::cos(m.omega * m.dt);
  m.total_steps = static_cast<std::int64_t>(std::llround(d.simulation.periods * m.steps_per_period));
  m.transient_steps =
      static_cast<std::int64_t>(std::llround(d.simulation.transient_periods * m.steps_per_period));
  m.batches = d.simulation.batches;
  {
    const double zeta = d.structure.damping_ratio;
    const double settle = d.simulation.settle_periods >= 0 ? d.simulation.settle_periods
                          : zeta > 0                       ? std::log(1000.0) / (2 * std::numbers::pi * zeta)
                                                           : d.simulation.periods;
    m.settle_steps = static_cast<std::int64_t>(std::llround(std::ceil(settle) * m.steps_per_period));
  }
  m.target_stderr = d.simulation.target_stderr;
  m.min_batches = d.simulation.min_batches;
  const double bp = d.simulation.batch_periods > 0 ? d.simulation.batch_periods : 5.0;
  m.batch_steps = std::max<std::int64_t>(1, std::llround(bp * m.steps_per_period));
  return m;
}

}  // namespace pdamp
