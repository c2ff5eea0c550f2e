// The design file: plain structs with defaults, read from JSON with strict validation.
//
// Every key is either read or rejected; every value is checked here, at the edge, so the rest
// of the simulator can trust a Design. Errors name the file, the JSON path and the value.
#pragma once

#include <cstdint>
#include <nlohmann/json.hpp>
#include <set>
#include <stdexcept>
#include <string>
#include <vector>

namespace pdamp {

// A design that cannot run. what() is one line: "FILE: PATH: problem (got VALUE)".
// path() is the JSON path at fault, when there is one ("" otherwise), so a caller can tell
// whether a --set override put the bad value there.
class DesignError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
  DesignError(const std::string& message, std::string path)
      : std::runtime_error(message), path_(std::move(path)) {}
  const std::string& path() const { return path_; }

 private:
  std::string path_;
};

struct StructureSpec {
  double mass = 0;               // M [kg]
  double natural_frequency = 0;  // fn [Hz]
  double damping_ratio = 0;      // zeta [-]
  bool fixed = false;            // hold the container still (validation scenes only)
};

struct ExcitationSpec {
  double amplitude = 0;  // a [m], base displacement u = a sin(w t)
  double band_lo = 0;    // [Hz]; absent in the file: 0.8 fn
  double band_hi = 0;    // [Hz]; absent in the file: 1.2 fn
};

enum class ContainerShape { box, cylinder };

struct ContainerSpec {
  ContainerShape shape = ContainerShape::box;
  double length = 0;  // dx [m] along the excitation; for a cylinder its inner diameter
  double width = 0;   // dy [m]; for a cylinder equal to length
  double height = 0;  // dz [m], floor at z = 0
  int units = 1;      // identical independent cavities on the structure (paper Fig. 10)
};

struct ParticlesSpec {
  int count = 0;        // particles per cavity
  double diameter = 0;  // d [m]
  double density = 0;   // rho [kg/m^3]
};

struct ContactSpec {
  double wall_restitution = 0.75;      // e, particle-wall
  double particle_restitution = 0.75;  // e, particle-particle
  double wall_friction = 0;            // mu_s, particle-wall
  double particle_friction = 0;        // mu_s, particle-particle
  double wall_stiffness = 0;           // k2 [N/m]
  double particle_stiffness = 0;       // k3 [N/m]
};

enum class Integrator { verlet, rk4 };

// How a run starts. rest: structure and particles at rest (the paper's way); the response then
// rings up at the bare structure's rate until it is large enough to mobilise the particles,
// which at zeta = 0.004 takes about 50 periods. orbit: the structure on the bare structure's
// steady-state orbit at the run's frequency, the particles moving with the container; they are
// mobilised at once and bring the response near its steady state in 15-20 periods, but the rest
// decays slowly from above, so on the baseline it needs 30-40 periods for 1 % (docs/benchmarks.md).
enum class Start { rest, orbit };

// Which particle pairs the step tests for contact. auto: none for one particle per cavity (no
// pair can touch), every pair for 2 to 4, a neighbour list beyond. The others force a search, to
// measure what the automatic choice buys; none is refused where particles can touch.
enum class PairChoice { automatic, none, brute, list };
// The wall early-out: automatic (the scene decides, see compile_model), or forced on or off. Three
// values because neither fixed choice is the cheaper one everywhere.
enum class WallSkip { automatic, on, off };

