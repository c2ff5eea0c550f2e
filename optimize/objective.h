// The objective: a design point (dx, N, d, rho, a) -> R = max_band sigma_x / max_band sigma_x0
// with its standard error (docs/model.md sections 4 and 5).
//
// A dense sweep of the band per design is what a search cannot afford, so the band maximum is
// found by a peak search. By default (PeakMethod::model, model_search): a grid over the band and
// the hint, then samples where a model of sigma_x(f) fitted with the seeds' noise
// (optimize/peak_model.h) puts its upper bound highest, until that bound is within
// kModelAccuracy of the model's top. The bracket method (the rest of this paragraph): three frequencies
// around a hint (by default the bare structure's peak), the bracket extended until the largest sample is
// inside it (a step that doubles each time; where it lands on the band's edge and the edge is largest, the
// gap to its neighbour is halved until within a first step, so a top just inside the edge is not read at the
// edge), then refined (both midpoints, or the parabolic vertex: peak.refine) until the bracket is narrower
// than the resolution or the top is flat within the noise. When the samples are not single-peaked the search
// falls back to a coarse grid over the band and refines around its maximum. Samples from inside a plateau
// flanked by chaotic humps look single-peaked, so two guard runs (one seed each, a few percent of fn either
// side of the local peak) check beyond the bracket, and one that comes out higher sends the search to the
// grid too. A guard only has to tell whether it could beat the top: it runs the design's transient, then a
// window that stops at a coarse error (guard_design), and one that is not clearly below the top is measured
// again as a sample. The guards run in the first round, beside the three frequencies around the hint, so that
// round keeps the cores busy; a bracket that moves the top gets new guards around it. At small clearances the
// peak can be a narrow spike just below fn: the refinement goes on while the neighbours are significantly
// lower, so a spike inside the first bracket is followed; one outside every sample is missed, as by any grid.
//
// Noise: every design runs on the same seeds (common random numbers): replicate r of every
// design at every frequency uses replicate_seed(seed, r). The frequencies are screened with the
// first `peak.screen` replicates (one by default); the samples that could be the maximum are
// then brought up to the design's replicates, and R is the largest of those: the band maximum is
// located cheaply and measured with every seed, so no single seed decides it. sigma_x at a
// frequency is the mean over its replicates, its standard error the spread over seeds (never
// below the batch-means error); R's is that of the deciding sample. top_up() continues the same
// seed sequence (r = replicates, replicates + 1, ...) for candidates whose ranking matters. The
// runs are scheduled here, (frequency, replicate) pairs over a thread pool as in
// pdamp::run_frequencies, because run_frequencies always starts at replicate 0.
//
// Cache: design points are rounded to a resolution (1 micrometre) before anything runs, and
// every simulated (point, frequency, replicate) is kept, so no run is repeated in one Objective.
#pragma once

#include <atomic>
#include <chrono>
#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <set>
#include <tuple>
#include <vector>

#include "exec/runner.h"
#include "optimize/peak_fit.h"
#include "optimize/search_spec.h"
#include "sim/design.h"
#include "sim/run.h"

