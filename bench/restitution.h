// The restitution a head-on impact returns against the one a design asks for: the accuracy a
// time step buys, measured on the simulator's own step (sim/integrate.h) the way a drop test
// would, and the yardstick the default step (docs/model.md section 7) and the LAMMPS peer's
// comparison are held to.
#pragma once

#include <functional>
#include <vector>

#include "sim/design.h"

namespace pdamp::bench {

enum class ImpactKind { wall, pair };
const char* name(ImpactKind k);

// The onset phases an impact is measured at: the gap before contact is (10 + phase) steps of
// travel, so the first touch falls `phase` of a step after a step boundary.
const std::vector<double>& impact_phases();

// Relative errors e_returned / e_requested - 1 over the onset phases.
struct ImpactError {
  double worst = 0;  // the phase with the largest |error|, with its sign
  double mean = 0;   // mean over the phases, signed
};

// The errors of one code's impacts over impact_phases(): returned(phase) is the restitution it
// returns for an impact whose onset falls at that phase, e the one requested.
ImpactError over_phases(double e, const std::function<double(double phase)>& returned);

// A head-on impact at 0.5 m/s of one of the design's particles into a still wall, or of two of
// them against each other (the centre of mass at rest), with the design's contact law and no
// gravity or friction force (a head-on impact does not slip). time_step 0: the step the design
// itself runs at (sim/model.h, base_time_step: with several particles a cavity the pair is the
// stiffest contact, and a wall impact is resolved finer).
ImpactError impact_error(const Design& d, ImpactKind kind, double time_step = 0);

}  // namespace pdamp::bench
