// Numerical-stability stress cases: the corners of the design space a search
// or a user can reach, each a short simulation watched all through the run:
//   - nothing non-finite (positions, velocities, spins, the structure, every result);
//   - no particle outside its container: the overlap of any wall contact and of any pair, over
//     the radius, below the case's stated fraction (RunResult::max_overlap only sees the last
//     step, so the watcher measures it on the way);
//   - the energy ledger closed: RunResult::energy.closing_error() below the case's tolerance.
// The test suite runs `suite()` (cheap enough for CI, asserted in tests/stress_test.cpp);
// `pdamp bench --stress` runs `sweep()`, the same families over wider grids and longer runs.
// The base of every case is the parametric baseline (16 steel spheres of 6.19 mm, k2 = 1.3e5,
// k3 = 1.0e5 N/m, e = 0.75, mu_s = 0.05) driven at fn = 11.4 Hz; a case is a merge patch on it.
#pragma once

#include <atomic>
#include <cstdint>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "sim/run.h"

namespace pdamp::stress {

struct Case {
  std::string name;
  std::string family;       // stiffness, restitution-friction, count, geometry, amplitude, rest, long, edge
  nlohmann::json patch;     // RFC 7386 merge patch on base_scene()
  nlohmann::json design;    // not null: the whole design, read as it is (patch unused; bench/soak.h)
  double frequency = 11.4;  // [Hz]
  std::int64_t steps = 0;   // > 0: run this many steps; 0: the patch's periods
  double v0 = 0;            // > 0: random initial particle velocities of this r.m.s. per axis [m/s]
  double overlap = 0.05;    // largest overlap / radius allowed, any contact, any time
  double ledger = 1e-2;     // largest energy closing error allowed (infinity: not checked)
  std::string why;          // where a tolerance is not the usual one, why
};

struct Outcome {
  RunResult r;
  double worst_overlap = 0;  // over the whole run
  std::int64_t checks = 0;   // watcher calls
  std::string first_bad;     // the first non-finite particle or structure seen
  std::string error;         // what run_case threw, if it did
  double seconds = 0;        // wall time of the run
  // Every check of the case's header comment holds.
  bool sound(const Case& c) const;
  // The first check that fails, in words; empty when sound.
  std::string fault(const Case& c) const;
};

nlohmann::json base_scene();

// Runs one case; never throws (a throw is recorded in Outcome::error).
Outcome run_case(const Case& c, const std::atomic<bool>* stop = nullptr);

// The families. Each takes the grid it spans, so the suite and the sweep share one definition.
// Stiffness ratio omega2 / omega_n (k3 = k2) on a lattice bed thrown about at 0.1 m/s.
std::vector<Case> stiffness(const std::vector<double>& ratios, const std::vector<double>& restitutions,
                            std::int64_t steps);
// Restitution x friction on the baseline, `periods` from rest.
std::vector<Case> restitution_friction(const std::vector<double>& restitutions,
                                       const std::vector<double>& frictions, double periods);
// Particle counts, in containers that hold them; `step_scale` multiplies each case's steps.
std::vector<Case> counts(const std::vector<int>& n, double step_scale);
// A column and a slot 1.03 d wide, a densely packed bed, zero gravity.
std::vector<Case> geometry(double step_scale);
// Excitation amplitude factors on the baseline's, at each restitution.
std::vector<Case> amplitude(const std::vector<double>& factors, const std::vector<double>& restitutions);
// Coarse steps of each K (simulation.rest_steps) on the baseline, a lively bed and the dense bed.
Case dense_bed(double step_scale);
std::vector<Case> rest(const std::vector<int>& ks, double step_scale);
// Long runs: one sphere without gravity for `periods` at `steps_per_contact`.
Case long_run(double periods, double steps_per_contact);

std::vector<Case> suite();  // what the test suite asserts
std::vector<Case> sweep();  // the bench's larger sweep

// The table `pdamp bench --stress` prints, and its CSV and JSON.
std::string table(const std::vector<Case>& cases, const std::vector<Outcome>& out);
std::string to_csv(const std::vector<Case>& cases, const std::vector<Outcome>& out);
nlohmann::json to_json(const std::vector<Case>& cases, const std::vector<Outcome>& out);

// Runs the cases over `threads` workers; outcomes in case order (the same on any thread count).
std::vector<Outcome> run_all(const std::vector<Case>& cases, int threads, const std::atomic<bool>* stop);

}  // namespace pdamp::stress
