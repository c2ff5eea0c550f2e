// The benchmark: run time against error, per scene and solver configuration (issue 4).
//
// A scene is a design file (bench/*.json, the one scene source). A solver configuration says how
// R of a design is computed: which integrator at which step, a fixed measurement window or an
// early stop, a dense band sweep or a peak search. Each configuration is a handful of plain
// fields, so an ablation is one field changed from its neighbour and its effect is one row of
// the table.
//
// Error is measured against a converged reference (Reference, bench/reference/NAME.json), made
// once per scene by make_reference() and committed: the paper's RK4 at a step where halving it
// changes sigma_x by less than 0.1 % over a horizon short enough that the trajectories have not
// yet parted (chaos), then sigma_x(f) near the band maximum over many seeds and long windows.
// Many particles make the motion chaotic, so every figure is a mean over seeds with its
// standard error, and each error is printed beside its noise floor (the standard errors of the
// configuration and of the reference, combined).
//
// Timing: every seed of every configuration runs in one process, interleaved (seed-major), and
// the time reported is the particle-step work of the configuration times the best
// (smallest) seconds per particle-step over its seeds, a min-of-k that a machine shared with
// other jobs disturbs least. A configuration whose full evaluation is estimated longer than
// Options::max_seconds and whose work is fixed in advance (fixed window, dense sweep) is
// measured on a few frequencies and periods and scaled linearly; it then has no error.
#pragma once

#include <atomic>
#include <cstdint>
#include <functional>
#include <limits>
#include <map>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "exec/runner.h"
#include "sim/design.h"

namespace pdamp::bench {

inline constexpr double nan = std::numeric_limits<double>::quiet_NaN();

enum class Method { sweep, peak };

struct Solver {
  std::string name;
  std::string summary;  // one line: what it is, what it switches
  Integrator integrator = Integrator::verlet;
  double steps_per_contact = 0;  // 0: the scene's own (simulation.steps_per_contact)
  double periods = 250, transient_periods = 50;
  double target_stderr = 0;       // > 0: early stop (simulation.target_stderr); 0: fixed window
  Method method = Method::sweep;  // dense band sweep, or opt::Objective's peak search
  int points = 21;                // sweep only
  bool fit = false;               // peak only: R from a parabola through the top (peak.estimate fit)
  int replicates =
      1;  // peak only: seeds at the samples near the top (screened with one, objective.h's settle)
  bool free_flight = false;  // simulation.free_flight: the structure alone while no contact is in reach
  bool cold = false;         // peak only: every run from rest (peak.warm_transient 0), as before session 8
  bool largest = false;  // peak only: R the largest sample (peak.vertex_replicates 0), as before session 8
  // peak only: a bed's screening runs at the scene's step (peak.screen_steps_per_contact 0)
  bool fine = false;
  // peak only: a bed of this many balls or more runs its vertex from rest over the whole window
  // (peak.window_particles); 0: never; -1: the default's
  int window_particles = -1;
  // peak only: such a bed places its vertex from flanks at least this fraction of the centre
  // (peak.vertex_flank); 0: from the first top three close enough; -1: the default's
  double vertex_flank = -1;
  // peak only: such a bed places its vertex from a step either side with this many seeds each
  // (peak.vertex_screen); 1: from the top three as found, one seed each; -1: the default's
  int vertex_screen = -1;
  // peak only: a few balls' refinement past max_points while the top is sharp (peak.sharp_points);
  // 0: cut by the budget, as before session 20; -1: the default's
  int sharp_points = -1;
  // The skips, forced (simulation.pair_search, skip_walls, skip_rotation): the cost of a stage
  // the scene does not need, with the answer unchanged. Empty: the automatic choice.
  std::string pair_search{};
  std::string walls{};    // "all": every wall for every particle each step; "cull": the early-out
  bool rotation = false;  // tangential forces and spin even where friction is zero
  int rest_steps = 1;     // simulation.rest_steps: resting contacts in coarse steps of this many; 1 off
  // Run only when named (--solver): a skip row on bed-1000 (brute force, 5e5 pairs a step) would
  // hold up a plain `pdamp bench` for hours and measures nothing the micro-benchmark does not.
  bool on_request = false;
};

// The built-in configurations: "paper", "default" and the ablations between them.
const std::vector<Solver>& solvers();
// A configuration's fields as JSON: what bench --json records and --pool compares.
nlohmann::json solver_settings(const Solver& s);
const Solver* find_solver(const std::string& name);

// Whether this build's design reader knows simulation.target_stderr (the early stop). Where it
// does not, a configuration asking for it runs with the fixed window and says so.
bool early_stop_available();

struct Scene {
  std::string name;  // the file's stem
  std::string path;
  Design design;  // --set overrides applied
};

// The bench's scenes (bench/scenes) and references (bench/reference): ./bench from the
// repository root, else the bench/ beside the running executable's build folder, else the
// source tree's.
std::string default_scene_dir();
std::string default_reference_dir();
// The *.json stems in `dir`, sorted.
std::vector<std::string> scene_names(const std::string& dir);
// A scene by name (dir/NAME.json) or by path (anything ending in .json). Throws DesignError.
Scene load_scene(const std::string& name_or_path, const std::string& dir,
                 const std::vector<Override>& sets = {});

// The design a configuration evaluates: the scene with the configuration's integrator, step,
// window and early stop, one replicate, seed `seed`. Throws DesignError.
Design configure(const Design& scene, const Solver& s, std::uint64_t seed);

// ---------------------------------------------------------------------------------------------
// Reference.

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
  // file kept them; a reference made before they were kept has the first seeds only as a mean
  // and a standard error, which pooled() takes exactly.
  std::vector<double> values;
};

