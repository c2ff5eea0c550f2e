// Runs: one simulation at one frequency (run_one), replicates over seeds, and band sweeps.
#pragma once

#include <atomic>
#include <cstdint>
#include <functional>
#include <stdexcept>
#include <string>
#include <vector>

#include "sim/design.h"
#include "sim/forces.h"
#include "sim/model.h"
#include "sim/parallel.h"
#include "sim/state.h"

namespace pdamp {

// A run that produced non-finite numbers or lost a particle. Never reported as a result.
class SimulationError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// A run or sweep ended by its stop flag (SIGINT, SIGTERM): neither a failure nor a result. A
// caller that keeps what finished catches this, and lets a real SimulationError through.
class StopRequested : public SimulationError {
 public:
  using SimulationError::SimulationError;
};

struct EnergyLedger {
  double base_work = 0;          // W: work done by the base excitation [J]
  double structure_damping = 0;  // dissipated in the structure's damper c
  double contact_damping = 0;    // dissipated in contact dashpots
  double friction = 0;           // dissipated by friction
  double stored_change = 0;      // change of kinetic + potential + spring energy
  // |W - dissipated - stored_change| / W: the ledger's closing error.
  double closing_error() const;
};

struct RunResult {
  double frequency = 0;
  std::uint64_t seed = 0;
  double sigma_x = 0;         // r.m.s. of x over the window [m]
  double sigma_x_stderr = 0;  // batch means
  std::vector<double> batch_sigma;
  double eme = 0;  // effective momentum exchange (model.md section 4)
  ImpactTally impacts;
  double excitation_momentum = 0;  // integral |k (u - x) + c (u' - x')| dt over the window
  EnergyLedger energy;
  double max_overlap = 0;  // largest overlap / radius at the end of the run
  double dt = 0;
  std::int64_t steps = 0;
  std::int64_t flown_steps = 0;  // of `steps`, those in free flight (structure alone)
  // SimulationSpec::rest_steps: of `steps`, those covered by coarse steps; coarse steps taken
  // back because a contact began or ended in them.
  std::int64_t coarse_steps = 0, coarse_rejected = 0;
  double window_periods = 0;  // measurement window actually used (early stop may shorten it)
  // Settling (SimulationSpec::settle_periods): whether the window's batch means showed no trend
  // by the end, and how many periods the window moved to get there.
  bool settled = true;
  double settle_periods = 0;
  double wall_seconds = 0;
};

// Something to watch a run as it goes: called every `every` steps with the model and state.
struct Watcher {
  std::int64_t every = 0;
  std::function<void(const Model&, const State&)> on_step;
};

struct RunControl {
  std::vector<Watcher> watchers;
  const std::atomic<bool>* stop = nullptr;        // set from outside to abandon the run
  std::function<void(double fraction)> progress;  // called about every 1 % of steps
};

// Replicate r's seed: derived from the design's seed, the same at every frequency (common
// random numbers across a sweep and across designs).
std::uint64_t replicate_seed(std::uint64_t base, int replicate);

// One simulation from the paper's start (random positions from `seed`, everything at rest).
RunResult run_one(const Model& m, std::uint64_t seed, const RunControl& control = {});
// The same from a given state (validation scenes set positions and velocities themselves).
RunResult run_from(const Model& m, State s, std::uint64_t seed, const RunControl& control = {});

// sigma_x at one frequency over the design's replicates.
struct FrequencyResult {
  double frequency = 0;
  double sigma_x = 0, sigma_x_stderr = 0;  // mean over replicates; stderr over seeds (or batches for one)
  double sigma_x0 = 0;                     // closed form at this frequency
  double eme = 0;
  ImpactTally impacts;              // summed over replicates
  double energy_balance_error = 0;  // worst over replicates
  double max_overlap = 0;
  int unsettled = 0;  // replicates whose window still trended at the end of the settling budget
  std::vector<RunResult> replicates;
};

struct SweepResult {
  std::vector<FrequencyResult> points;
  double sigma_x0_max = 0, sigma_x0_peak_frequency = 0;  // closed-form band maximum
  double ratio = 0, ratio_stderr = 0;                    // R = max sigma_x / max sigma_x0
  double peak_frequency = 0;                             // where sigma_x is largest
  double wall_seconds = 0;
};

struct ParallelOptions {
  int threads = 0;  // 0: all cores
  const std::atomic<bool>* stop = nullptr;
  std::function<void(int done, int total)> progress;
  // Extra control for the first (frequency, replicate) task, e.g. a trace or dump writer.
  const RunControl* first = nullptr;
};

// sigma_x at one frequency from its runs, in replicate order: the mean, the standard error over
// seeds (never below the batch-means error), the tallies summed. run_frequencies' reduction,
// for callers that run the replicates elsewhere (a Runner), so their numbers are the same.
FrequencyResult frequency_result(const Design& d, double frequency, std::vector<RunResult> replicates);
// sigma_x and its standard error from fr.replicates (frequency_result's and pooling's rule).
void set_sigma_from_replicates(FrequencyResult& fr);

// Runs every (frequency, replicate) pair of a design in parallel; results in input order, so
// the numbers do not depend on the thread count.
std::vector<FrequencyResult> run_frequencies(const Design& d, const std::vector<double>& frequencies,
                                             const ParallelOptions& opt = {});

// The band sweep: `points` equally spaced frequencies over the design's band.
SweepResult sweep(const Design& d, int points, const ParallelOptions& opt = {});
SweepResult summarize(const Design& d, std::vector<FrequencyResult> points);

std::vector<double> band_frequencies(const Design& d, int points);

}  // namespace pdamp
