// The design's "search" section: what the optimiser searches, under which limits and budget.
//
// sim/ keeps the section as raw JSON (Design::search); it is read and validated here, in one
// place, with the same rules as the rest of the design file: every key read or rejected, every
// value checked, errors naming the file, the JSON path and the value (pdamp::DesignError).
//
//   "search": {
//     "mass_ratio": 0.027,          mu = N units rho pi d^3 / (6 M); default: the design's own
//     "material": "fixed",          "fixed": density = particles.density, d follows from N and mu
//                                   "free": d searched within "diameter", density derived from
//                                           N, d and mu, kept within "density"
//     "length": [0.010, 0.060],     dx bounds [m]; default [1.05 d, 2 container.length]
//     "count": [16, 16],            candidate particle counts, an integer range [lo, hi] ...
//     "counts": [4, 8, 16],         ... or an explicit list (not both); default: particles.count
//     "diameter": [lo, hi],         free material only [m]
//     "density": [lo, hi],          free material only [kg/m^3]
//     "filling_max": 0.5,           volumetric filling ratio limit (at most 0.5, the simulator's)
//     "algorithm": "cobyla",        "cobyla" | "sbplx" | "grid" (a dense scan of the same objective)
//     "max_evals": 12,              design evaluations of the search, all counts together
//     "time_limit": 0,              wall-clock limit of the whole command [s]; 0: none
//     "length_tolerance": 0,        stop when dx moves less than this [m]; 0: 0.05 sigma_x0
//     "diameter_tolerance": 0,      the same for d (free material) [m]; 0: 0.02 d
//     "noise_factor": 1,            an improvement smaller than this many standard errors is noise
//     "stall": 5,                   stop after this many evaluations without a real improvement
//     "presample": 3,               coarse start: this many dx values spread over the bounds first,
//                                   the local search from the best (search.h); 0: the design's own
//     "confirm_replicates": 2,      extra replicates for the best candidates at the end (0: none)
//     "confirm_candidates": 2,      how many candidates get them
//     "simulation": { "periods": 70, "transient_periods": 40, "replicates": 2,
//                     "steps_per_contact": 50 },  each the design's own when absent
//     "peak": { "step": 0.01, "resolution": 0.002, "max_points": 6, "grid": 9, "flat": 1, "guard": 0.05,
//               "screen": 1, "refine": 2 },
//     "robustness": { "tolerance": 0.1, "clearance_step": 0, "max_evals": 0,
//                     "amplitude": true, "amplitude_factor": 1.5, "amplitude_evals": 0 },
//     "report": { "curve_points": 7 }
//   }
#pragma once

#include <algorithm>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "sim/design.h"