struct SimulationSpec {
  double periods = 250;           // total duration, in excitation periods
  double transient_periods = 50;  // discarded before the measurement window
  std::uint64_t seed = 1;         // initial positions; replicate r uses a seed derived from (seed, r)
  int replicates = 1;             // independent starts, run in parallel
  Integrator integrator = Integrator::verlet;
  // rest: the paper's start, everything at rest. orbit: the structure on its bare steady orbit,
  // the particles moving with the container; it can lead the particles into another steady state
  // (a high-energy impact regime) than a start from rest does, so it is not the default.
  Start start = Start::rest;
  // With start = orbit: the orbit of the structure with this damping ratio instead of its own (0),
  // the damped steady state of an equivalent linear structure (zeta / R puts it at the peak).
  double orbit_damping_ratio = 0;
  double time_step = 0;          // [s]; 0: contact duration / steps_per_contact
  double steps_per_contact = 0;  // resolution of the stiffest contact; 0: the step rule (sim/model.h)
  int batches = 10;              // batch means for the standard error of sigma_x
  // Settling: a window whose batch means still trend (a slope beyond 3 standard errors that
  // moves sigma_x by more than 0.1 % across the window) has not settled; its first half becomes
  // transient and the run goes on, by at most settle_periods in all. A run still trending then
  // says so (RunResult::settled). -1: ln(1000) / (2 pi zeta), the periods the bare structure's
  // start-up transient takes to fall to 0.1 % (periods when zeta is 0); 0: the fixed window
  // (the paper's).
  double settle_periods = -1;
  // Stop the window early once the relative standard error of sigma_x (batch means) is at most
  // this; 0 runs the full `periods`. Batches are then `batch_periods` long (0: 5 periods), and
  // at least `min_batches` of them are needed before the first check.
  double target_stderr = 0;
  double batch_periods = 0;
  int min_batches = 8;
  // The largest step the contacts present allow: while no particle touches anything and none
  // can within many steps (ballistic bounds), the particles fly on their exact parabolas and
  // only the structure is stepped (sim/free_flight.h). Velocity Verlet in a box only; elsewhere
  // it is ignored.
  bool free_flight = false;
  // Resting contacts at reduced resolution: where the set of contacts (which particle touches
  // which wall or particle) has not changed for a contact duration, the whole system takes one
  // leapfrog step of rest_steps base steps, and takes it back and goes on at the base step if a
  // contact began or ended within it (sim/integrate.h, coarse_step). 1: off. Velocity Verlet only;
  // at most what the stiffest contact allows (omega K dt <= 1, 15 at 50 steps per contact).
  int rest_steps = 1;
  int points = 21;  // frequency points of a sweep
  // Skips of stages a scene does not need, on by default. Turning one off changes the cost, not
  // the answer (the same numbers to the last bit where the stage only adds zeros): the bench's
  // default-pairs-*, default-walls-all, default-walls-cull and default-rotation rows measure what
  // each buys.
  PairChoice pair_search = PairChoice::automatic;
  // box: no wall test for a particle that cannot reach a wall this step. The test costs about
  // what it saves a particle, so it pays only where a bed has particles clear of every wall:
  // automatic (the default) keeps it where the balls would cover the floor once or more.
  WallSkip skip_walls = WallSkip::automatic;
  bool skip_rotation = true;  // no tangential forces or spin where friction is zero
};

struct Design {
  std::string name;
  std::string description;
  std::string source = "<design>";  // where it was read from, for messages
  StructureSpec structure;
  ExcitationSpec excitation;
  ContainerSpec container;
  ParticlesSpec particles;
  ContactSpec contact;
  double gravity = 9.81;  // [m/s^2], along -z
  SimulationSpec simulation;
  nlohmann::json search;  // the optimiser's section, validated by optimize/
  nlohmann::json raw;     // the JSON this design was built from (after --set overrides)
};

// One "--set PATH=VALUE" override. VALUE is parsed as JSON when it is valid JSON, else taken
// as a string. Throws DesignError on a malformed assignment.
struct Override {
  std::string path;  // dotted, e.g. "particles.count"
  nlohmann::json value;
};
Override parse_override(const std::string& assignment);

// Applies overrides to the raw JSON; a path whose parent is not an object is an error. A path
// the design does not know is not an error here: validation rejects it as an unknown key.
void apply_overrides(nlohmann::json& j, const std::vector<Override>& overrides, const std::string& source);

// Builds and validates a Design from JSON. `source` names the file in messages.
Design design_from_json(const nlohmann::json& j, const std::string& source);
// The same, adding to `keys_read` the dotted path of every key the reader looks up (present or
// not, sections included): the keys a design of this kind may hold.
Design design_from_json(const nlohmann::json& j, const std::string& source, std::set<std::string>* keys_read);

// The design as JSON that design_from_json reads back to the same Design (every field written,
// doubles exactly); `search` and `raw` are left out. For task identities and for sending a
// design to another process.
nlohmann::json design_to_json(const Design& d);

// Reads a design file, applies overrides, validates. Throws DesignError. A file that repeats a
// key inside one object is rejected (JSON parsers would silently keep the last one). An error
// at a path an override wrote says so: "... (got 9) [set by --set particles.cout]".
Design load_design(const std::string& path, const std::vector<Override>& overrides = {});
// The same for a design given as JSON (a Python dict), `source` naming it in messages.
Design load_design_json(nlohmann::json j, const std::string& source,
                        const std::vector<Override>& overrides = {});

// Derived quantities used by several commands.
double particle_mass(const Design& d);        // one particle [kg]
double total_particle_mass(const Design& d);  // all cavities [kg]
double mass_ratio(const Design& d);           // mu = sum m_i / M
double filling_ratio(const Design& d);        // particle volume / cavity volume
double cavity_volume(const Design& d);        // one cavity [m^3]

// Largest particle count per cavity the validation accepts (filling ratio 0.5, see design.cpp).
inline constexpr double max_filling_ratio = 0.5;
inline constexpr int max_total_particles = 1000000;

}  // namespace pdamp
