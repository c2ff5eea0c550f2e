// Time integration: velocity Verlet (default) and the paper's fixed-step RK4 (reference),
// behind one interface. Both advance (const Model&, State&) by one step of Model::dt.
#pragma once

#include "sim/forces.h"
#include "sim/model.h"
#include "sim/state.h"

namespace pdamp {

struct Scratch {
  GridScratch grid;
  // RK4 stages.
  std::vector<Vec3> p0, v0, w0, ap, av, aw, fs, ts;
  // Verlet: the predicted end-of-step velocities and spins (Config).
  std::vector<Vec3> vel_damp, spin_damp;
};

// Evaluates the forces of the current state into State::force/torque/fx/fbase (needed once
// before the first Verlet step; RK4 evaluates its own).
void prepare(const Model& m, State& s, Scratch& scratch);

// One step; `track` (may be null) records impact episodes at the step's configuration, and
// `last` receives the step's mean powers.
void step(const Model& m, State& s, Scratch& scratch, Tracker* track, Powers& last);

// The same Verlet scheme with the closing half kick of one step and the opening half kick of
// the next fused into one kick, done in the same pass as the drift: between leapfrog_begin
// and leapfrog_end the velocities lag the positions by half a step (they are the ones the
// forces see in step() too). The same arithmetic as step() up to rounding, with half the
// passes over the particles. run_from uses it for Integrator::verlet; `first` marks the
// first step after leapfrog_begin (a half kick).
void leapfrog_begin(const Model& m, State& s);
void leapfrog_step(const Model& m, State& s, Scratch& scratch, Tracker* track, Powers& last, bool first);
void leapfrog_end(const Model& m, State& s);
// A leapfrog step of the structure alone, for free flight (sim/free_flight.h): the same
// arithmetic as leapfrog_step's structure part with no particle force on the container (s.fx
// is 0 there); the particles are not touched. The step's powers go to `last` and the ledger.
void structure_step(const Model& m, State& s, Powers& last);
// One leapfrog step of K = m.rest_steps base steps for the whole system (SimulationSpec::
// rest_steps), entered and left as leapfrog_step is, velocities half a base step behind: the
// forces at t open it with a kick of (K + 1) dt / 2 (the last base step's closing half kick and
// the long step's opening one) and close it with (K - 1) dt / 2, so the next base step's kick of
// dt completes the long step's. `coarse` is m with dt = K m.dt, for compute_forces (the onset
// weights, the wall test's reach, the friction's regularisation all follow the step taken). The
// clock and the excitation's phase advance by K base steps as K base steps would.
void coarse_step(const Model& m, const Model& coarse, State& s, Scratch& scratch, Tracker* track,
                 Powers& last);

}  // namespace pdamp