namespace pdamp::opt {

enum class Algorithm { cobyla, sbplx, grid };
enum class Material { fixed, free };

const char* algorithm_name(Algorithm a);
// Throws DesignError naming `where` when `name` is not an algorithm.
Algorithm parse_algorithm(const std::string& name, const std::string& where);

struct Range {
  double lo = 0, hi = 0;
  bool contains(double x) const { return x >= lo && x <= hi; }
};

// The peak search of one design point (objective.h). model: a grid over the band, then samples
// where a model of sigma_x(f) fitted with the seeds' noise says the maximum could still be
// (optimize/peak_model.h); bracket: bracket the band maximum from three frequencies around the
// bare peak, refine it, fall back to a grid when the response is not single-peaked.
enum class PeakEstimate { max, fit };
enum class PeakMethod { model, bracket };

struct PeakSpec {
  PeakMethod method = PeakMethod::model;
  // model: grid over the band first, then up to max_points samples where the model's upper
  // bound is highest, on a candidate grid `resolution` x fn apart. The settings from `flat` down
  // (guards, beds' vertex, sharp tops) are the bracket method's.
  double step = 0.01;         // half-spacing of the first three frequencies, fraction of fn
  double resolution = 0.002;  // stop refining when the bracket is narrower than 2 x this x fn
  int max_points = 6;         // frequencies per design point past the grid (model) or in all (bracket)
  int grid = 9;               // coarse grid over the band (model: always; bracket: where not single-peaked)
  double flat = 1.0;          // stop refining when both neighbours are within flat x stderr of the peak
  int refine = 2;             // frequencies per refinement step: 2, both midpoints; 1, the parabolic
                              // vertex (a setting, not the core count, so results do not depend on it)
  int screen = 1;             // replicates the frequencies are screened with; the samples that could
                              // be the maximum then get all of the design's. 0: all from the start
  double guard = 0.05;        // one-seed guard runs at the local peak +- guard x fn; one that comes out
                              // higher sends the search to the grid (a plateau flanked by chaotic
                              // humps looks single-peaked from inside). 0: no guards
  // How R is read off the samples: max, the largest sample (the paper's way, biased upwards
  // by the noise on a flat top); fit, the maximum of a parabola through the largest sample and
  // up to two neighbours each side within step x fn (optimize/peak_fit.h).
  PeakEstimate estimate = PeakEstimate::max;
  // A bed: a cavity of at least bed_particles balls. Its response is noisy and smooth, and it
  // forgets its start within a few periods; one or a few balls can have several steady states,
  // which one a run finds depending on the start (docs/model.md section 3), and sharp peaks, so
  // the settings below apply to beds only. Measurements behind each default: docs/benchmarks.md.
  // - warm_transient: a sample run after the first round starts on the steady orbit of the linear
  //   structure that has the response the samples around it measured (damping ratio
  //   interpolated between theirs, sim/response.h), particles moving with the container, and
  //   discards warm_transient periods instead of the design's transient (its window is the
  //   design's): a bed started on that orbit settles within 20 periods. 0, or a design that does
  //   not start at rest with a longer transient: off.
  // - vertex_replicates: the refinement ends at the vertex of the parabola through the top three
  //   samples, measured with this many fresh seeds, and R is read there: the largest of noisy
  //   samples is biased upwards by the noise (peak_fit.h), a mean at a point chosen by its
  //   neighbours is not. 0: the refinement as for a few balls.
  // - screen_steps_per_contact: the screening runs (the guards; with the vertex on, the flanks,
  //   which only place it) run at this many steps per contact, or the design's if fewer, unless
  //   the design fixes simulation.time_step: they need 5 % (kGuardStderr), and 25 steps per
  //   contact moves sigma_x by well under 1 % and closes the energy ledger to 1.5 % at worst.
  //   0: the design's step.
  // - window_particles: a bed of at least this many balls runs its vertex from rest over the
  //   design's whole window (its transient, no early stop), and screens from rest with every
  //   sample but the vertex a screening run. Such a bed can settle for hundreds of periods, so R,
  //   defined over the window (docs/model.md section 4), must be the window's and not that of the
  //   settled state a warm, early-stopped run reads; warm starts also tilt its screening curve
  //   toward low frequency. 100 leaves baseline-16 (16 balls, settled within the transient) on
  //   the warm path. 0: off.
  // - vertex_flank: such a bed reads its vertex from a top three whose flanks are at least this
  //   fraction of the centre, halving the spacing until they are (within max_points): a parabola
  //   places the top of a resonance well only near it, and at 0.85 the placement costs at most
  //   0.05 % of R on a Lorentzian top. The flanks are cheap screening runs. 0: off; and off with
  //   refine 1, which moves one point at a time and does not halve the spacing.
  // - vertex_screen: the vertex is placed by the parabola through the top sample and the samples
  //   one first step (step x fn) either side, each brought to this many seeds; the centre moves a
  //   step while a neighbour comes out above it, and the spacing halves while a neighbour is
  //   below vertex_flank of it. A flat top is placed by its flanks' slope, which one seed's spread
  //   hides: 6 seeds a full step either side lose 0.2 % of R on a top of fig9-200's shape, one
  //   seed 1.4 % (tests/vertex_placement_test.cpp). 0 or 1: the top three as found.
  int bed_particles = 8;
  double warm_transient = 20;
  int vertex_replicates = 2;
  double screen_steps_per_contact = 25;
  int window_particles = 100;
  double vertex_flank = 0.85;
  int vertex_screen = 6;
  // A design of fewer than bed_particles balls a cavity: max_points does not cut its refinement
  // while the top is still sharp; up to sharp_points more frequencies finish it, both midpoints
  // a round (refine 2), down to a quarter of the resolution. Sharp by the samples (a neighbour of
  // the largest below it by more than z = 2 max(1, flat) of their standard errors) and by the
  // equivalent linear structure (zeta / R: its top midway across the wider side would lose more
  // than kSharpLoss, half the target), so that a chaotic top's scatter is not chased (one run's
  // batch error understates its spread over seeds). One or a few balls can have a top far
  // narrower than the first step and runs that cost little (single-nograv's falls 1 % within
  // 0.008 Hz; docs/benchmarks.md), so a few more frequencies are cheap and read R near it. 0: off.
  int sharp_points = 6;
  // The frequencies a design of `particles` balls a cavity may add past max_points for a sharp top.
  int sharp_budget(int particles) const { return particles < bed_particles ? std::max(0, sharp_points) : 0; }
};

struct RobustnessSpec {
  double tolerance = 0.1;         // R <= R_opt (1 + tolerance) defines the margin (docs/model.md section 5)
  double clearance_step = 0;      // first step of the clearance scan [m]; 0: 0.5 sigma_x0
  int max_evals = 0;              // clearance scan evaluations, both sides together; 0: until bisected
  bool amplitude = true;          // also scan the excitation amplitude (paper Figure 16)
  double amplitude_factor = 1.5;  // geometric step of the amplitude scan
  int amplitude_evals = 0;        // amplitude scan evaluations, both sides together; 0: until bisected
};

struct SimulationOverride {
  double periods = 0;             // 0: the design's own
  double transient_periods = -1;  // < 0: the design's own
  int replicates = 0;             // 0: the design's own
  double steps_per_contact = 0;   // 0: the design's own (a coarser step for the search only)
};

struct SearchSpec {
  double mass_ratio = 0;
  Material material = Material::fixed;
  Range length, diameter, density;
  std::vector<int> counts;  // candidate particle counts per cavity, ascending, distinct
  double filling_max = 0.5;
  Algorithm algorithm = Algorithm::cobyla;
  int max_evals = 12;
  double time_limit = 0;
  double length_tolerance = 0, diameter_tolerance = 0;
  double noise_factor = 1;
  int stall = 5;
  int presample = 3;
  int confirm_replicates = 2;
  int confirm_candidates = 2;
  SimulationOverride simulation;
  PeakSpec peak;
  RobustnessSpec robustness;
  int curve_points = 7;
};

// Reads and validates design.search against the design (mass ratio fits, bounds non-empty,
// algorithm known). Throws DesignError: "FILE: search.PATH: problem (got VALUE)".
SearchSpec read_search_spec(const Design& d);
// The same, adding to `keys_read` the dotted path of every key it looks up (see design_from_json).
SearchSpec read_search_spec(const Design& d, std::set<std::string>* keys_read);

// The settings as JSON, for reports and reproduction.
nlohmann::json to_json(const SearchSpec& s);

// The design the search evaluates: the design with search.simulation applied.
Design search_design(const Design& d, const SearchSpec& s);

// Particle diameter that gives mass ratio mu with n particles per cavity of density rho.
double diameter_for(const Design& d, double mu, int n, double rho);
// Density that gives mass ratio mu with n particles per cavity of diameter dp.
double density_for(const Design& d, double mu, int n, double dp);

}  // namespace pdamp::opt