namespace pdamp::opt {

struct DesignPoint {
  double length = 0;     // dx [m]
  int count = 0;         // N per cavity
  double diameter = 0;   // d [m]
  double density = 0;    // rho [kg/m^3]
  double amplitude = 0;  // a [m]
  double clearance() const { return length - diameter; }
  auto key() const { return std::tuple(length, count, diameter, density, amplitude); }
  bool operator<(const DesignPoint& o) const { return key() < o.key(); }
  bool operator==(const DesignPoint& o) const { return key() == o.key(); }
};

struct Evaluation {
  DesignPoint point;
  double ratio = 0, ratio_stderr = 0;    // R and its standard error
  double peak_frequency = 0;             // where the largest sample is [Hz]
  double sigma_x0_max = 0;               // bare band maximum at this amplitude [m]
  std::vector<FrequencyResult> samples;  // every frequency measured for this point, ascending
  std::vector<FrequencyResult> guards;   // the guard runs, ascending (not samples: one seed, a
                                         // coarse window, never pooled with a full run)
  bool grid_fallback = false;            // the response was not single-peaked: a grid was used
  double vertex = 0;  // a bed's last sample, where R is read (PeakSpec::vertex_replicates) [Hz]; 0: none
  bool peak_fitted = false;  // R is a parabola's maximum (peak.estimate = fit), not a sample's
  bool peak_at_band_edge = false;
  int replicates = 0;  // at the peak frequency (more after top_up)
  int runs = 0;        // simulations this point cost
  double wall_seconds = 0;
  int index = -1;  // order of first evaluation in this Objective
};

// The sample that decides R: the one at the peak frequency, the one with the most replicates
// where several share it (a screening run and a full one). Null where none does (R read from a
// fitted parabola's top).
const FrequencyResult* deciding_sample(const Evaluation& e);

struct ObjectiveOptions {
  PeakSpec peak;
  int threads = 0;                          // 0: all cores
  const std::atomic<bool>* stop = nullptr;  // abandon runs (SIGINT)
  double resolution = 1e-6;                 // lengths rounded to this [m] so cache keys are exact
  // Where the runs go (threads, a checkpoint, MPI ranks); null: this process's `threads`.
  Runner* runner = nullptr;
};

// The spread of sigma_x over seeds, relative to the mean, pooled over the samples of one point
// that have two or more replicates (0 when none has). A run's batch error sees only the noise
// within its window; seeds can differ by more (different impact regimes from different starts),
// and a one-seed screening sample must not look more certain than the seeds are: the peak
// model and the top-up of samples that could be the maximum take each sample's error as
// seed_se, never below what that spread gives its replicates.
double seed_spread(const std::vector<FrequencyResult>& samples);
double seed_se(const FrequencyResult& s, double spread);

class Objective {
 public:
  // `base` is the design as the search evaluates it (search_design applied).
  Objective(Design base, ObjectiveOptions opt);

  // The point as it is evaluated: lengths rounded to the resolution.
  DesignPoint rounded(DesignPoint p) const;
  // The design at a point. Throws DesignError when the particles do not fit.
  Design design_at(const DesignPoint& p) const;
  // Whether a point can be simulated: d < dx, dy, dz and the particles can be placed.
  bool placeable(const DesignPoint& p) const;

  // R at a point (cached). `hint` is where the peak is expected [Hz]; 0: the bare peak. The
  // optimiser passes none: with a hint R would depend on the order points are visited (the peak
  // search can end on a different hump of a chaotic response), and R must be a function of the
  // point, the seeds and the settings alone.
  const Evaluation& evaluate(const DesignPoint& p, double hint = 0);
  const Evaluation* find(const DesignPoint& p) const;
  bool cached(const DesignPoint& p) const { return find(p) != nullptr; }

  // sigma_x at given frequencies with at least `replicates` replicates each (0: the design's);
  // cached, so the peak search's samples are reused.
  std::vector<FrequencyResult> at_frequencies(const DesignPoint& p, const std::vector<double>& f,
                                              int replicates = 0);

  // Adds `extra` replicates, continuing the seed sequence, at the frequencies whose samples are
  // within the noise of the maximum, and recomputes R. Returns the number of runs it cost.
  int top_up(const DesignPoint& p, int extra);

  // Every point evaluated, in the order first evaluated.
  std::vector<const Evaluation*> evaluations() const;
  int simulations() const { return runs_; }
  int cache_hits() const { return hits_; }
  double mean_evaluation_seconds() const;
  const Design& base() const { return base_; }
  // Seeds of replicates 0 .. n-1 (the same for every design and frequency).
  std::vector<std::uint64_t> seeds(int n) const;

