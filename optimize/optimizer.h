// The design search: from a design and its search settings to an optimum, its robustness and
// the curves a report shows. Uses the objective (objective.h), the NLopt wrapper (search.h) and
// the scans (robustness.h); holds no physics.
//
// The particle count N is an integer and is treated as one: an outer loop runs the continuous
// search (dx, and d with free material) once per candidate count, each with an equal share of
// the evaluations left, starting from the design's own gap clearance; the best count wins.
// Nothing is ever evaluated at a fractional N.
//
// Constraints (docs/model.md section 5). Fixed material: d follows from N and mu, so d < dy, d < dz
// decide whether a count is possible at all, and d < dx and the filling limit become a lower
// bound on dx: both algorithms get bounds (COBYLA the constraints too). Free material: the
// density range becomes bounds on d; d < dx and the filling limit are coupled, so COBYLA takes
// them as inequality constraints and Sbplx as the wrapper's penalty.
//
// The local search starts from the best of a few dx values spread over the bounds (presample,
// search.h) rather than from the design's own clearance alone: R(clearance) is V-shaped and
// noisy, and a local method follows whatever slope it sees first.
//
// Time: the whole command shares one deadline (time_limit): the search may run to 55 % of it,
// the confirmation and the clearance scan to 85 %, the amplitude scan to 95 %, the response
// curve to the end. A phase starts a new evaluation only if the mean evaluation time still fits.
#pragma once

#include <atomic>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "optimize/objective.h"
#include "optimize/robustness.h"
#include "optimize/search.h"
#include "optimize/search_spec.h"

namespace pdamp::opt {

struct HistoryEntry {
  int index = 0;      // evaluation order (fresh evaluations only)
  std::string phase;  // "search", "clearance", "amplitude"
  DesignPoint point;
  double ratio = 0, ratio_stderr = 0, peak_frequency = 0;
  double best_so_far = 0;  // best feasible R of the search so far
  int runs = 0;
  bool grid_fallback = false;
  double seconds = 0;  // since the start
};

struct CountSearch {
  int count = 0;
  bool feasible = false;
  std::string note;                  // why a count was skipped
  double diameter = 0, density = 0;  // fixed material: what N implies
  double clamped_from = 0;  // > 0: search.length's lower bound, raised to what holds the particles [m]
  Outcome outcome;
};

struct Optimum {
  Evaluation eval;  // the point and its samples (after the confirmation top-up)
  double gap_clearance = 0, gap_clearance_normalized = 0;
  double filling_ratio = 0, mass_ratio = 0;
  bool feasible = false;
  std::vector<std::string> violations;  // empty when feasible
  bool settled = true;                  // every run of the sample that decides R settled
  // R at the deciding frequency from the confirmation's seeds alone, which did not choose the
  // design (its search reading is biased low by the choice); fresh_seeds 0: none.
  double fresh_ratio = 0, fresh_ratio_stderr = 0;
  int fresh_seeds = 0;
  std::string found_in = "search";  // the phase whose evaluation it is: search, clearance, amplitude
  // Where the optimum sits on a bound of the search a designer can widen ("search.length lower
  // bound 10 mm"), one entry per bound; empty when it is inside.
  std::vector<std::string> on_bound;
};

// A candidate of the confirmation step: its R as the search read it, and on the pooled seeds after
// the extra replicates. The optimum is the confirmed candidate with the lowest pooled R, which
// need not be the search's lowest reading (a reading low on its own seeds' noise).
struct Confirmation {
  DesignPoint point;
  double ratio_before = 0, ratio_stderr_before = 0;
  int replicates_before = 0;
  double ratio = 0, ratio_stderr = 0, peak_frequency = 0;
  int replicates = 0;
  bool chosen = false;
};

struct OptimizeResult {
  SearchSpec spec;
  Design design;  // as evaluated: search.simulation applied
  Optimum best;
  bool found = false;
  std::vector<CountSearch> counts;
  Margin clearance, amplitude;
  bool have_amplitude = false;
  std::vector<FrequencyResult> response;  // the optimum over the band (samples and the curve grid)
  double response_max_ratio = 0;          // largest sample of the response curve / sigma_x0 max
  std::vector<Evaluation> line;           // evaluations on the optimum's clearance line, ascending
  std::vector<HistoryEntry> history;
  std::vector<Confirmation> confirmations;  // in the order confirmed (lowest search reading first)
  bool confirmation_cut = false;            // the time limit stopped it before every candidate
  std::vector<std::uint64_t> seeds;         // replicates 0 .. replicates + confirm_replicates - 1
  int evaluations = 0, simulations = 0, cache_hits = 0;
  double sigma_x0_max = 0;
  double wall_seconds = 0;
  std::string stop_reason;
  std::vector<std::string> notes;
};

struct RunOptions {
  int threads = 0;
  const std::atomic<bool>* stop = nullptr;
  Runner* runner = nullptr;  // where the runs go (ObjectiveOptions::runner); null: `threads` here
  bool clearance = true;     // clearance scan (the robustness margin in dx)
  bool amplitude = true;     // amplitude scan (if the spec asks for it)
  bool curve = true;         // response curve of the optimum over the band
  std::optional<double> start_clearance;                                    // [m]; default: the design's own
  std::function<void(const HistoryEntry&, const OptimizeResult&)> on_eval;  // progress
};

// Constraint check of a point against the spec (docs/model.md section 5); empty when feasible.
std::vector<std::string> violations(const Design& d, const SearchSpec& s, const DesignPoint& p);

// How confirmed designs are ranked: R plus its standard error, the upper one-sigma bound of the
// mean over seeds. Of two designs that read alike, the one whose seeds agree wins, and a design
// that works only from some starts (its seeds split between states, a large spread) is not
// chosen for a mean its seeds do not share.
inline double ranking(double ratio, double ratio_stderr) {
  return ratio + ratio_stderr;
}

// Of `all`, the eligible evaluation with the lowest R among those that read lower than `current`
// by more than the noise (2 noise_factor combined standard errors); null when none does.
const Evaluation* lower_than(const std::vector<const Evaluation*>& all, const Evaluation& current,
                             double noise_factor, const std::function<bool(const Evaluation&)>& eligible);

OptimizeResult optimize_design(const Design& d, const SearchSpec& s, const RunOptions& o = {});

}  // namespace pdamp::opt
