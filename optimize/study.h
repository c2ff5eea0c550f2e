// Parametric studies: R over a grid of one or two design fields, each point evaluated like the
// optimiser's objective (optimize/objective.h: peak search over the band, common random numbers,
// R with its standard error over the design's seeds), with EME, impact ratios and the filling
// ratio at the frequency that decides R. Paper section 4 is a set of such studies.
//
// A field is any path `--set` takes (a leaf of the design JSON: "contact.restitution",
// "particles.count", ...) or a derived one, defined against sigma_x0, the bare structure's
// closed-form band maximum at the point's own excitation and damping (docs/model.md section 4):
//
//   sigma_x0              [m]                   scales the amplitude so the bare band maximum is v
//                                               (holds the bare response while the damping varies)
//   clearance_normalized  (dx - d) / sigma_x0   sets dx = d + v sigma_x0 (the paper's gap clearance)
//   length_normalized     dx / sigma_x0         sets dx = v sigma_x0 (paper Fig. 12(a))
//   diameter_normalized   d / sigma_x0          sets d = v sigma_x0
//   width_normalized      dy / sigma_x0         sets dy = v sigma_x0 (the paper's dy / sigma_x0 = 10)
//   mass_ratio            mu = N units rho pi d^3 / (6 M), reached by changing the particle field
//                         named by the study's mass_by (count, diameter or density)
//
// mass_by also keeps the mass ratio fixed while other particle fields vary: with mass_by set and
// no mass_ratio assigned, every point has the base design's mu. The three choices are the
// paper's three ways of reaching a mass ratio (section 4.3): "count" keeps the material and size
// (N rounded to the nearest integer, at least 1, so mu is then only approximately reached; the
// point's actual mu is reported), "diameter" keeps material and count, "density" keeps count and
// size (the material follows).
//
// A point's design is built in one fixed order, whatever the order on the command line: plain
// paths; sigma_x0; diameter_normalized; mass_ratio / mass_by; width_normalized; clearance_normalized or
// length_normalized. So the clearance is always taken from the final diameter, and every
// normalisation uses the sigma_x0 of the point's own amplitude, damping and band.
//
// Results: a CSV written in grid order once every point is done. While the study runs, each
// finished simulation goes to the checkpoint beside the CSV (exec/runner.h's journal), so a
// stopped study loses only the simulations in flight and --resume answers the rest from it. The
// checkpoint's identity is the study's hash, which covers the base design (after overrides), the
// fixed assignments, mass_by and the peak-search settings: a checkpoint from another design or
// other settings is refused.
#pragma once

#include <atomic>
#include <cstdint>
#include <functional>
#include <map>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "exec/runner.h"
#include "optimize/search_spec.h"
#include "sim/design.h"