// How high the largest of the points' means reads, relative to it, from their noise alone:
// E[max_i X_i] / max_i m_i - 1 with X_i ~ N(m_i, se_i), independent, at the measured means and
// standard errors (a plug-in estimate). R_ref is the largest point (read_top), so where the top
// is flat within the noise it reads high by about this much: two equal points by se / sqrt(pi),
// fig9-200's by about 0.4 % at 20 seeds (session 12). A diagnostic printed beside R_ref; the
// verdicts do not use it. 0 for one point; NaN where a point has no standard error.
double top_selection_bias(const std::vector<ReferencePoint>& points);

// The point with `more` seeds (the next replicates) pooled in: the mean and the sum of squared
// deviations recovered from (seeds, sigma_x, sigma_x_stderr) and updated as Chan et al. do, so
// the result is the mean and standard error over all seeds. Needs seeds >= 2 (a standard error
// over seeds, not the batch error of one run).
ReferencePoint pooled(const ReferencePoint& p, const std::vector<double>& more);

struct Reference {
  std::string scene;
  nlohmann::json scene_json;  // the scene's physics (name and description removed): staleness check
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
  // repeat; null in a reference made before session 11 until its first extension records them.
  nlohmann::json measure_settings;
  double sigma_x0_max = 0;
  double ratio = 0, ratio_stderr = 0;  // R_ref: the largest fine point over sigma_x0_max
  double resonance_frequency = 0;      // where it is: the bench's "resonance"
  double sigma_res = 0, sigma_res_stderr = 0;
  // The resonance again at half the step (twice the steps per contact), same seeds and window.
  double half_step_sigma = nan, half_step_change = nan, half_step_floor = nan;
  double cpu_seconds = 0;
  std::string command, created;
  // Seeds added later (extended()), oldest first: when, how many per point, the wall seconds
  // of its runs added up (each on one thread; more than their CPU where the machine was
  // shared), the command, and the points it added to (empty: every point).
  // cpu_seconds above stays the making's.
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
// The scene's physics as the staleness check compares it.
nlohmann::json scene_fingerprint(const Design& d);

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

struct ProgressSink {
  std::function<void(const std::string&)> line;  // a finished step, for stderr
  const std::atomic<bool>* stop = nullptr;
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
// 1 / sqrt(seeds), so a reference can be refined over several sessions without being made again.
Reference extended(const Reference& ref, const std::vector<opt::RunTask>& tasks,
                   const std::vector<RunResult>& results, const std::string& command);

// ---------------------------------------------------------------------------------------------
// Bench.

struct Stat {
  double mean = nan, stderr_ = nan;
  int n = 0;
};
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

// Reads dir/NAME.json; false (and why, in `note`) when it is missing or for another scene.
bool load_reference(const std::string& dir, const Scene& scene, Reference& out, std::string& note);

// The seeds of several bench runs (their --json output) pooled per scene and configuration,
// against the references in opt.reference_dir as they are now: a noise floor that one session
// cannot bring down is brought down by runs on other seeds, in other sessions. Refused
// (std::runtime_error naming the file): a file that is not bench output, a scene run on other
// physics than its file has now, a configuration whose summary differs between files, a seed in
// two files. Timing columns pool too (the best seconds per particle-step over all seeds), so
// pool runs of one machine. sigma_x at the resonance is compared where every seed ran it at one
// frequency that the reference measured.
//
// `as` renames configurations, old name to new, for rows that a bench of an earlier build ran
// under a name it has since given up (session 11's `bed-window`, which is today's `default`
// wherever the session-12 flank rule did not fire), or, with OLD = NEW, under an earlier
// version of NEW (another summary): such a row pools as the named configuration of this build,
// under its summary, and is refused if the row recorded settings that are not that
// configuration's. The settings record a row's switches, not what the default of each was, so
// the rename is the caller's word that the change did not touch those evaluations; the note
// says which files came in under it. An OLD that no file has is refused.
struct PooledFile {
  std::string path;
  nlohmann::json json;
};
std::vector<SceneResult> pool(const std::vector<PooledFile>& files, const std::string& scene_dir,
                              const Options& opt, const std::map<std::string, std::string>& as = {});

// Output.
nlohmann::json to_json(const std::vector<SceneResult>& r, const Options& opt);
std::string to_csv(const std::vector<SceneResult>& r);
std::string table(const std::vector<SceneResult>& r, const Options& opt);
// Speed factors of `fast` over `slow` per scene where both ran: "default vs paper".
std::string speed_factors(const std::vector<SceneResult>& r, const std::string& fast,
                          const std::string& slow);
// A gnuplot picture: |error of R| against time per scene, one panel each, the Pareto front drawn.
// `path` ends in .svg or .png; written atomically. Throws std::runtime_error when gnuplot fails.
void plot(const std::vector<SceneResult>& r, const std::string& path);

// ---------------------------------------------------------------------------------------------
// The LAMMPS peer (bench/peers/lammps): the same particles, stiffness and step in both codes.

struct PeerCase {
  int n = 16;
  double d = 0.006, dx = 0.040, dy = 0.060, dz = 0.060, skin = 0.001;
};

struct PeerOptions {
  std::string peer_dir;  // gen_scene.py, in.damper
  std::string lmp = "lmp";
  std::string python = "python3";
  double dt = 5e-6, duration = 2.0;  // [s]; 400 000 steps, as the peer's README measured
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
