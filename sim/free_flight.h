// Free flight (SimulationSpec::free_flight): the largest step the contacts present allow.
//
// Between contacts a particle's only force is gravity, under which velocity Verlet's positions
// lie exactly on the particle's parabola, and the structure, which no particle pushes then, is
// a driven linear oscillator. So while no particle touches anything, K steps of the whole
// system are K steps of the structure alone (a few flops each) and one jump of every particle
// along its parabola: the same trajectory to rounding, without K force evaluations. The
// structure keeps the base step, so the measurement (x at every step), the batches, the
// excitation's phase and the energy ledger are those of the full steps.
//
// K comes from bounds that hold whatever happens: ballistic motion bounds every gap to the
// floor, the roof, the y walls and the other particles (pairs outside the Verlet list stay out
// of reach while no particle has moved half the skin from where the list was built). The x
// walls move with the structure, whose motion the plan cannot know in advance, so it keeps
// half of each x gap as slack for the container's departure from uniform motion, and the run
// ends the flight early at the first structure step where that departure would use the slack
// up (FreeFlight::over).
#pragma once

#include <cstdint>

#include "sim/forces.h"
#include "sim/model.h"
#include "sim/state.h"

namespace pdamp {

struct FreeFlight {
  std::int64_t steps = 0;  // base steps every particle is sure to fly; 0: take a full step
  double x0 = 0, v0 = 0;   // the structure's displacement and velocity where the flight starts
  double slack = 0;        // how far x may depart from x0 + v0 t before an x wall could be reached

  // True when the structure, `done` steps into the flight, would depart by more than the slack
  // at the next step.
  bool over(const Model& m, const State& s, std::int64_t done) const;
};

// The flight that may start from s (after a full leapfrog step, velocities half a step behind),
// at most max_steps long; steps = 0 when some particle is in contact or could be within a few
// steps. Reads the neighbour list's build positions from `grid`.
FreeFlight plan_free_flight(const Model& m, const State& s, const GridScratch& grid, std::int64_t max_steps);

// Moves every particle `steps` leapfrog steps along its parabola: the positions and half-step
// velocities that `steps` leapfrog steps under its present (gravity-only) force would give.
void fly_particles(const Model& m, State& s, std::int64_t steps);

}  // namespace pdamp
