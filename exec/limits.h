// Bounded resources: what a run will cost, estimated from the design before anything is
// allocated, and a wall-clock limit that stops a long command cleanly.
//
// The estimate mirrors compile_model's time step and the sizes of Model, State and Scratch
// (sim/model.h, sim/state.h, sim/integrate.h), but in double precision: a design whose step
// count or neighbour grid would overflow the simulator's integers is measured here, not
// overflowed there. It is an estimate: within a small factor of the truth, which is what a
// refusal at 10^10 particle-steps or at the machine's memory needs.
#pragma once

#include <atomic>
#include <condition_variable>
#include <mutex>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include "sim/design.h"

namespace pdamp {

// A run refused for its size. what() is one line with the estimate and how to go ahead anyway.
class ResourceError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

struct RunEstimate {
  double particles = 0;       // per simulation, all cavities
  double runs = 0;            // (frequency, replicate) simulations
  double steps = 0;           // time steps, summed over the runs (early stop can only shorten them)
  double particle_steps = 0;  // sum over runs of max(particles, 1) x steps: a structure alone costs one body
  double concurrent = 0;      // simulations in memory at once (threads, at most runs)
  double bytes_per_run = 0;   // Model + State + Scratch of one simulation [bytes]
  double bytes = 0;           // peak: every compiled Model plus the concurrent runs [bytes]
  double grid_cells = 0;      // neighbour-grid cells of one simulation (0: no grid, at most 64 per cavity)
  double grid_axis = 0;       // most grid cells along one side (sized beyond 4 particles per cavity)
  double placement_work = 0;  // worst-case pair tests of the random initial placement, per run
};

struct ResourceLimits {
  double max_particles = 1e8;
  // A run estimated to take longer than this on this machine is refused [s]: a day, so that runs
  // of hours go through (with the estimate printed) and only the absurd is stopped.
  double max_seconds = 86400;
  // Runs of fewer particle-steps are not timed: they take a minute or so at the slowest rates
  // measured (about 1e7 per thread-second), so measuring would cost more than it tells.
  double timed_above = 1e9;
  double max_bytes = 0;  // 0: the machine's memory (machine_memory_bytes)
  // The random sequential placement of sim/state.cpp tries up to 2000 n + 10^4 positions, each
  // against every particle placed so far: O(n^2), before the first step and without a stop check.
  double max_placement_work = 1e11;
};

// Physical memory of this machine, or the cgroup's memory limit when that is smaller [bytes].
double machine_memory_bytes();

// The cost of simulating `d` at each of `frequencies`, every replicate, on `threads` workers
// (0: all cores). Never throws for a validated design.
RunEstimate estimate_run(const Design& d, const std::vector<double>& frequencies, int threads);

// "2.1e+06 particle-steps (21 runs x 1.0e+05 steps x 1 particle), 12 MiB (2 runs at once)".
std::string describe(const RunEstimate& e);

// Throws ResourceError when the estimate is over a limit, unless `force`. A run that cannot be
// represented at all (steps or grid cells beyond the simulator's integer counters) is refused
// even with `force`.
void check_resources(const RunEstimate& e, const ResourceLimits& limits, bool force);

// Particle-steps per second of one thread on `d` at `frequency_hz`, measured on this machine by
// simulating the design from its start for about `seconds` of wall time (placement included,
// which only lowers the rate: the estimate errs long).
double measure_rate(const Design& d, double frequency_hz, double seconds = 0.15);

// Wall seconds of `e` at `rate` particle-steps per thread-second on its concurrent runs.
double estimated_seconds(const RunEstimate& e, double rate);
// "3.2 h", "14 min", "40 s", "2.5 days".
std::string human_seconds(double seconds);

// Throws ResourceError when `e` would take longer than limits.max_seconds at `rate`, unless
// `force`.
void check_time(const RunEstimate& e, double rate, const ResourceLimits& limits, bool force);

// Refuses a run whose numbers would mean nothing though the design passed validation: a
// measurement window of no time step at some frequency (sigma_x would come out 0, which reads
// as a perfect damper), or a bare response sigma_x0 that is not finite in the band (a held
// structure, structure.fixed, is exempt from the damping check). Throws DesignError naming
// the design's source and the field.
void check_meaningful(const Design& d, const std::vector<double>& frequencies);

// Sets `flag` once `seconds` of wall-clock time have passed, from a thread of its own; seconds
// <= 0 never fires. Destroying it cancels it (and joins the thread) without setting anything.
class Deadline {
 public:
  Deadline(double seconds, std::atomic<bool>& flag);
  ~Deadline();
  Deadline(const Deadline&) = delete;
  Deadline& operator=(const Deadline&) = delete;
  bool reached() const { return reached_.load(); }
  double seconds() const { return seconds_; }

 private:
  double seconds_;
  std::atomic<bool> reached_{false};
  std::mutex mu_;
  std::condition_variable cv_;
  bool cancel_ = false;
  std::thread thread_;
};

}  // namespace pdamp
