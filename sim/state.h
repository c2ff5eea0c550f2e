// The State: everything that changes during a run. One per simulation; nothing is shared.
#pragma once

#include <cstdint>
#include <utility>
#include <vector>

#include "sim/model.h"

namespace pdamp {

// One wall-contact slot of one particle: tracks an impact episode from onset to end.
struct WallEpisode {
  double impulse_x = 0;  // x-impulse the episode has put on the container so far [N s]
  std::int8_t kind = 0;  // 0 not counted, +1 useful, -1 harmful, 2 counted but neither
  bool active = false;
};

// Running sums of energy flows [J], for the ledger.
struct EnergyFlows {
  double base_work = 0;  // work of the base on the structure's spring and damper
  double structure_damping = 0;
  double contact_damping = 0;
  double friction = 0;
};

// The scalars of a run's state: the clock, the structure, the latest forces' sums and the energy
// flows. A snapshot copies them whole, by type, so a field added here is saved with the rest.
struct StateScalars {
  double t = 0;
  std::int64_t step = 0;
  double phase[2] = {0, 1};      // {sin(w t), cos(w t)}, carried by the leapfrog loop
  std::int64_t phase_steps = 0;  // steps since the last whole period
  double x = 0, v = 0;           // structure displacement and velocity
  double fx = 0;                 // x-force of all particles on the container (latest evaluation)
  double fbase = 0;              // k (u - x) + c (u' - x')
  int contacts = 0;              // ForceOut::contacts of the latest evaluation
  EnergyFlows flows;
};

// The particles' motion and the forces of the latest evaluation, one entry per particle.
struct ParticleArrays {
  std::vector<Vec3> p, vel, spin;  // position (cavity frame in y, z; absolute x), velocity, angular velocity
  std::vector<Vec3> force, torque;
};

struct State : StateScalars, ParticleArrays {
  // Impact bookkeeping.
  std::vector<WallEpisode> wall;          // n * wall slots
  std::vector<std::uint8_t> wall_active;  // per particle: bit s set while slot s is in an episode
  // Particle-particle episodes: for each particle i, the partners j > i it touched at the
  // previous tracked step (up to kPartners; a sphere has at most 12 equal neighbours).
  static constexpr int kPartners = 16;
  std::vector<int> partners_before, partners_now;  // n * kPartners
  std::vector<std::uint8_t> n_before, n_now;       // counts per particle
};

// How many particles of radius r a cavity holds on the start's cubic lattice (centres 2.04 r
// apart): a start of at most this many particles can always be placed; more may not be.
long lattice_capacity(ContainerShape shape, double dx, double dy, double dz, double r);

// What one step can change, saved to take the step back (mj_getState/mj_setState by parts):
// the scalars and the particle arrays whole, by type, and the wall episodes open at the save
// (the only ones a step without an onset or an end touches). The partner lists of the step
// before are only read by a step; the rest of State no step writes.
struct StepSnapshot {
  StateScalars scalars;
  ParticleArrays particles;
  std::vector<std::uint8_t> wall_active;
  std::vector<std::pair<size_t, WallEpisode>> open;
};
void save_step(const Model& m, const State& s, StepSnapshot& out);
// Puts s back as saved: every episode the step opened is cleared, every one it closed reopened.
void restore_step(const Model& m, const StepSnapshot& in, State& s);

int wall_slots(const Model& m);  // one per Wall index, 6 for either shape

// Particles at rest at random non-overlapping positions drawn from `seed`; structure at rest.
State initial_state(const Model& m, std::uint64_t seed);

// Kinetic + potential energy of particles, structure, structure spring and contact springs [J].
double stored_energy(const Model& m, const State& s);

}  // namespace pdamp
