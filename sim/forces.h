// Contact and structure forces for one configuration (paper Eqs. 1, 2-5).
#pragma once

#include <cstdint>
#include <vector>

#include "sim/model.h"
#include "sim/state.h"

namespace pdamp {

// Instantaneous powers of the dissipative and driving forces [W].
struct Powers {
  double base = 0;               // f_base u'
  double structure_damping = 0;  // c (u' - x')^2
  double contact_damping = 0;    // sum c delta'^2
  double friction = 0;           // sum -F_t . v_t
};

// Impact counts over the measurement window (docs/model.md section 4).
struct ImpactTally {
  std::int64_t useful = 0, harmful = 0;  // episodes on walls perpendicular to x (or a cylinder's side)
  std::int64_t other_wall = 0;           // floor, roof, walls parallel to x
  std::int64_t particle = 0;             // particle-particle episodes
  double j_useful = 0, j_harmful = 0;    // sum |J| [N s]
  std::int64_t total() const { return useful + harmful + other_wall + particle; }
  ImpactTally& operator+=(const ImpactTally& o) {
    useful += o.useful;
    harmful += o.harmful;
    other_wall += o.other_wall;
    particle += o.particle;
    j_useful += o.j_useful;
    j_harmful += o.j_harmful;
    return *this;
  }
  ImpactTally& operator-=(const ImpactTally& o) {
    useful -= o.useful;
    harmful -= o.harmful;
    other_wall -= o.other_wall;
    particle -= o.particle;
    j_useful -= o.j_useful;
    j_harmful -= o.j_harmful;
    return *this;
  }
};

// Episode tracking, done once per step (not at RK4's inner stages).
struct Tracker {
  WallEpisode* wall = nullptr;  // n * wall_slots
  State* state = nullptr;       // partner lists for particle-particle episodes
  ImpactTally* tally = nullptr;
  bool in_window = false;
  double dt = 0;
  // Contacts that began or ended, for the coarse step (SimulationSpec::rest_steps): wall episodes
  // opened and closed, and pair episodes opened, are counted as they happen; a pair episode's end
  // shows as `pairs_kept` (pairs in contact now that were at the previous tracked step) short of
  // the previous step's `pairs`, which the run compares after each step.
  std::int64_t events = 0;
  int pairs = 0, pairs_kept = 0;
};

// Scratch for the pair search: a cell grid that builds a Verlet neighbour list (pairs closer
// than r_i + r_j + skin), rebuilt only when the two largest displacements since the last build
// add up to more than the skin, so that no pair can come into contact unseen. Sized once, reused.
struct GridScratch {
  std::vector<int> cell_of, start, items, cursor;
  std::vector<std::pair<int, int>> list;  // candidate pairs, i < j, in a deterministic order
  std::vector<Vec3> p_built;              // positions at the last build
  // The list in groups by particle: group g is particle group_owner[g] with its partners in
  // list[group_end[g - 1], group_end[g]).
  std::vector<int> group_owner, group_end;
  std::vector<int> due;  // per step: the list entries in or near contact
  bool built = false;
  std::int64_t rebuilds = 0;
};

// A configuration to evaluate: positions, velocities, spins, structure x, x', time.
//
// vel_damp, v_damp and spin_damp are the integrator's estimate of the velocities at time t:
// the normal dashpots and the structure's damper see them, and the friction power of the
// ledger is taken at them. They differ from vel, v and spin only in velocity Verlet, whose
// vel, v and spin are half a step old when the forces are evaluated (see integrate.cpp); the
// friction force itself keeps using vel and spin, whose regularisation is sized for them.
struct Config {
  const Vec3* p;
  const Vec3* vel;
  const Vec3* spin;
  double x, v, t;
  const Vec3* vel_damp;
  double v_damp;
  const Vec3* spin_damp;
};

// Writes force[i], torque[i] (zeroed first), returns via out the container's x-force and the
// base force, and the powers. Reads only the Model and the Config.
struct ForceOut {
  Vec3* force;
  Vec3* torque;
  double fx = 0, fbase = 0;
  Powers power;
  // Contacts in overlap, and contacts that ended during the step and still got their dashpot's
  // tail: 0 means every particle feels gravity alone and the container no particle.
  int contacts = 0;
};
// `phase`, when given, holds {sin(w t), cos(w t)} (the leapfrog loop carries them by rotation).
void compute_forces(const Model& m, const Config& c, ForceOut& out, GridScratch& grid, Tracker* track,
                    const double* phase = nullptr);

// The structure's part of compute_forces: the base force k (u - x) + c (u' - v_damp) at time t
// (phase as there) into out.fbase, and its powers. Free flight steps the structure with it alone.
void structure_force(const Model& m, double t, double x, double v_damp, const double* phase, ForceOut& out);

// Largest overlap over radius among all contacts of a configuration (diagnostic).
double max_overlap_ratio(const Model& m, const State& s);

}  // namespace pdamp
