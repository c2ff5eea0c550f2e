// The benchmark: run time against error, per scene and solver configuration. One header per
// part, all of them here:
//
//   scenes.h       the scenes (bench/scenes/*.json, the one scene source) and where the bench
//                  folder is; NaN and the progress sink every part shares;
//   solvers.h      the solver configurations: how R of a design is computed, one switch a row;
//   reference.h    the converged references error is measured against (bench/reference), and
//                  the means over seeds and errors against them;
//   evaluate.h     running every configuration on every scene over seeds: times and errors;
//   tables.h       the results as JSON, CSV, a table, speed factors and a picture, and the
//                  seeds of several runs' files pooled;
//   peer_lammps.h  the LAMMPS peer: the same particles timed in both codes.
//
// The stress sweep (bench/stress.h) stands apart: it watches runs for soundness, not time.
#pragma once

#include "bench/evaluate.h"
#include "bench/peer_lammps.h"
#include "bench/reference.h"
#include "bench/scenes.h"
#include "bench/solvers.h"
#include "bench/tables.h"
