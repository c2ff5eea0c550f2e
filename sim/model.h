// The Model: a design compiled once for one excitation frequency. Immutable while it runs.
//
// Every derived constant (damping coefficients from restitution, the time step, which stages of
// the step are needed) is computed here, so the step itself holds no strings and no decisions
// that could have been made once.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>  // cross products
#include <cstdint>
#include <vector>

#include "sim/design.h"

namespace pdamp {

using Vec3 = Eigen::Vector3d;

// Which particle pairs the step tests for contact.
enum class PairSearch {
  none,   // at most one particle per cavity: no particle-particle contact can exist
  brute,  // few particles per cavity: every pair, cheaper than a grid
  list,   // a Verlet neighbour list with a skin, built with a cell grid when particles have moved
};

// Walls of a cavity, in the order the contact tracker stores them.
enum Wall : int { wall_x_lo = 0, wall_x_hi, wall_y_lo, wall_y_hi, wall_floor, wall_roof, wall_side = 2 };

struct Model {
  // Primary system, paper Eq. 1: M x'' = k (u - x) + c (u' - x') + F_x, u = a sin(w t).
  double M = 0, k = 0, c = 0;
  double omega_n = 0;  // [rad/s]
  double zeta = 0;
  bool fixed = false;  // container held at x = 0 (validation scenes)
  double a = 0;        // excitation amplitude [m]
  double omega = 0;    // excitation angular frequency [rad/s]
  double frequency = 0;

  // Container, in the cavity frame: x from the structure's position, floor at z = 0.
  ContainerShape shape = ContainerShape::box;
  double dx = 0, dy = 0, dz = 0;  // inner size [m]; cylinder: dx = dy = diameter
  int units = 1;

  // Particles, flat arrays (index i). unit[i] is the cavity particle i lives in.
  int n = 0;
  std::vector<double> radius, mass, inv_mass, inv_inertia, wall_damping;
  // inv_mass and inv_inertia once per component (3 n): the leapfrog's loops run over the
  // coordinates as one flat array.
  std::vector<double> inv_mass3, inv_inertia3;
  std::vector<int> unit;
  double r_max = 0;

  // Contact laws (paper Eqs. 4 and 5). Damping ratios follow from restitution.
  double k_wall = 0, k_part = 0;
  double zeta_wall = 0, zeta_part = 0;
  double mu_wall = 0, mu_part = 0;
  // Friction regularisation: slip is resisted by min(mu |F_n|, gamma |v_t|), with
  // gamma = m_t / (friction_steps * dt), m_t the contact's tangential effective mass. See forces.cpp.
  double friction_steps = 4;
  double g = 9.81;

  // Features, decided once: a stage that is off costs nothing.
  PairSearch pairs = PairSearch::none;
  bool friction = false;  // tangential forces and rotation: wall_friction || part_friction
  bool wall_friction = false, part_friction = false;  // per contact kind
  bool skip_walls = true;        // box: wall tests only for particles within reach of a wall
  bool onset_correction = true;  // damping weighted over the partial first/last step (Verlet)
  bool free_flight = false;      // SimulationSpec::free_flight where it applies (Verlet, box)
  // SimulationSpec::rest_steps where it applies (Verlet), at most what omega K dt <= 1 allows, else
  // 1; rest_after: base steps without a contact beginning or ending before a coarse step is tried
  // (a little over the longest free impact: see compile_model).
  int rest_steps = 1;
  std::int64_t rest_after = 0;

  // Neighbour list (pairs == list): skin [m] beyond contact distance; cells of size cell[]
  // (>= 2 r_max + skin) over each cavity, ncell[] per axis.
  double skin = 0;
  double cell[3] = {0, 0, 0};
  int ncell[3] = {1, 1, 1};

  // Time stepping.
  Integrator integrator = Integrator::verlet;
  bool start_on_orbit = false;  // SimulationSpec::start == orbit
  double c_orbit = 0;  // damping of the start orbit [N s/m]: c, or SimulationSpec::orbit_damping_ratio's
  double dt = 0;
  double contact_duration = 0;  // pi / omega_max of the stiffest contact [s]
  std::int64_t steps_per_period = 0;
  double sin_wdt = 0, cos_wdt = 1;  // rotation of the excitation phase over one step
  std::int64_t total_steps = 0, transient_steps = 0;
  int batches = 10;
  std::int64_t settle_steps = 0;  // SimulationSpec::settle_periods in steps: the most the window may move
  // Early stop (SimulationSpec::target_stderr): 0 = off.
  double target_stderr = 0;
  std::int64_t batch_steps = 0;  // batch length when early stop is on
  int min_batches = 8;
};

// Damping ratio of a linear spring-dashpot whose head-on impact returns restitution e
// (contact ends when the overlap returns to zero; no clipping of the tensile force).
double damping_ratio_from_restitution(double e);

// The step a design asks for, before compile_model shortens it to a whole number of steps per
// excitation period: simulation.time_step, or T_c / simulation.steps_per_contact of the stiffest
// contact, or with steps_per_contact 0 (the default) the step rule of docs/model.md section 7
// (velocity Verlet; RK4 keeps 50 steps per contact of the stiffest contact):
// the largest with which every contact kind the design has returns its restitution within
// 0.5 % and its duration within 0.5 %, and the structure at least 100 steps a natural period.
double base_time_step(const Design& d);

// Steps per contact of the rule for a contact of damping ratio zeta (docs/model.md section 7).
double rule_steps_per_contact(double zeta);

// Steps the stiffest contact (or, with no particles, half the structure's natural period) is
// resolved by at base_time_step(d): simulation.steps_per_contact when it is set.
double resolved_steps_per_contact(const Design& d);

// Compiles a design for one excitation frequency [Hz]. Throws DesignError when the time step
// cannot be kept stable.
Model compile_model(const Design& d, double frequency_hz);

}  // namespace pdamp
