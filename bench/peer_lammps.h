// The LAMMPS peer (bench/peers/lammps): the same particles and stiffness in both codes, timed
// against each other per particle-step at LAMMPS's step, and per simulated second at pdamp's
// default step and at the step where pdamp's per-impact error is no worse than LAMMPS's.
#pragma once

#include <cstdint>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "bench/restitution.h"
#include "bench/scenes.h"
#include "sim/design.h"

namespace pdamp::bench {

struct PeerCase {
  int n = 16;
  double d = 0.006, dx = 0.040, dy = 0.060, dz = 0.060, skin = 0.001;
};

struct PeerOptions {
  std::string peer_dir;  // gen_scene.py, in.damper
  std::string lmp = "lmp";
  std::string python = "python3";
  double dt = 5e-6, duration = 2.0;  // [s]; 400 000 steps, as the peer's README measures
  int repeats = 2;                   // min-of-k, interleaved
  std::vector<PeerCase> cases = {{16, 0.006, 0.040, 0.060, 0.060, 0.001},
                                 {128, 0.006, 0.040, 0.060, 0.060, 0.001},
                                 {1000, 0.003, 0.040, 0.120, 0.060, 0.0005}};
  ProgressSink log;
};

// One pdamp run of a peer case at one step, its per-impact errors and its best time.
struct PeerRun {
  double dt = 0;
  ImpactError wall, pair;
  double seconds = nan;  // best run time (one thread)
  std::int64_t steps = 0;
};

struct PeerResult {
  PeerCase c;
  std::int64_t steps = 0;
  double lmp_seconds = nan, lmp_rate = nan;  // best loop time; particle-steps per second
  ImpactError lmp_wall, lmp_pair;            // LAMMPS's per-impact errors at its step (in.impact)
  PeerRun same;                              // pdamp at LAMMPS's step
  PeerRun fine;                              // pdamp at its default step (docs/model.md section 7)
  PeerRun matched;          // pdamp at the largest step whose errors are no worse than LAMMPS's, kind by kind
  double pdamp_rate = nan;  // particle-steps per second at LAMMPS's step
  double ratio = nan;       // pdamp_rate / lmp_rate
  double per_second_default = nan, per_second_matched = nan;  // LAMMPS's time / pdamp's, same simulated time
  std::string note;
};

// The LAMMPS peer's inputs, bench/peers/lammps in the same bench folder.
std::string default_peer_dir();
// Empty when lmp and the peer files are there; otherwise why the comparison is skipped.
std::string peer_unavailable(const PeerOptions& o);
std::vector<PeerResult> run_lammps_peer(const PeerOptions& o);
// "Loop time of X on P procs for N steps with M atoms": X and N; false if not found.
bool parse_loop_time(const std::string& log, double& seconds, std::int64_t& steps, int& atoms);
// The pdamp side of a peer case at step dt (0: pdamp's default); run_lammps_peer places the
// spheres of positions.csv (id,x,y,z,d).
Design peer_design(const PeerCase& c, const PeerOptions& o, double dt);
// LAMMPS's per-impact error for the peer's contact law at its step, spheres of diameter d
// (in.impact at the onset phases of bench/restitution.h); throws std::runtime_error when lmp fails.
ImpactError lammps_impact_error(const PeerOptions& o, ImpactKind kind, double d);
// The largest step of the peer case whose wall and pair errors are each no worse than `wall`
// and `pair`, searched from pdamp's default step to coarser ones in steps of 1/4 step per contact.
double matched_time_step(const Design& d, const ImpactError& wall, const ImpactError& pair);
std::string peer_table(const std::vector<PeerResult>& r);
nlohmann::json to_json(const std::vector<PeerResult>& r, const PeerOptions& o);

}  // namespace pdamp::bench
