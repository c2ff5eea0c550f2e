// The soak: random valid designs, each run briefly and watched by the stress module's watcher
// (stress::run_case: finite everywhere, every particle inside its cavity, the energy ledger
// closed), so that the corners between the stress grid's lines get visited too.
//
// Design i of a soak with seed S is drawn by its own std::mt19937_64, seeded from (S, i): the
// first N designs of a longer soak are the shorter soak's, and one design can be drawn again
// alone. Each is a whole design file (stress::Case::design) plus the frequency it runs at; the
// file alone reproduces the run (`pdamp simulate FILE --frequency F`), since its length is in
// simulation.periods and nothing else is set from outside.
//
// The ranges (soak.cpp, draw()):
//   box (70 %) or cylinder; 1 cavity (70 %) or 2 to 3 (container.units);
//   1 to 200 particles per cavity (log-uniform), diameter 2 to 20 mm (log-uniform), density
//   1000 to 8000 kg/m^3; filling ratio 0.01 to 0.35 (log-uniform), sides in ratios 0.4 to 2.5,
//   none under 1.2 d, all grown by 5 % steps until the placement's lattice fallback holds the
//   particles (lattice_capacity: a narrow cavity passes the reader's filling bound and still
//   cannot take two spheres side by side);
//   fn 2 to 40 Hz, zeta 0.001 to 0.05, mass ratio 0.01 to 0.3 (all log-uniform);
//   amplitude 1 um to 1 mm (log-uniform), frequency uniform in the band 0.8 fn to 1.2 fn;
//   gravity 9.81 (70 %), 0 (15 %) or 0 to 30 m/s^2;
//   restitution 0.05 to 0.99 and friction 0 (25 %) or 0 to 1, for walls and pairs apart;
//   stiffness from 1 to 30 times (log-uniform) the least that keeps the expected overlap small
//   (below): wall and pair apart;
//   velocity Verlet (75 %) or RK4; with Verlet, coarse resting steps (rest_steps 2 to 8, 20 %);
//   a start from rest (80 %) or on the bare orbit;
//   2 to 5 periods, fewer where that would pass kParticleSteps (then a fraction of a period).
//
// The least stiffness: the contact at least 20 times faster than the structure (omega_c >=
// 20 omega_n), the bed's weight sagging a contact by at most 0.02 r, and an impact at the
// fastest relative speed the run can reach (container at resonance or rung up for the run's
// periods, a fall from the top, doubled for what a lively bed gathers) sinking by at most
// 0.05 r. The watcher's limit is then kOverlap = 0.1 r: twice the expected worst (300 designs of
// seed 1 reach 0.018 r), and far below the 1 r that a particle through a wall would show.
#pragma once

#include <cstdint>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "bench/stress.h"

namespace pdamp::soak {

inline constexpr double kOverlap = 0.1;        // watcher's overlap limit [r]
inline constexpr double kLedger = 1e-2;        // ledger closing error limit
inline constexpr double kParticleSteps = 3e6;  // most particle-steps per design (all cavities)

// Design `index` of the soak with `seed` (a Case with `design` set, named "soak-S-I").
stress::Case draw(std::uint64_t seed, int index);
// Designs 0 .. count - 1.
std::vector<stress::Case> designs(std::uint64_t seed, int count);

struct Summary {
  int designs = 0;
  int failures = 0;
  double worst_ledger = 0;   // over the designs
  double worst_overlap = 0;  // [r]
  int worst_ledger_at = -1, worst_overlap_at = -1;
  double particle_steps = 0;  // summed
  double seconds = 0;         // wall time of the whole soak
};
Summary summarise(const std::vector<stress::Case>& cases, const std::vector<stress::Outcome>& out,
                  double seconds);

// What `pdamp bench --soak N` prints: the summary, then each failure with its fault, the
// command that reruns it and its design on one line; and the same as JSON.
std::string table(const std::vector<stress::Case>& cases, const std::vector<stress::Outcome>& out,
                  std::uint64_t seed, double seconds);
nlohmann::json to_json(const std::vector<stress::Case>& cases, const std::vector<stress::Outcome>& out,
                       std::uint64_t seed, double seconds);

}  // namespace pdamp::soak
