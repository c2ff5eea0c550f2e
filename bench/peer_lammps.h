// The LAMMPS peer (bench/peers/lammps): the same particles, stiffness and step in both codes,
// timed against each other in particle-steps per second.
#pragma once

#include <cstdint>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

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

struct PeerResult {
  PeerCase c;
  std::int64_t steps = 0;
  double lmp_seconds = nan, lmp_rate = nan;      // best loop time; particle-steps per second
  double pdamp_seconds = nan, pdamp_rate = nan;  // best run time (one thread)
  double pdamp_dt = 0;
  std::int64_t pdamp_steps = 0;
  double ratio = nan;  // pdamp_rate / lmp_rate
  std::string note;
};

// The LAMMPS peer's inputs, bench/peers/lammps in the same bench folder.
std::string default_peer_dir();
// Empty when lmp and the peer files are there; otherwise why the comparison is skipped.
std::string peer_unavailable(const PeerOptions& o);
std::vector<PeerResult> run_lammps_peer(const PeerOptions& o);
// "Loop time of X on P procs for N steps with M atoms": X and N; false if not found.
bool parse_loop_time(const std::string& log, double& seconds, std::int64_t& steps, int& atoms);
// The pdamp side of a peer case: positions from positions.csv (id,x,y,z,d).
Design peer_design(const PeerCase& c, const PeerOptions& o);
std::string peer_table(const std::vector<PeerResult>& r);
nlohmann::json to_json(const std::vector<PeerResult>& r, const PeerOptions& o);

}  // namespace pdamp::bench
