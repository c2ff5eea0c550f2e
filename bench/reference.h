// The converged references the bench measures error against (bench/reference/NAME.json), made
// once per scene by make_reference() and committed: the paper's RK4 at a step where halving it
// changes sigma_x by less than 0.1 % over a horizon short enough that the trajectories have not
// yet parted (chaos), then sigma_x(f) near the band maximum over many seeds and long windows.
// Many particles make the motion chaotic, so every figure is a mean over seeds with its
// standard error; a reference's noise floor falls as more seeds are pooled into its points
// (extension_tasks, extended) without making it again.
#pragma once

#include <cstdint>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "bench/scenes.h"
#include "exec/runner.h"
#include "sim/design.h"
#include "sim/run.h"

namespace pdamp::bench {

// ---------------------------------------------------------------------------------------------
// Means over seeds, and errors against a reference.

struct Stat {
  double mean = nan, stderr_ = nan;  // NaN: no finite value (mean), fewer than two (stderr_)
  int n = 0;
};
// The mean and standard error (sim/stats.h) of the finite values of x.
Stat stat_of(const std::vector<double>& x);

// Relative error of a mean against the reference, with its noise floor, and the verdict against
// the accuracy target: "ok" (|error| + 2 floor <= target), "ok?" (consistent with the target,
// but the noise does not resolve it: |error| - 2 floor <= target < |error| + 2 floor), "FAIL"
// (|error| - 2 floor > target), "" (not measured). One seed, whose own spread is unknown, reads
// "ok?" or "FAIL?".
struct ErrorStat {
  double error = nan, floor = nan;
  std::string verdict;
};
ErrorStat error_of(const Stat& s, double ref, double ref_stderr, double target);

// ---------------------------------------------------------------------------------------------
// The reference.

// One row of the step-convergence check: sigma_x over the first `periods` periods from one
// start (seed), at one frequency, for an integrator at a resolution.
struct ConvergenceRow {
  std::string integrator;
  double steps_per_contact = 0, dt = 0;
  double sigma_x = 0;
  double change = nan;     // |sigma_x / sigma_x(twice the resolution, same integrator) - 1|
  double vs_finest = nan;  // |sigma_x / sigma_x(finest RK4) - 1|
};

struct ReferencePoint {
  double frequency = 0;
  double sigma_x = 0, sigma_x_stderr = 0;  // mean over seeds, standard error over seeds
  int seeds = 0;
  // sigma_x of the last values.size() replicates (seeds - values.size() .. seeds - 1), where the
  // file keeps them; seeds without a value are known only through the mean and the standard
  // error, which pooled() takes exactly.
  std::vector<double> values;
};

// How high the largest of the points' means reads, relative to it, from their noise alone:
// E[max_i X_i] / max_i m_i - 1 with X_i ~ N(m_i, se_i), independent, at the measured means and
// standard errors (a plug-in estimate). R_ref is the largest point (read_top), so where the top
// is flat within the noise it reads high by about this much: two equal points by se / sqrt(pi),
// fig9-200's by about 0.4 % at 20 seeds. A diagnostic printed beside R_ref; the verdicts do not
// use it. 0 for one point; NaN where a point has no standard error.
double top_selection_bias(const std::vector<ReferencePoint>& points);

// The point with `more` seeds (the next replicates) pooled in: the mean and the sum of squared
// deviations recovered from (seeds, sigma_x, sigma_x_stderr) and updated as Chan et al. do, so
// the result is the mean and standard error over all seeds. Needs seeds >= 2 (a standard error
// over seeds, not the batch error of one run).
ReferencePoint pooled(const ReferencePoint& p, const std::vector<double>& more);

struct Reference {
  std::string scene;
  nlohmann::json scene_json;  // the scene's physics (scene_fingerprint): staleness check
  // Step convergence.
  double check_frequency = 0, check_periods = 0;
  std::vector<std::uint64_t> check_seeds;
  std::vector<ConvergenceRow> convergence;  // first check seed
  double check_spread = nan;                // largest |change| of the chosen step over all check seeds
  std::string integrator;                   // of the measurement: "rk4" (or "verlet" where RK4 is too costly)
  double steps_per_contact = 0;
  std::string how;  // one paragraph: how convergence was established
  // Locating the band maximum (coarse) and measuring around it (fine).
  double locate_periods = 0, locate_transient = 0;
  int locate_seeds = 0;
  std::vector<ReferencePoint> locate;
  double periods = 0, transient_periods = 0;
  int seeds = 0;
  std::vector<ReferencePoint> points;
  // The measurement's simulation settings (measurement_settings), which an extension must
  // repeat; null where the file does not record them, until its first extension does.
  nlohmann::json measure_settings;
  double sigma_x0_max = 0;
  double ratio = 0, ratio_stderr = 0;  // R_ref: the largest fine point over sigma_x0_max
  double resonance_frequency = 0;      // where it is: the bench's "resonance"
  double sigma_res = 0, sigma_res_stderr = 0;
  // The resonance again at half the step (twice the steps per contact), same seeds and window.
  double half_step_sigma = nan, half_step_change = nan, half_step_floor = nan;
  double cpu_seconds = 0;
  std::string command, created;
  // Seeds added by extended(), oldest first: when, how many per point, the wall seconds of its
  // runs added up (each on one thread; more than their CPU where the machine was shared), the
  // command, and the points it added to (empty: every point). cpu_seconds above stays the
  // making's.
  struct Extension {
    std::string created;
    int seeds = 0;
    double run_seconds = 0;
    std::string command;
    std::vector<double> frequencies;
  };
  std::vector<Extension> extensions;
};

nlohmann::json to_json(const Reference& r);
Reference reference_from_json(const nlohmann::json& j);

// Reads dir/NAME.json; false (and why, in `note`) when it is missing or for another scene.
bool load_reference(const std::string& dir, const Scene& scene, Reference& out, std::string& note);

struct ReferencePlan {
  double check_periods =
      0;  // 0: automatic (the longest horizon of 16, 8, 4, 2, 1, 0.5 periods that converges)
  int check_seeds = 2;
  std::vector<double> check_resolutions = {50, 100, 200, 400};  // steps per contact, RK4
  int locate_points = 11;
  double locate_periods = 150, locate_transient = 50;
  int locate_seeds = 1;
  int fine_points = 3;         // odd: the coarse maximum and neighbours
  double fine_spacing = 0.01;  // fraction of fn between fine points
  double resolution = 0.001;   // refine the maximum down to this spacing (fraction of fn)
  bool stat_check = true;      // measure the resonance again at half the step
  double periods = 450, transient_periods = 50;
  int seeds = 8;
  std::string integrator = "auto";  // "rk4", "verlet", "auto": rk4 unless its estimate exceeds budget_seconds
  // Measure exactly these frequencies [Hz], ascending (no coarse sweep, no extension, no
  // refinement); empty: locate and refine as above.
  std::vector<double> frequencies;
  double budget_seconds = 3600;  // CPU seconds the measurement may take with RK4 before "auto" picks Verlet
};

Reference make_reference(const Scene& scene, const ReferencePlan& plan, int threads, const ProgressSink& log);

// The seed family of a reference's measurement: replicate k of every point runs from
// replicate_seed(reference_measure_seed, k).
inline constexpr std::uint64_t reference_measure_seed = 7779;

// What extend_reference runs: `seeds` more replicates at every measured point of `ref`, with
// the integrator, step and window the reference names (not the caller's), replicates
// p.seeds .. p.seeds + seeds - 1, seed-major so that a run stopped part-way has spent its time
// evenly over the points. The tasks point into `design`, which must outlive them.
Design reference_measure_design(const Scene& scene, const Reference& ref);
// A measurement design's simulation section less its seed and replicates: everything else a
// run's result depends on beside the physics (integrator, step, window, batches, early stop...).
nlohmann::json measurement_settings(const Design& d);
// `at` restricts the runs to those of the reference's points (Hz; empty: every point), so that
// the seeds go where they can still move R_ref: a point far below the top changes it only by the
// small chance that it is the top. A frequency that is not one of the points is refused
// (std::invalid_argument, naming it and the points).
std::vector<opt::RunTask> extension_tasks(const Reference& ref, const Design& design, int seeds,
                                          const std::vector<double>& at = {});

// The reference with points added at `add` (Hz), each with no seeds yet: extension_tasks at
// those frequencies then measures them from replicate 0 with the reference's settings, and
// extended() pools their first seeds (two or more). Where the top point is the highest or lowest
// frequency measured, the reference has not bracketed its maximum; this is how it is made to.
// A frequency outside the scene's band or already a point is refused (std::invalid_argument).
Reference with_new_points(const Reference& ref, const Design& scene, const std::vector<double>& add);

// The reference with those runs' sigma_x pooled into its points (results in extension_tasks'
// order); R_ref, the resonance and its sigma_x are read again from the pooled points, and the
// extension is recorded with `command`. A noise floor too large to resolve a target falls as
// 1 / sqrt(seeds), so a reference can be refined in several runs without being made again.
Reference extended(const Reference& ref, const std::vector<opt::RunTask>& tasks,
                   const std::vector<RunResult>& results, const std::string& command);

}  // namespace pdamp::bench