namespace pdamp::opt {

// A study that cannot run as written (bad --vary, a conflict between fields, a foreign CSV).
class StudyError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

enum class Derived {
  none,
  sigma_x0,
  clearance_normalized,
  length_normalized,
  diameter_normalized,
  width_normalized,
  mass_ratio
};
enum class MassBy { none, count, diameter, density };

const char* mass_by_name(MassBy m);
// "count", "diameter", "density" or "none"; throws StudyError naming `where`.
MassBy parse_mass_by(const std::string& text, const std::string& where);

// One field with the values it takes.
struct FieldValues {
  std::string name;  // as written: a --set path or a derived name
  Derived derived = Derived::none;
  bool integer = false;  // an integer field (particles.count, ...): values are whole numbers
  std::vector<double> values;
};

// What a name means: a derived field, or Derived::none for a design path.
Derived derived_of(const std::string& name);

// "NAME=FROM:TO:COUNT" (COUNT equally spaced values, FROM and TO included; ":log" after COUNT
// spaces them geometrically) or "NAME=V1,V2,..." (a list, kept in the order given) or
// "NAME=V" (one value). An integer field's values are rounded and repeats dropped. `integer`
// says whether NAME is an integer field. Throws StudyError: "--vary: ...".
FieldValues parse_vary(const std::string& text, bool integer);

// Whether a design path holds an integer in `raw` (the design's JSON): the path exists and its
// value is a JSON integer.
bool integer_path(const nlohmann::json& raw, const std::string& path);

// The bare structure's band maximum sigma_x0 of a design written as JSON (defaults as in the
// design file: band 0.8 fn to 1.2 fn); NaN when the JSON lacks a number it needs.
double sigma_x0_of_json(const nlohmann::json& j);
// mu of a design written as JSON; NaN when a number is missing.
double mass_ratio_of_json(const nlohmann::json& j);

struct Study {
  Design base;                     // the design with plain --set overrides applied
  std::vector<FieldValues> fixed;  // one value each: derived fields given with --set
  std::vector<FieldValues> vary;   // the grid's axes, one or two
  MassBy mass_by = MassBy::none;
  PeakSpec peak;  // the objective's peak search (design's search.peak)
};

// Builds a Study: checks the axes (one or two, distinct, not also fixed), the derived fields'
// conflicts with mass_by and each other, and reads the peak search from the design's search
// section (defaults without one). Throws StudyError or DesignError.
Study make_study(Design base, std::vector<FieldValues> fixed, std::vector<FieldValues> vary, MassBy mass_by);

// The grid: for each value of the second field (outer), each value of the first (inner).
std::vector<std::vector<double>> grid(const Study& s);

// The design JSON at one point (fixed assignments, then the point's values, in the order of the
// file header). Throws StudyError when a derived value cannot be computed.
nlohmann::json point_json(const Study& s, const std::vector<double>& values);
// Why the particles cannot be placed at this point (d >= dx, dy, dz; filling above 0.5), or empty.
std::string misfit_of_json(const nlohmann::json& j);
// The validated design at a point. Throws DesignError (or StudyError).
Design point_design(const Study& s, const std::vector<double>& values);

// The study's identity for resume: a 16-hex-digit hash of the base design, the fixed
// assignments, mass_by, the axes' names and the peak settings.
std::string study_hash(const Study& s);

struct PointResult {
  std::vector<double> values;  // one per axis
  std::string refused;         // non-empty: the point cannot be placed, not evaluated
  double ratio = 0, ratio_stderr = 0;
  double eme = 0, useful_ratio = 0, harmful_ratio = 0;
  double filling_ratio = 0, mass_ratio = 0;
  double clearance_normalized = 0, length_normalized = 0, diameter_normalized = 0;
  double length = 0, width = 0, diameter = 0, density = 0, amplitude = 0;
  int count = 0;
  double sigma_x0_max = 0, peak_frequency = 0;
  int replicates = 0, frequencies = 0, runs = 0;
  bool grid_fallback = false;
  double wall_seconds = 0;  // this run's time (not in the CSV: it is not reproducible)
};

// The columns of a study's CSV and the text of a point's row.
std::vector<std::string> csv_columns(const Study& s);
std::string csv_header(const Study& s);
std::string csv_row(const Study& s, const PointResult& p, const std::string& hash);
// A column's value (an axis name or a result column); nullopt for an unknown name.
std::optional<double> column_value(const Study& s, const PointResult& p, const std::string& column);

// Evaluates one point (fresh objective, so the result depends only on the point, the seeds and
// the settings). Throws SimulationError (also when stopped).
// `runner`, when given, runs the simulations (then `threads` is unused).
PointResult evaluate_point(const Study& s, const std::vector<double>& values, int threads,
                           const std::atomic<bool>* stop = nullptr, Runner* runner = nullptr);

struct StudyProgress {
  int done = 0, total = 0, refused = 0;
  const PointResult* last = nullptr;
  double seconds = 0;
};

struct StudyOptions {
  int threads = 0;                          // 0: all cores
  const std::atomic<bool>* stop = nullptr;  // finish no more points once set
  // Where the runs go; null: `threads` of this process, shared by the points in progress.
  Runner* runner = nullptr;
  std::string csv;      // written at the end, its checkpoint CSV.checkpoint meanwhile; "" for none
  bool resume = false;  // answer the runs in the checkpoint (else it is started afresh)
  std::function<void(const StudyProgress&)> progress;  // after each point, from any worker (serialised)
};

struct StudyResult {
  std::vector<PointResult> points;  // grid order; a point not reached when stopped is absent
  std::string hash;
  bool stopped = false;
  int computed = 0, refused = 0;
  int reused_runs = 0;  // simulations answered from the checkpoint
  double wall_seconds = 0;
};

// Runs the grid: points in parallel (each point's runs in parallel too when there are fewer
// points than cores). With a CSV: the file is written atomically in grid order when the study
// finishes (not when it is stopped), so a resumed study ends with the same file as one run
// straight through. Throws StudyError (a foreign checkpoint), DesignError, SimulationError.
StudyResult run_study(const Study& s, const StudyOptions& o);

// The value as a CSV or table cell: integers exactly, reals to 10 significant digits.
std::string cell(double v, bool integer);
// The peak search's settings as the JSON the study's hash and outputs carry.
nlohmann::json peak_json(const PeakSpec& p);
// A point's result columns into `x`, named as in the CSV.
void put_results(const Study& s, const PointResult& p, nlohmann::json& x);

}  // namespace pdamp::opt
