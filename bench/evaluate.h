// The bench's evaluations: every configuration on every scene over seeds, its time and its
// error against the scene's reference.
//
// Timing: every seed of every configuration runs in one process, interleaved (seed-major), and
// the time reported is the particle-step work of the configuration times the best (smallest)
// seconds per particle-step over its seeds, a min-of-k that a machine shared with other jobs
// disturbs least. A configuration whose full evaluation is estimated longer than
// Options::max_seconds and whose work is fixed in advance (fixed window, dense sweep) is
// measured on a few frequencies and periods and scaled linearly; it then has no error. Each
// error is printed beside its noise floor (the standard errors of the configuration and of the
// reference, combined).
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "bench/reference.h"
#include "bench/scenes.h"
#include "bench/solvers.h"

namespace pdamp::bench {

struct Evaluation {  // one seed of one configuration
  std::uint64_t seed = 0;
  double ratio = nan, ratio_stderr = nan, peak_frequency = nan;
  // The same samples read by a parabola through the top (optimize/peak_fit.h), whatever the
  // configuration itself used: the largest sample's upward bias shows as ratio - ratio_fit.
  double ratio_fit = nan, ratio_fit_stderr = nan;
  double sigma_res = nan, sigma_res_stderr = nan;  // an extra run at the resonance, not timed
  double sigma_res_frequency = nan;                // where: the reference's resonance then [Hz]
  double wall_seconds = 0, cpu_seconds = 0;
  int threads = 0;            // worker threads it ran on: wall seconds compare only at one count
  double particle_steps = 0;  // of the R computation
  double flown_steps = 0;     // of particle_steps, those in free flight (the structure alone)
  double coarse_steps = 0;    // of particle_steps, those in coarse steps (simulation.rest_steps)
  int runs = 0, frequencies = 0;
  double window_periods = 0;                 // mean measurement window per run
  double energy_error = 0, max_overlap = 0;  // worst over runs
  // Every frequency the evaluation simulated: what its band maximum was taken from.
  struct Point {
    double frequency = 0, sigma_x = 0, sigma_x_stderr = 0, window_periods = 0;
    int replicates = 0;
  };
  std::vector<Point> samples;
};

struct Row {  // one scene x one configuration
  std::string scene, solver;
  int particles = 0;
  std::string status = "ok";  // "ok", "scaled", "skipped"
  std::string note;           // why scaled or skipped, early stop unavailable, ...
  std::vector<Evaluation> evals;
  double work = 0;            // particle-steps per evaluation (mean)
  double seconds = nan;       // work x best seconds per particle-step (min over seeds)
  double seconds_mean = nan;  // mean wall seconds per evaluation
  double cpu_seconds = nan;   // mean process CPU seconds per evaluation
  double rate = nan;          // particle-steps per wall second, best seed
  double window_periods = nan;
  Stat ratio, sigma_res, ratio_fit;
  ErrorStat ratio_error, sigma_error, ratio_fit_error;
  // sigma_res and sigma_error are over the evaluations whose sigma_x run was at this frequency:
  // all of them, or in a pool of runs made against different references the most that share one
  // the scene's reference measured (`sigma_seeds` of them).
  double sigma_frequency = nan;
  int sigma_seeds = 0;
  // Where each evaluation read R (a bed's vertex, or its largest sample), over the evaluations,
  // and the spread of it: a search that places its reading off the reference's top reads low.
  Stat peak_frequency;
  double peak_frequency_sd = nan;
  double energy_error = nan, max_overlap = nan;
};

struct Options {
  int seeds = 3;
  std::uint64_t seed_base = 1;
  int threads = 0;            // 0: all cores
  double max_seconds = 900;   // estimated wall seconds of one evaluation beyond which a fixed-work
                              // configuration is scaled and a variable one skipped
  double target = 0.01;       // accuracy target in R (relative)
  std::string reference_dir;  // bench/reference
  ProgressSink log;
};

struct SceneResult {
  Scene scene;
  bool have_reference = false;
  std::string reference_note;  // missing or stale
  Reference reference;
  std::vector<Row> rows;
  // The bench was stopped (stop flag) in this scene: its rows hold the seeds that finished, a row
  // with none is skipped, and no later scene was run. run_bench then returns what it has.
  bool stopped = false;
};

std::vector<SceneResult> run_bench(const std::vector<Scene>& scenes,
                                   const std::vector<const Solver*>& solvers, const Options& opt);

}  // namespace pdamp::bench