 private:
  struct Job {
    double frequency;
    int first, count;    // replicates [first, first + count)
    bool guard = false;  // a guard run (guard_design), kept in guard_cache_
  };
  // The damping ratio of a warm start at frequency x for e (PeakSpec::warm_transient): the
  // equivalent linear damper's, interpolated between the samples and guards around x (the
  // nearest one's beyond them); 0: start as the design says.
  double warm_zeta(const Evaluation& e, const Design& d, double x) const;
  bool warm_zeta_possible(const Design& d) const;
  // Runs the jobs in parallel and pools the results into the cache. Throws SimulationError.
  void simulate(const DesignPoint& p, const Design& d, const std::vector<Job>& jobs);
  // Screens new frequencies f (clamped to the band) for e, brings the samples it already has at
  // f up to the same count, and, in the same round, runs the guards at the frequencies `guards`
  // not yet run (into e.guards).
  // `warm`: new samples may start warm (not the grid over the band, whose points are far apart).
  // `replicates`: seeds for each new sample (0: the screening count).
  void sample(Evaluation& e, const Design& d, std::vector<double> f, const std::vector<double>& guards = {},
              bool warm = true, int replicates = 0);
  // The model's peak search (PeakMethod::model): the grid over the band and the hint, then
  // samples where the model's upper bound is highest while it could still move the maximum.
  void model_search(Evaluation& e, const Design& d, double hint);
  // Brings the samples that could be the maximum up to the design's replicates.
  void settle(Evaluation& e, const Design& d);
  void refresh(Evaluation& e) const;  // samples from the cache
  void finish(Evaluation& e) const;
  // settle() and finish() a new evaluation, then cache it.
  const Evaluation& keep(std::unique_ptr<Evaluation> ev, std::chrono::steady_clock::time_point t0);

  Design base_;
  ObjectiveOptions opt_;
  std::unique_ptr<Runner> own_runner_;  // when opt_.runner is null
  Runner* runner_ = nullptr;
  std::map<DesignPoint, std::unique_ptr<Evaluation>> cache_;
  std::map<std::pair<DesignPoint, double>, FrequencyResult> freq_cache_;
  std::map<std::pair<DesignPoint, double>, FrequencyResult> guard_cache_;
  // The warm start a sample's runs use (its first round's, so later replicates pool the same runs).
  std::map<std::pair<DesignPoint, double>, double> warm_zeta_;
  std::map<std::pair<DesignPoint, double>, double> guard_zeta_;  // the same for guard runs
  // Samples run to a guard's precision (guard_design): a bed's flanks, which only place its vertex.
  std::set<std::pair<DesignPoint, double>> coarse_;
  // A large bed's vertex (PeakSpec::window_particles): from rest over the design's whole window.
  std::set<std::pair<DesignPoint, double>> whole_window_;
  int runs_ = 0, hits_ = 0, evals_ = 0;
  double eval_seconds_ = 0;
};

// The samples (ascending) with exactly `replicates` replicates (0: all), for fit_peak.
std::vector<PeakPoint> peak_points(const std::vector<FrequencyResult>& samples, size_t replicates = 0);

// The design a guard run uses: the design's transient, then a window that stops
// once the batch-means error of sigma_x is kGuardStderr (relative), after kGuardBatches
// batches at the soonest, whether or not the design stops its own windows early.
inline constexpr double kGuardStderr = 0.05;
inline constexpr int kGuardBatches = 4;
// A top is sharp (PeakSpec::sharp_points) where the equivalent linear structure's top could lose
// more than this between samples: half the 1 % target at worst (a top midway), a sixth on average.
// A tenth would refine the broad, chaotic tops of zeta 0.05 at 0.2 Hz spacings (0.4 %).
inline constexpr double kSharpLoss = 5e-3;
// The model's search stops when its upper bound (mean + kModelZ sd) anywhere in the band is
// within kModelAccuracy of its highest mean (half the 1 % a band maximum is wanted to), or is
// highest at a frequency already sampled (where only more seeds would help).
inline constexpr double kModelAccuracy = 5e-3;
inline constexpr double kModelZ = 2;
Design guard_design(const Design& d);
// The design screening runs (guards; a bed's flanks) use: guard_design's, and for a bed at
// PeakSpec::screen_steps_per_contact.
Design screen_design(const Design& d, const PeakSpec& ps);

// Pools replicates of the same frequency: mean, and standard error as run_frequencies gives it
// (spread over seeds, never below the batch-means error). `into` may be empty.
void pool(FrequencyResult& into, const FrequencyResult& more);

}  // namespace pdamp::opt
