#include "bench/bench.h"

#include <fmt/format.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <limits>
#include <map>
#include <numbers>
#include <set>
#include <sstream>
#include <thread>

#include "optimize/objective.h"
#include "exec/output.h"
#include "report/gnuplot.h"
#include "sim/model.h"
#include "sim/response.h"
#include "sim/run.h"
#include "sim/state.h"

namespace pdamp::bench {

namespace fs = std::filesystem;
using nlohmann::json;

namespace {

double wall_now() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}
double cpu_now() {
  timespec ts{};
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

void say(const ProgressSink& log, const std::string& s) {
  if (log.line) log.line(s);
}
void check_stop(const ProgressSink& log) {
  if (log.stop && log.stop->load()) throw StopRequested("stopped before the bench finished");
}

const char* integrator_name(Integrator i) {
  return i == Integrator::rk4 ? "rk4" : "verlet";
}

// RunResult::window_periods arrives with the early stop; until then the window is the fixed one.
template <class R>
double window_periods_of(const R& r, const Model& m) {
  if constexpr (requires { r.window_periods; }) {
    return static_cast<double>(r.window_periods);
  } else {
    return static_cast<double>(m.total_steps - m.transient_steps) / static_cast<double>(m.steps_per_period);
  }
}

json number_or_null(double x) {
  return std::isfinite(x) ? json(x) : json(nullptr);
}
double number_or_nan(const json& j, const char* key) {
  auto it = j.find(key);
  return it == j.end() || it->is_null() ? nan : it->get<double>();
}

std::string now_iso() {
  std::time_t t = std::time(nullptr);
  std::tm tm{};
  gmtime_r(&t, &tm);
  char buf[32];
  std::strftime(buf, sizeof buf, "%Y-%m-%dT%H:%M:%SZ", &tm);
  return buf;
}

fs::path exe_dir() {
  std::error_code ec;
  fs::path p = fs::read_symlink("/proc/self/exe", ec);
  return ec ? fs::path() : p.parent_path();
}

// Runs a shell command; returns its exit status (-1 when it could not run).
int shell(const std::string& cmd) {
  const int rc = std::system(cmd.c_str());
  if (rc == -1) return -1;
  return WIFEXITED(rc) ? WEXITSTATUS(rc) : -1;
}

std::string quote(const std::string& s) {
  std::string out = "'";
  for (char c : s) out += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return out + "'";
}

std::string read_text(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::ostringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

// A private temporary folder, removed when it goes out of scope.
struct TempDir {
  fs::path path;
  TempDir() {
    std::string tmpl = (fs::temp_directory_path() / "pdamp-bench-XXXXXX").string();
    if (!mkdtemp(tmpl.data())) throw std::runtime_error("cannot create a temporary folder");
    path = tmpl;
  }
  ~TempDir() {
    std::error_code ec;
    fs::remove_all(path, ec);
  }
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;
};

}  // namespace

// ---------------------------------------------------------------------------------------------
// Configurations.

const std::vector<Solver>& solvers() {
  // Each row differs from a neighbour in one switch, so the table shows what each one buys:
  //   paper -> verlet-fixed: the integrator;  paper -> rk4-peak: the peak search;
  //   verlet-fixed -> verlet-peak: the peak search; verlet-fixed -> verlet-early: the early stop;
  //   verlet-peak -> default, verlet-early -> default: the other of the two;
  //   default -> default-25: half the steps per contact; default -> default-fit: how R is read;
  //   default -> settled: a longer transient and more seeds at the top;
  //   default -> free-flight: the largest step the contacts present allow;
  //   verlet-peak -> window: more seeds at the top, over the paper's whole window;
  //   default -> default-cold: warm starts after the first round (a bed's);
  //   default -> default-max: R at the vertex with fresh seeds or the largest sample (a bed's);
  //   default -> default-fine: a bed's screening runs at the scene's step, not 25 per contact;
  //   default -> default-early: a large bed's vertex warm and early-stopped, as before session 11;
  //   default -> default-flank0: a large bed's vertex placed from the first top three, as in session 11;
  //   default -> default-screen1: a large bed's vertex placed from one seed a sample, as in session 15;
  //   default-s7: all three off, the default before session 8;
  //   default -> default-sharp0: a few balls' sharp top refined past the budget, or cut by it;
  //   default -> default-pairs-brute, default-pairs-list, default-walls-all, default-walls-cull,
  //   default-rotation: a skip forced, the answer unchanged (tests/skips_test.cpp), so the time is what it
  //   buys; default -> default-rest4, default-rest8: resting contacts at reduced resolution.
  static const std::vector<Solver> s = [] {
    std::vector<Solver> v = {
        {"paper", "the paper's way: RK4, fixed 250 periods (50 transient), dense 21-point band sweep",
         Integrator::rk4, 0, 250, 50, 0, Method::sweep, 21},
        {"rk4-peak", "paper with the peak search instead of the dense sweep", Integrator::rk4, 0, 250, 50, 0,
         Method::peak, 0},
        {"verlet-fixed", "paper with velocity Verlet instead of RK4", Integrator::verlet, 0, 250, 50, 0,
         Method::sweep, 21},
        {"verlet-peak", "Verlet, fixed 250 periods, peak search", Integrator::verlet, 0, 250, 50, 0,
         Method::peak, 0},
        {"verlet-early", "Verlet, early stop (target_stderr 0.01), dense 21-point sweep", Integrator::verlet,
         0, 250, 50, 0.01, Method::sweep, 21},
        {"default",
         "the default: Verlet, early stop (target_stderr 0.01), peak search; a bed of 100 balls or more read "
         "at its vertex from rest over the whole window (since session 11), placed from flanks at 0.85 of "
         "the centre or more (since session 12), screened from rest and placed from a step either side with "
         "6 "
         "seeds each (since session 16); fewer than 8 balls refine a sharp top past the budget (since "
         "session 20)",
         Integrator::verlet, 0, 250, 50, 0.01, Method::peak, 0},
        {"default-25", "default at 25 steps per contact instead of 50: the step's cost against its error",
         Integrator::verlet, 25, 250, 50, 0.01, Method::peak, 0},
        {"default-fit",
         "default with R from a parabola through the top samples instead of the largest sample",
         Integrator::verlet, 0, 250, 50, 0.01, Method::peak, 0, true},
        {"settled",
         "default with a 100-period transient and 4 seeds at the samples near the top: what a dense bed's "
         "slow "
         "settling and seed spread ask for (session 5)",
         Integrator::verlet, 0, 250, 100, 0.01, Method::peak, 0, false, 4},
        {"free-flight",
         "default with free flight: while no contact is in reach the particles jump along their parabolas "
         "and the structure steps alone (simulation.free_flight)",
         Integrator::verlet, 0, 250, 50, 0.01, Method::peak, 0, false, 1, true},
        {"window",
         "verlet-peak with 4 seeds at the samples near the top: the paper's whole window (model.md) for a "
         "bed "
         "that settles for longer than an early stop looks (session 7)",
         Integrator::verlet, 0, 250, 50, 0, Method::peak, 0, false, 4},
        {"default-cold",
         "default with every run from rest: no warm starts on the equivalent linear orbit after the first "
         "round (peak.warm_transient 0); a bed of 100 balls or more screens from rest in the default too "
         "(since session 16)",
         Integrator::verlet, 0, 250, 50, 0.01, Method::peak, 0, false, 1, false, true},
        {"default-max",
         "default with R the largest sample: no last sample at the vertex with fresh seeds "
         "(peak.vertex_replicates 0)",
         Integrator::verlet, 0, 250, 50, 0.01, Method::peak, 0, false, 1, false, false, true},
        {"default-fine",
         "default with a bed's screening runs (guards, flanks) at the scene's step, not 25 steps per contact "
         "(peak.screen_steps_per_contact 0)",
         Integrator::verlet, 0, 250, 50, 0.01, Method::peak, 0, false, 1, false, false, false, true},
        {"default-s7",
         "default-cold, default-max and default-fine at once, and no sharp-top extension: the default before "
         "session 8",
         Integrator::verlet, 0, 250, 50, 0.01, Method::peak, 0, false, 1, false, true, true, true, 0, -1, -1,
         0},
        {"default-early",
         "default with a bed of 100 balls or more read at its vertex warm and early-stopped like its "
         "neighbours "
         "(peak.window_particles 0): the default before session 11",
         Integrator::verlet, 0, 250, 50, 0.01, Method::peak, 0, false, 1, false, false, false, false, 0},
        {"default-flank0",
         "default with a large bed's vertex placed from the first top three close enough, whatever their "
         "flanks (peak.vertex_flank 0): the default of session 11",
         Integrator::verlet, 0, 250, 50, 0.01, Method::peak, 0, false, 1, false, false, false, false, -1, 0},
        {"default-screen1",
         "default with a large bed's vertex placed from the top three as found, one seed each "
         "(peak.vertex_screen 1): session 15's placement, screened from rest",
         Integrator::verlet, 0, 250, 50, 0.01, Method::peak, 0, false, 1, false, false, false, false, -1, -1,
         1},
    };
    // The skip rows: the default with one skip forced, run only when named; and default-sharp0, whose
    // switch acts only on a few balls (a bed's search is the default's to the bit).
    const Solver def = *std::find_if(v.begin(), v.end(), [](const Solver& r) { return r.name == "default"; });
    const auto skip = [&](const char* name, const char* summary, auto force) {
      Solver r = def;
      r.name = name;
      r.summary = summary;
      r.on_request = true;
      force(r);
      v.push_back(r);
    };
    skip("default-pairs-brute",
         "default with every pair of a cavity tested each step (simulation.pair_search brute): what the "
         "neighbour list buys a bed of 5 or more; one particle a cavity has no pairs to test",
         [](Solver& r) { r.pair_search = "brute"; });
    skip("default-pairs-list",
         "default with the neighbour list kept even where no pair exists or few do (simulation.pair_search "
         "list): what skipping the search buys one particle a cavity, and brute force 2 to 4",
         [](Solver& r) { r.pair_search = "list"; });
    skip("default-walls-all",
         "default with every wall of a box tested for every particle each step (simulation.skip_walls "
         "false): the automatic choice below one floor's worth of balls",
         [](Solver& r) { r.walls = "all"; });
    skip("default-walls-cull",
         "default with the wall tests of a particle out of every wall's reach skipped (simulation.skip_walls "
         "true): the automatic choice from one floor's worth of balls",
         [](Solver& r) { r.walls = "cull"; });
    skip("default-rotation",
         "default with tangential forces and spin computed even where friction is zero "
         "(simulation.skip_rotation false): what skipping them buys a frictionless scene (--set "
         "contact.friction=0); with friction it is the default",
         [](Solver& r) { r.rotation = true; });
    skip("default-sharp0",
         "default with a few balls' refinement cut by peak.max_points even where its top is still sharp "
         "(peak.sharp_points 0): the default before session 20; a bed of 8 balls or more searches alike",
         [](Solver& r) { r.sharp_points = 0; });
    // Not a skip (the answer moves within the noise, not to the bit): resting contacts at reduced
    // resolution, run when named like the skips.
    skip("default-rest4",
         "default with resting contacts in coarse steps of 4 base steps (simulation.rest_steps 4): once no "
         "contact has begun or ended for a contact duration; a coarse step in which one does is redone at "
         "the base step",
         [](Solver& r) { r.rest_steps = 4; });
    skip("default-rest8",
         "default-rest4 with coarse steps of 8 base steps (simulation.rest_steps 8; omega dt 0.5 for the "
         "stiffest contact at rest)",
         [](Solver& r) { r.rest_steps = 8; });
    return v;
  }();
  return s;
}

json solver_settings(const Solver& s) {
  json j = {{"integrator", s.integrator == Integrator::rk4 ? "rk4" : "verlet"},
            {"steps_per_contact", s.steps_per_contact},
            {"periods", s.periods},
            {"transient_periods", s.transient_periods},
            {"target_stderr", s.target_stderr},
            {"method", s.method == Method::sweep ? "sweep" : "peak"},
            {"points", s.points},
            {"fit", s.fit},
            {"replicates", s.replicates},
            {"free_flight", s.free_flight},
            {"cold", s.cold},
            {"largest", s.largest},
            {"fine", s.fine},
            {"window_particles", s.window_particles}};
  // Only where a row sets it (session 12): the other rows' settings read as the files before.
  if (s.vertex_flank >= 0) j["vertex_flank"] = s.vertex_flank;
  if (s.vertex_screen >= 0) j["vertex_screen"] = s.vertex_screen;  // the same, session 16
  if (s.sharp_points >= 0) j["sharp_points"] = s.sharp_points;     // the same, session 20
  if (!s.pair_search.empty()) j["pair_search"] = s.pair_search;    // the same, session 18
  if (!s.walls.empty()) j["walls"] = s.walls;
  if (s.rotation) j["rotation"] = true;
  if (s.rest_steps > 1) j["rest_steps"] = s.rest_steps;  // the same, session 21
  return j;
}

const Solver* find_solver(const std::string& name) {
  for (const Solver& s : solvers())
    if (s.name == name) return &s;
  return nullptr;
}

bool early_stop_available() {
  static const bool yes = [] {
    json j = {{"structure", {{"mass", 1}, {"natural_frequency", 10}, {"damping_ratio", 0.01}}},
              {"excitation", {{"amplitude", 1e-4}}},
              {"container", {{"length", 0.02}, {"width", 0.02}, {"height", 0.02}}},
              {"particles", {{"count", 1}, {"diameter", 0.005}, {"density", 7800}}},
              {"contact", {{"restitution", 0.75}, {"wall_stiffness", 1e5}, {"particle_stiffness", 1e5}}},
              {"simulation", {{"target_stderr", 0.01}}}};
    try {
      design_from_json(j, "<probe>");
      return true;
    } catch (const DesignError&) {
      return false;
    }
  }();
  return yes;
}

// ---------------------------------------------------------------------------------------------
// Scenes.

// The bench folder: ./bench when run from the repository root, else the one beside the running
// executable's build folder (build*/pdamp -> bench/), else the source tree it was built from.
fs::path bench_dir() {
  std::error_code ec;
  if (fs::is_directory("bench/scenes", ec)) return "bench";
  const fs::path e = exe_dir();
  if (!e.empty() && fs::is_directory(e.parent_path() / "bench" / "scenes", ec)) return e.parent_path() / "bench";
  return PDAMP_BENCH_DIR;
}

std::string default_scene_dir() { return (bench_dir() / "scenes").string(); }

std::string default_reference_dir() { return (bench_dir() / "reference").string(); }

std::vector<std::string> scene_names(const std::string& dir) {
  std::vector<std::string> out;
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) return out;
  for (const auto& e : fs::directory_iterator(dir, ec))
    if (e.is_regular_file() && e.path().extension() == ".json") out.push_back(e.path().stem().string());
  std::sort(out.begin(), out.end());
  return out;
}

Scene load_scene(const std::string& name_or_path, const std::string& dir, const std::vector<Override>& sets) {
  Scene s;
  const bool is_path = name_or_path.size() > 5 && name_or_path.ends_with(".json");
  s.path = is_path ? name_or_path : (fs::path(dir) / (name_or_path + ".json")).string();
  std::error_code ec;
  if (!fs::is_regular_file(s.path, ec)) {
    std::string known;
    for (const std::string& n : scene_names(dir)) known += (known.empty() ? "" : ", ") + n;
    throw DesignError(fmt::format("--scene: {}: no such scene{}", name_or_path,
                                  known.empty() ? fmt::format(" (no scenes in {})", dir)
                                                : fmt::format(" (scenes in {}: {})", dir, known)));
  }
  s.name = fs::path(s.path).stem().string();
  s.design = load_design(s.path, sets);
  return s;
}

Design configure(const Design& scene, const Solver& s, std::uint64_t seed) {
  json j = scene.raw;
  json& sim = j["simulation"];
  if (!sim.is_object()) sim = json::object();
  sim["integrator"] = integrator_name(s.integrator);
  if (s.steps_per_contact > 0) sim["steps_per_contact"] = s.steps_per_contact;
  sim["periods"] = s.periods;
  sim["transient_periods"] = s.transient_periods;
  sim["replicates"] = s.method == Method::peak ? s.replicates : 1;
  sim["seed"] = seed;
  if (s.points > 0) sim["points"] = s.points;
  if (s.target_stderr > 0 && early_stop_available()) sim["target_stderr"] = s.target_stderr;
  sim["free_flight"] = s.free_flight;
  // The skips are the row's, as the fingerprint says: a scene's own are dropped.
  for (const char* k : {"pair_search", "skip_walls", "skip_rotation", "rest_steps"}) sim.erase(k);
  if (!s.pair_search.empty()) sim["pair_search"] = s.pair_search;
  if (!s.walls.empty()) sim["skip_walls"] = s.walls == "cull";
  if (s.rotation) sim["skip_rotation"] = false;
  if (s.rest_steps > 1) sim["rest_steps"] = s.rest_steps;
  j.erase("search");
  return design_from_json(j, scene.source);
}

// ---------------------------------------------------------------------------------------------
// Statistics.

Stat stat_of(const std::vector<double>& x) {
  Stat s;
  std::vector<double> v;
  for (double a : x)
    if (std::isfinite(a)) v.push_back(a);
  s.n = static_cast<int>(v.size());
  if (s.n == 0) return s;
  double sum = 0;
  for (double a : v) sum += a;
  s.mean = sum / s.n;
  if (s.n < 2) return s;
  double var = 0;
  for (double a : v) var += (a - s.mean) * (a - s.mean);
  s.stderr_ = std::sqrt(var / (s.n - 1) / s.n);
  return s;
}

ErrorStat error_of(const Stat& s, double ref, double ref_stderr, double target) {
  ErrorStat e;
  if (!std::isfinite(s.mean) || !std::isfinite(ref) || ref == 0) return e;
  e.error = s.mean / ref - 1;
  // One seed has no spread of its own: its floor is the reference's alone, and says so by
  // being small. Such a floor resolves neither way, so one seed reads ok? or FAIL? (bed-1000,
  // session 17: one seed -0.08 %, "ok", the next with it +0.23 % +- 0.49 %, ok?; fig9-200,
  // session 18: one seed +2.44 %, "FAIL", where 21 read +0.52 % +- 0.63 % and a seed spreads 2.2 %).
  const double se = std::isfinite(s.stderr_) ? s.stderr_ : 0.0;
  e.floor = std::hypot(se, std::isfinite(ref_stderr) ? ref_stderr : 0.0) / std::fabs(ref);
  const double a = std::fabs(e.error);
  const bool one = s.n < 2;
  if (a + 2 * e.floor <= target && !one)
    e.verdict = "ok";
  else if (a - 2 * e.floor <= target)
    e.verdict = "ok?";
  else
    e.verdict = one ? "FAIL?" : "FAIL";
  return e;
}

// ---------------------------------------------------------------------------------------------
// Reference.

json scene_fingerprint(const Design& d) {
  json j = d.raw;
  j.erase("name");
  j.erase("description");
  j.erase("search");
  // The bench sets these itself (the skips per row, in configure()); a scene differing only in
  // them is the same physics.
  if (j.contains("simulation") && j["simulation"].is_object())
    for (const char* k :
         {"periods", "transient_periods", "seed", "replicates", "points", "integrator", "steps_per_contact",
          "time_step", "batches", "target_stderr", "batch_periods", "min_batches", "free_flight",
          "pair_search", "skip_walls", "skip_rotation", "rest_steps"})
      j["simulation"].erase(k);
  return j;
}

namespace {

json point_json(const ReferencePoint& p) {
  json j = {{"frequency_hz", p.frequency},
            {"sigma_x", p.sigma_x},
            {"sigma_x_stderr", p.sigma_x_stderr},
            {"seeds", p.seeds}};
  if (!p.values.empty()) j["sigma_x_of_the_last_seeds"] = p.values;
  return j;
}
ReferencePoint point_from(const json& j) {
  ReferencePoint p{j.at("frequency_hz").get<double>(),
                   j.at("sigma_x").get<double>(),
                   j.at("sigma_x_stderr").get<double>(),
                   j.at("seeds").get<int>(),
                   {}};
  if (j.contains("sigma_x_of_the_last_seeds"))
    p.values = j["sigma_x_of_the_last_seeds"].get<std::vector<double>>();
  if (p.values.size() > static_cast<size_t>(std::max(0, p.seeds)))
    throw std::runtime_error(
        fmt::format("point at {} Hz: {} values for {} seeds", p.frequency, p.values.size(), p.seeds));
  return p;
}

// Mean over replicates and the standard error over seeds (the batch error for one seed).
ReferencePoint point_of(const FrequencyResult& f) {
  ReferencePoint p;
  p.frequency = f.frequency;
  std::vector<double> s;
  for (const RunResult& r : f.replicates) s.push_back(r.sigma_x);
  const Stat st = stat_of(s);
  p.sigma_x = st.mean;
  p.sigma_x_stderr = st.n > 1 ? st.stderr_ : f.sigma_x_stderr;
  p.seeds = st.n;
  p.values = std::move(s);
  return p;
}

Design with_sim(const Scene& scene, const std::string& integrator, double spc, double periods,
                double transient, int replicates, std::uint64_t seed) {
  json j = scene.design.raw;
  j.erase("search");
  json& s = j["simulation"];
  if (!s.is_object()) s = json::object();
  s["integrator"] = integrator;
  if (spc > 0) s["steps_per_contact"] = spc;
  s["periods"] = periods;
  s["transient_periods"] = transient;
  s["replicates"] = replicates;
  s["seed"] = seed;
  return design_from_json(j, scene.design.source);
}

// Wall seconds per particle-step of one thread for an integrator at a resolution, from a short
// run (about 2e6 particle-steps) at the band's centre.
double seconds_per_particle_step(const Design& d, double frequency) {
  Model m = compile_model(d, frequency);
  const std::int64_t steps =
      std::clamp<std::int64_t>(static_cast<std::int64_t>(2e6 / std::max(1, m.n)), 200, 200000);
  m.total_steps = steps;
  m.transient_steps = 0;
  const RunResult r = run_one(m, d.simulation.seed);
  return r.wall_seconds / (static_cast<double>(steps) * std::max(1, m.n));
}

}  // namespace

json to_json(const Reference& r) {
  json conv = json::array();
  for (const ConvergenceRow& c : r.convergence)
    conv.push_back({{"integrator", c.integrator},
                    {"steps_per_contact", c.steps_per_contact},
                    {"dt", c.dt},
                    {"sigma_x", c.sigma_x},
                    {"change_on_halving_the_step", number_or_null(c.change)},
                    {"vs_finest_rk4", number_or_null(c.vs_finest)}});
  json loc = json::array(), pts = json::array();
  for (const ReferencePoint& p : r.locate) loc.push_back(point_json(p));
  for (const ReferencePoint& p : r.points) pts.push_back(point_json(p));
  json ext = json::array();
  for (const Reference::Extension& e : r.extensions) {
    json x = {{"created", e.created},
              {"seeds_per_point", e.seeds},
              {"run_seconds", e.run_seconds},
              {"command", e.command}};
    if (!e.frequencies.empty()) x["frequencies_hz"] = e.frequencies;
    ext.push_back(std::move(x));
  }
  return {{"scene", r.scene},
          {"scene_physics", r.scene_json},
          {"convergence",
           {{"frequency_hz", r.check_frequency},
            {"periods", r.check_periods},
            {"seeds", r.check_seeds},
            {"rows", conv},
            {"largest_change_over_seeds", number_or_null(r.check_spread)},
            {"how", r.how}}},
          {"integrator", r.integrator},
          {"steps_per_contact", r.steps_per_contact},
          {"locate",
           {{"periods", r.locate_periods},
            {"transient_periods", r.locate_transient},
            {"seeds", r.locate_seeds},
            {"points", loc}}},
          {"measure",
           {{"periods", r.periods},
            {"transient_periods", r.transient_periods},
            {"seeds", r.seeds},
            {"simulation", r.measure_settings},
            {"points", pts}}},
          {"sigma_x0_max", r.sigma_x0_max},
          {"ratio", r.ratio},
          {"ratio_stderr", r.ratio_stderr},
          {"resonance_frequency_hz", r.resonance_frequency},
          {"sigma_res", r.sigma_res},
          {"sigma_res_stderr", r.sigma_res_stderr},
          {"half_step",
           {{"sigma_x", number_or_null(r.half_step_sigma)},
            {"change", number_or_null(r.half_step_change)},
            {"noise_floor", number_or_null(r.half_step_floor)}}},
          {"cpu_seconds", r.cpu_seconds},
          {"command", r.command},
          {"created", r.created},
          {"extensions", ext}};
}

Reference reference_from_json(const json& j) {
  Reference r;
  r.scene = j.at("scene").get<std::string>();
  r.scene_json = j.at("scene_physics");
  const json& c = j.at("convergence");
  r.check_frequency = c.at("frequency_hz").get<double>();
  r.check_periods = c.at("periods").get<double>();
  r.check_seeds = c.at("seeds").get<std::vector<std::uint64_t>>();
  for (const json& row : c.at("rows"))
    r.convergence.push_back(
        {row.at("integrator").get<std::string>(), row.at("steps_per_contact").get<double>(),
         row.at("dt").get<double>(), row.at("sigma_x").get<double>(),
         number_or_nan(row, "change_on_halving_the_step"), number_or_nan(row, "vs_finest_rk4")});
  r.check_spread = number_or_nan(c, "largest_change_over_seeds");
  r.how = c.value("how", "");
  r.integrator = j.at("integrator").get<std::string>();
  r.steps_per_contact = j.at("steps_per_contact").get<double>();
  const json& l = j.at("locate");
  r.locate_periods = l.at("periods").get<double>();
  r.locate_transient = l.at("transient_periods").get<double>();
  r.locate_seeds = l.at("seeds").get<int>();
  for (const json& p : l.at("points")) r.locate.push_back(point_from(p));
  const json& m = j.at("measure");
  r.periods = m.at("periods").get<double>();
  r.transient_periods = m.at("transient_periods").get<double>();
  r.seeds = m.at("seeds").get<int>();
  for (const json& p : m.at("points")) r.points.push_back(point_from(p));
  r.measure_settings = m.value("simulation", json(nullptr));
  r.sigma_x0_max = j.at("sigma_x0_max").get<double>();
  r.ratio = j.at("ratio").get<double>();
  r.ratio_stderr = j.at("ratio_stderr").get<double>();
  r.resonance_frequency = j.at("resonance_frequency_hz").get<double>();
  r.sigma_res = j.at("sigma_res").get<double>();
  r.sigma_res_stderr = j.at("sigma_res_stderr").get<double>();
  if (j.contains("half_step")) {
    r.half_step_sigma = number_or_nan(j["half_step"], "sigma_x");
    r.half_step_change = number_or_nan(j["half_step"], "change");
    r.half_step_floor = number_or_nan(j["half_step"], "noise_floor");
  }
  r.cpu_seconds = j.value("cpu_seconds", 0.0);
  r.command = j.value("command", "");
  r.created = j.value("created", "");
  if (j.contains("extensions"))
    for (const json& e : j["extensions"])
      r.extensions.push_back({e.at("created").get<std::string>(), e.at("seeds_per_point").get<int>(),
                              e.at("run_seconds").get<double>(), e.value("command", ""),
                              e.value("frequencies_hz", std::vector<double>{})});
  return r;
}

bool load_reference(const std::string& dir, const Scene& scene, Reference& out, std::string& note) {
  const fs::path p = fs::path(dir) / (scene.name + ".json");
  std::error_code ec;
  if (!fs::is_regular_file(p, ec)) {
    note = fmt::format("no reference ({} missing: pdamp bench --make-reference --scene {})", p.string(),
                       scene.name);
    return false;
  }
  try {
    out = reference_from_json(json::parse(read_text(p)));
  } catch (const std::exception& e) {
    note = fmt::format("reference {} unreadable: {}", p.string(), e.what());
    return false;
  }
  if (out.scene_json != scene_fingerprint(scene.design)) {
    note = fmt::format("reference {} is for other physics than the scene (stale: remake it)", p.string());
    return false;
  }
  return true;
}

double top_selection_bias(const std::vector<ReferencePoint>& points) {
  double top = -std::numeric_limits<double>::infinity(), lo = std::numeric_limits<double>::infinity(),
         hi = -lo;
  int noisy = 0;
  for (const ReferencePoint& p : points) {
    top = std::max(top, p.sigma_x);
    if (!(std::isfinite(p.sigma_x_stderr) && p.sigma_x_stderr > 0)) continue;
    ++noisy;
    lo = std::min(lo, p.sigma_x - 9 * p.sigma_x_stderr);
    hi = std::max(hi, p.sigma_x + 9 * p.sigma_x_stderr);
  }
  if (points.size() < 2) return 0;
  if (noisy != static_cast<int>(points.size()) || !(top > 0)) return nan;
  // The distribution function of the maximum, prod_i Phi((x - m_i) / se_i), and
  // E[max] = lo + integral over [lo, hi] of (1 - F): F is 0 below lo and 1 above hi to 1e-19.
  const auto F = [&](double x) {
    double f = 1;
    for (const ReferencePoint& p : points)
      f *= 0.5 * std::erfc(-(x - p.sigma_x) / (p.sigma_x_stderr * std::numbers::sqrt2));
    return f;
  };
  // Simpson's rule over [lo, hi]: 20000 panels resolve a point whose standard error is 1/100 of
  // the widest's by 11 panels per standard error (references' errors differ by a few times).
  const int n = 20000;
  const double h = (hi - lo) / n;
  double sum = (1 - F(lo)) + (1 - F(hi));
  for (int k = 1; k < n; ++k) sum += (k % 2 ? 4 : 2) * (1 - F(lo + k * h));
  return (lo + sum * h / 3) / top - 1;
}

namespace {

// R_ref, the resonance and its sigma_x: the largest measured point's.
void read_top(Reference& r) {
  const ReferencePoint& top = *std::max_element(r.points.begin(), r.points.end(),
                                                [](auto& a, auto& b) { return a.sigma_x < b.sigma_x; });
  r.ratio = top.sigma_x / r.sigma_x0_max;
  r.ratio_stderr = top.sigma_x_stderr / r.sigma_x0_max;
  r.resonance_frequency = top.frequency;
  r.sigma_res = top.sigma_x;
  r.sigma_res_stderr = top.sigma_x_stderr;
}

}  // namespace

Reference make_reference(const Scene& scene, const ReferencePlan& plan, int threads,
                         const ProgressSink& log) {
  const double cpu0 = cpu_now();
  const Design& d = scene.design;
  Reference ref;
  ref.scene = scene.name;
  ref.scene_json = scene_fingerprint(d);
  ref.created = now_iso();
  const double fn = d.structure.natural_frequency, lo = d.excitation.band_lo, hi = d.excitation.band_hi;
  const BandPeak bare = sigma_x0_band_max(lo, hi, fn, d.structure.damping_ratio, d.excitation.amplitude);
  ref.sigma_x0_max = bare.sigma;
  ParallelOptions po;
  po.threads = threads;
  po.stop = log.stop;
  const std::uint64_t ref_seed = 7777;  // a seed family of its own: not the bench's seeds
  static_assert(ref_seed + 2 == reference_measure_seed);

  // 1. Locate the band maximum roughly: a coarse sweep with the scene's Verlet (only where).
  //    Given frequencies (a top known from an earlier reference) skip it: the step check then
  //    runs at their middle one.
  for (double f : plan.frequencies)
    if (f < lo || f > hi)
      throw DesignError(
          fmt::format("--ref-frequencies: {} Hz is outside {}'s band [{}, {}] Hz", f, scene.name, lo, hi));
  if (!plan.frequencies.empty()) {
    ref.locate_periods = plan.locate_periods;
    ref.locate_transient = plan.locate_transient;
    ref.locate_seeds = 0;
    say(log, fmt::format("{}: no coarse sweep: measuring at the {} given frequencies", scene.name,
                         plan.frequencies.size()));
  } else {
    ref.locate_periods = plan.locate_periods;
    ref.locate_transient = plan.locate_transient;
    ref.locate_seeds = plan.locate_seeds;
    const Design dl =
        with_sim(scene, "verlet", 0, plan.locate_periods, plan.locate_transient, plan.locate_seeds, ref_seed);
    const auto got = run_frequencies(dl, band_frequencies(dl, plan.locate_points), po);
    for (const FrequencyResult& f : got) ref.locate.push_back(point_of(f));
    say(log, fmt::format("{}: located: coarse maximum at {:.4g} Hz ({} points, {} periods, {} seed(s))",
                         scene.name,
                         std::max_element(ref.locate.begin(), ref.locate.end(),
                                          [](auto& a, auto& b) { return a.sigma_x < b.sigma_x; })
                             ->frequency,
                         plan.locate_points, plan.locate_periods, plan.locate_seeds));
  }
  const double f_c = !plan.frequencies.empty()
                         ? plan.frequencies[plan.frequencies.size() / 2]
                         : std::max_element(ref.locate.begin(), ref.locate.end(), [](auto& a, auto& b) {
                             return a.sigma_x < b.sigma_x;
                           })->frequency;
  ref.check_frequency = f_c;

  // 2. Step convergence, RK4 and Verlet at rising resolutions from the same start, over the
  //    longest horizon (from the start, no transient) on which the changes shrink as the step
  //    falls: beyond it the trajectories part (chaos) and a change says nothing about the step.
  std::vector<double> res = plan.check_resolutions;
  std::sort(res.begin(), res.end());
  for (int k = 0; k < plan.check_seeds; ++k) ref.check_seeds.push_back(replicate_seed(ref_seed + 1, k));
  struct Trial {
    double horizon = 0;
    std::vector<std::vector<double>> rk4, verlet;  // [seed][resolution]
    std::vector<double> dt;
  };
  auto run_trial = [&](double horizon) {
    Trial t;
    t.horizon = horizon;
    t.rk4.assign(ref.check_seeds.size(), {});
    t.verlet.assign(ref.check_seeds.size(), {});
    // One model per (integrator, resolution); seeds share it.
    std::vector<std::pair<std::string, double>> cfg;
    for (double r : res) cfg.emplace_back("rk4", r);
    for (double r : res)
      if (r < res.back()) cfg.emplace_back("verlet", r);
    std::vector<Model> models;
    for (auto& [integ, r] : cfg) {
      Design dd = with_sim(scene, integ, r, std::max(horizon, 1e-3), 0, 1, ref_seed);
      models.push_back(compile_model(dd, f_c));
    }
    for (size_t c = 0; c < cfg.size(); ++c)
      if (cfg[c].first == "rk4") t.dt.push_back(models[c].dt);
    // Tasks: (config, seed), run in parallel.
    const int tasks = static_cast<int>(cfg.size() * ref.check_seeds.size());
    std::vector<double> out(tasks, nan);
    std::vector<std::exception_ptr> err(tasks);
    std::atomic<int> next{0};
    auto worker = [&] {
      for (int i; (i = next.fetch_add(1)) < tasks;) {
        const int c = i / static_cast<int>(ref.check_seeds.size()),
                  s = i % static_cast<int>(ref.check_seeds.size());
        try {
          RunControl ctl;
          ctl.stop = log.stop;
          out[i] = run_one(models[c], ref.check_seeds[s], ctl).sigma_x;
        } catch (...) {
          err[i] = std::current_exception();
        }
      }
    };
    const int nt = std::max(1, std::min(threads > 0 ? threads : default_threads(), tasks));
    std::vector<std::thread> pool;
    for (int i = 1; i < nt; ++i) pool.emplace_back(worker);
    worker();
    for (auto& th : pool) th.join();
    for (auto& e : err)
      if (e) std::rethrow_exception(e);
    for (size_t c = 0; c < cfg.size(); ++c)
      for (size_t s = 0; s < ref.check_seeds.size(); ++s)
        (cfg[c].first == "rk4" ? t.rk4 : t.verlet)[s].push_back(out[c * ref.check_seeds.size() + s]);
    return t;
  };
  // Changes on halving the step, per seed; converged when they shrink from each resolution to
  // the next (by at least a quarter) for every seed.
  auto changes = [](const std::vector<double>& v) {
    std::vector<double> c;
    for (size_t i = 0; i + 1 < v.size(); ++i) c.push_back(std::fabs(v[i] / v[i + 1] - 1));
    return c;
  };
  auto converges = [&](const Trial& t) {
    for (const auto& v : t.rk4) {
      const auto c = changes(v);
      for (size_t i = 0; i + 1 < c.size(); ++i)
        if (!(c[i + 1] <= 0.75 * c[i] || c[i + 1] < 1e-5)) return false;
    }
    return true;
  };
  std::vector<double> horizons;
  if (plan.check_periods > 0)
    horizons = {plan.check_periods};
  else
    horizons = {0.5, 1, 2, 4, 8, 16};
  Trial best;
  bool have = false, converged = false;
  for (double h : horizons) {
    check_stop(log);
    Trial t = run_trial(h);
    const bool ok = converges(t);
    say(log, fmt::format("{}: step check over {} period(s): {}", scene.name, h,
                         res.size() < 3 ? "two resolutions: the change is measured, its shrinking cannot be"
                         : ok           ? "converges"
                                        : "does not converge (chaos)"));
    if (ok || !have) {
      best = std::move(t);
      have = true;
    }
    converged |= ok;
    // Two resolutions always "converge" (there is no second change to compare): longer horizons
    // would only be more chaotic.
    if (!ok || res.size() < 3) break;
  }
  ref.check_periods = best.horizon;
  // The check separates the step's error from chaos only where the changes on halving shrink
  // as the step falls: a change that does not shrink is the trajectories parting (or an impact's
  // onset moving between steps), and on a short horizon it is small at any step. A bed parts
  // from the first tenth of a period (fig9-200: changes of 1e-4 to 6e-4 from 25 to 200 steps
  // per contact, none shrinking), and two resolutions cannot show a shrink at all. The choice
  // below is the same either way (the issue's rule: halving changes sigma_x by < 0.1 %); the
  // text says whether the check could tell, and that the half-step measurement is the test.
  const bool established = converged && res.size() >= 3;
  int chosen = static_cast<int>(res.size()) - 1;
  for (int i = 0; i + 1 < static_cast<int>(res.size()); ++i) {
    double worst = 0;
    for (const auto& v : best.rk4) worst = std::max(worst, changes(v)[i]);
    if (worst < 1e-3) {
      chosen = i;
      ref.check_spread = worst;
      break;
    }
  }
  const bool within = ref.check_spread > 0 || chosen + 1 < static_cast<int>(res.size());
  const std::vector<double>& v0 = best.rk4[0];
  const double finest = v0.back();
  for (size_t i = 0; i < res.size(); ++i) {
    ConvergenceRow row{"rk4",
                       res[i],
                       best.dt[i],
                       v0[i],
                       i + 1 < res.size() ? std::fabs(v0[i] / v0[i + 1] - 1) : nan,
                       std::fabs(v0[i] / finest - 1)};
    ref.convergence.push_back(row);
  }
  for (size_t i = 0; i < best.verlet[0].size(); ++i) {
    const std::vector<double>& w = best.verlet[0];
    ConvergenceRow row{"verlet",
                       res[i],
                       best.dt[i],
                       w[i],
                       i + 1 < w.size() ? std::fabs(w[i] / w[i + 1] - 1) : nan,
                       std::fabs(w[i] / finest - 1)};
    ref.convergence.push_back(row);
  }

  // 3. The measurement's integrator: RK4 at the chosen resolution unless its estimated cost is
  //    beyond the budget; then Verlet at the coarsest resolution within 0.1 % of the finest RK4
  //    (on every check seed), else at the chosen one.
  const double spc_rk4 = res[chosen];
  const Design probe = with_sim(scene, "rk4", spc_rk4, plan.periods, plan.transient_periods, 1, ref_seed);
  const double sps = seconds_per_particle_step(probe, f_c);
  const Model pm = compile_model(probe, f_c);
  const double est = sps * pm.n * static_cast<double>(pm.total_steps) * plan.fine_points * plan.seeds;
  std::string integ = plan.integrator;
  if (integ == "auto") integ = est <= plan.budget_seconds ? "rk4" : "verlet";
  double spc = spc_rk4;
  if (integ == "verlet") {
    spc = res.back();
    for (size_t i = 0; i + 1 < res.size(); ++i) {
      double worst = 0;
      for (size_t s = 0; s < best.verlet.size(); ++s)
        worst = std::max(worst, std::fabs(best.verlet[s][i] / best.rk4[s].back() - 1));
      if (worst < 1e-3) {
        spc = res[i];
        break;
      }
    }
  }
  ref.integrator = integ;
  ref.steps_per_contact = spc;
  const std::string verlet_note =
      "; Verlet at this resolution is within 0.1 % of the finest RK4 on the check where the table says so";
  const std::string untested = plan.stat_check
                                   ? " (the half-step measurement below is the test)"
                                   : " (the half-step measurement, which is the test, was skipped)";
  const std::string change =
      within
          ? fmt::format(
                "RK4 at {} steps per contact changes sigma_x by {:.2g} at most on halving the step (< 0.1 %)",
                spc_rk4, ref.check_spread)
          : fmt::format(
                "No halving changed sigma_x by less than 0.1 % for every start, so RK4's resolution is the "
                "finest, {} steps per contact",
                spc_rk4);
  const std::string verdict =
      established
          ? fmt::format(
                "this is the longest horizon of those tried on which the change on halving the step "
                "shrinks as the step falls for every start (further out the trajectories part, chaos, "
                "and a change measures that, not the step). {}",
                change)
      : res.size() < 3
          ? fmt::format(
                "{}; but with two resolutions the check cannot see the change shrink as the step falls, "
                "so it cannot tell the step's error from the trajectories parting (chaos): it does not "
                "establish the step's convergence{}",
                change, untested)
          : fmt::format(
                "on no horizon tried did the change on halving shrink as the step fell for every "
                "start (the trajectories part from the first horizon, chaos, or an impact's onset "
                "moves between steps). {}; but the check does not establish the step's convergence{}",
                change, untested);
  ref.how = fmt::format(
      "From {} start(s) at {:.4g} Hz ({}), sigma_x over the first {} period(s) with RK4 at "
      "{} steps per contact: {}. The measurement uses {} at {} steps per contact{}.",
      ref.check_seeds.size(), f_c,
      plan.frequencies.empty() ? "the coarse maximum" : "the middle given frequency", best.horizon,
      fmt::join(res, ", "), verdict, integ, spc,
      integ == "rk4" ? ""
      : plan.integrator == "verlet"
          ? fmt::format(" (Verlet as asked, --ref-integrator verlet; RK4 was estimated at {:.0f} CPU s{})",
                        est, verlet_note)
          : fmt::format(" (RK4 was estimated at {:.0f} CPU s, over the budget of {:.0f} s{})", est,
                        plan.budget_seconds, verlet_note));
  say(log, fmt::format("{}: reference integrator {} at {} steps per contact", scene.name, integ, spc));

  // 4. Measure around the coarse maximum; extend while the largest fine point is at an end.
  ref.periods = plan.periods;
  ref.transient_periods = plan.transient_periods;
  ref.seeds = plan.seeds;
  const Design dm =
      with_sim(scene, integ, spc, plan.periods, plan.transient_periods, plan.seeds, ref_seed + 2);
  ref.measure_settings = measurement_settings(dm);
  const double h = plan.fine_spacing * fn;
  std::vector<double> f;
  const int half = plan.fine_points / 2;
  for (int k = -half; k <= half; ++k) f.push_back(std::clamp(f_c + k * h, lo, hi));
  f.erase(std::unique(f.begin(), f.end()), f.end());
  auto measure = [&](const std::vector<double>& fs) {
    check_stop(log);
    for (const FrequencyResult& r : run_frequencies(dm, fs, po)) ref.points.push_back(point_of(r));
    std::sort(ref.points.begin(), ref.points.end(),
              [](auto& a, auto& b) { return a.frequency < b.frequency; });
    say(log, fmt::format("{}: measured {} point(s), {} seeds x {} periods", scene.name, fs.size(), plan.seeds,
                         plan.periods));
  };
  if (!plan.frequencies.empty()) f = plan.frequencies;
  measure(f);
  for (int extra = 0; extra < 4 && plan.frequencies.empty(); ++extra) {
    const auto top = std::max_element(ref.points.begin(), ref.points.end(),
                                      [](auto& a, auto& b) { return a.sigma_x < b.sigma_x; });
    if (top == ref.points.begin() && top->frequency > lo + 1e-9 * hi)
      measure({std::max(lo, top->frequency - h)});
    else if (top == ref.points.end() - 1 && top->frequency < hi - 1e-9 * hi)
      measure({std::min(hi, top->frequency + h)});
    else
      break;
  }
  // Refine: halve the spacing around the largest point until it is below plan.resolution x fn
  //    or both neighbours are within one combined standard error of it (a flat top, where
  //    further points would only pick noise).
  auto top_index = [&] {
    return static_cast<int>(std::max_element(ref.points.begin(), ref.points.end(),
                                             [](auto& a, auto& b) { return a.sigma_x < b.sigma_x; }) -
                            ref.points.begin());
  };
  for (int round = 0; round < 12 && plan.frequencies.empty(); ++round) {
    const int i = top_index(), n = static_cast<int>(ref.points.size());
    if (i == 0 || i == n - 1) break;  // at the band's edge
    const ReferencePoint &L = ref.points[i - 1], &C = ref.points[i], &R = ref.points[i + 1];
    const bool flat = C.sigma_x - L.sigma_x <= std::hypot(C.sigma_x_stderr, L.sigma_x_stderr) &&
                      C.sigma_x - R.sigma_x <= std::hypot(C.sigma_x_stderr, R.sigma_x_stderr);
    std::vector<double> next;
    if (C.frequency - L.frequency > 2 * plan.resolution * fn)
      next.push_back(0.5 * (L.frequency + C.frequency));
    if (R.frequency - C.frequency > 2 * plan.resolution * fn)
      next.push_back(0.5 * (C.frequency + R.frequency));
    if (flat || next.empty()) break;
    measure(next);
  }
  read_top(ref);
  const ReferencePoint top = ref.points[top_index()];

  // 5. The statistical step check: the resonance again at half the step, the same seeds and
  //    window. With chaos this is the only check that speaks for the long window; its floor is
  //    the two standard errors combined (conservative: the same starts correlate them).
  if (plan.stat_check) {
    check_stop(log);
    const Design d2 =
        with_sim(scene, integ, 2 * spc, plan.periods, plan.transient_periods, plan.seeds, ref_seed + 2);
    const ReferencePoint p2 = point_of(run_frequencies(d2, {top.frequency}, po)[0]);
    ref.half_step_sigma = p2.sigma_x;
    ref.half_step_change = top.sigma_x / p2.sigma_x - 1;
    ref.half_step_floor = std::hypot(top.sigma_x_stderr, p2.sigma_x_stderr) / p2.sigma_x;
    say(log, fmt::format("{}: halving the step at {:.4g} Hz changes sigma_x by {:+.3f} % (floor {:.3f} %)",
                         scene.name, top.frequency, 100 * ref.half_step_change, 100 * ref.half_step_floor));
  }
  ref.cpu_seconds = cpu_now() - cpu0;
  return ref;
}

ReferencePoint pooled(const ReferencePoint& p, const std::vector<double>& more) {
  // A point added to the reference (with_new_points) has no seeds: the update below then gives
  // the new block's own mean and standard error, which needs two seeds or more.
  if (p.seeds == 0 && more.size() < 2)
    throw std::invalid_argument("pooled: a new point needs two seeds or more");
  if (p.seeds == 1) throw std::invalid_argument("pooled: a point needs two seeds or more");
  if (more.empty()) return p;
  // Mean and sum of squared deviations of the seeds so far, recovered from the stored
  // standard error (stat_of: se^2 = M2 / (n - 1) / n), then Chan's update with the new block.
  const double na = p.seeds;
  const double m2a = p.sigma_x_stderr * p.sigma_x_stderr * na * (na - 1);
  const Stat b = stat_of(more);
  double m2b = 0;
  for (double x : more) m2b += (x - b.mean) * (x - b.mean);
  const double nb = b.n, n = na + nb, delta = b.mean - p.sigma_x;
  ReferencePoint q = p;
  q.seeds = p.seeds + b.n;
  q.sigma_x = p.sigma_x + delta * nb / n;
  const double m2 = m2a + m2b + delta * delta * na * nb / n;
  q.sigma_x_stderr = std::sqrt(m2 / (n - 1) / n);
  q.values.insert(q.values.end(), more.begin(), more.end());  // still the last seeds' values
  return q;
}

json measurement_settings(const Design& d) {
  json s = d.raw.contains("simulation") ? d.raw["simulation"] : json::object();
  s.erase("seed");
  s.erase("replicates");
  return s;
}

Design reference_measure_design(const Scene& scene, const Reference& ref) {
  return with_sim(scene, ref.integrator, ref.steps_per_contact, ref.periods, ref.transient_periods, 1,
                  reference_measure_seed);
}

std::vector<opt::RunTask> extension_tasks(const Reference& ref, const Design& design, int seeds,
                                          const std::vector<double>& at) {
  std::vector<const ReferencePoint*> chosen;
  for (const ReferencePoint& p : ref.points)
    if (at.empty() || std::find(at.begin(), at.end(), p.frequency) != at.end()) chosen.push_back(&p);
  for (double f : at)
    if (std::find_if(ref.points.begin(), ref.points.end(),
                     [&](const ReferencePoint& p) { return p.frequency == f; }) == ref.points.end()) {
      std::vector<std::string> have;
      for (const ReferencePoint& p : ref.points) have.push_back(fmt::format("{}", p.frequency));
      throw std::invalid_argument(
          fmt::format("{} Hz is not one of the reference's points ({} Hz)", f, fmt::join(have, ", ")));
    }
  std::vector<opt::RunTask> tasks;
  for (int k = 0; k < seeds; ++k)
    for (const ReferencePoint* p : chosen) tasks.push_back({&design, p->frequency, p->seeds + k});
  return tasks;
}

Reference with_new_points(const Reference& ref, const Design& scene, const std::vector<double>& add) {
  Reference r = ref;
  const double lo = scene.excitation.band_lo, hi = scene.excitation.band_hi;
  for (double f : add) {
    if (!(f >= lo && f <= hi))
      throw std::invalid_argument(fmt::format("{} Hz is outside the scene's band [{}, {}] Hz", f, lo, hi));
    if (std::any_of(r.points.begin(), r.points.end(),
                    [&](const ReferencePoint& p) { return p.frequency == f; }))
      throw std::invalid_argument(
          fmt::format("{} Hz is already one of the reference's points (--extend-at adds seeds there)", f));
    ReferencePoint p;
    p.frequency = f;
    r.points.insert(std::upper_bound(r.points.begin(), r.points.end(), f,
                                     [](double x, const ReferencePoint& q) { return x < q.frequency; }),
                    p);
  }
  return r;
}

Reference extended(const Reference& ref, const std::vector<opt::RunTask>& tasks,
                   const std::vector<RunResult>& results, const std::string& command) {
  std::vector<double> at;  // the points the runs add to, in the reference's order
  for (const ReferencePoint& p : ref.points)
    if (std::any_of(tasks.begin(), tasks.end(),
                    [&](const opt::RunTask& t) { return t.frequency == p.frequency; }))
      at.push_back(p.frequency);
  if (tasks.size() != results.size() || at.empty() || tasks.size() % at.size() != 0)
    throw std::invalid_argument("extended: results do not match the tasks");
  Reference r = ref;
  if (r.measure_settings.is_null() && !tasks.empty())
    r.measure_settings = measurement_settings(*tasks.front().design);
  for (ReferencePoint& p : r.points) {
    std::vector<double> more;
    for (size_t i = 0; i < tasks.size(); ++i)
      if (tasks[i].frequency == p.frequency) more.push_back(results[i].sigma_x);
    p = pooled(p, more);
  }
  read_top(r);
  r.seeds = r.points.front().seeds;
  for (const ReferencePoint& p : r.points) r.seeds = std::min(r.seeds, p.seeds);
  double seconds = 0;  // of the runs themselves, also those a journal kept from an earlier try
  for (const RunResult& x : results) seconds += x.wall_seconds;
  const int per_point = static_cast<int>(tasks.size() / at.size());
  if (at.size() == ref.points.size()) at.clear();  // every point: the record says nothing more
  r.extensions.push_back({now_iso(), per_point, seconds, command, at});
  return r;
}

// ---------------------------------------------------------------------------------------------
// Bench.

namespace {

struct Sample {
  std::vector<Evaluation::Point> points;
  double ratio = nan, ratio_stderr = nan, peak_frequency = nan;
  double ratio_fit = nan, ratio_fit_stderr = nan;
  double vertex = 0;  // > 0: R read at a bed's vertex, at this frequency (no parabola fitted)
  double work = 0, flown = 0, coarse = 0;
  int runs = 0, frequencies = 0;
  double window = 0, energy = 0, overlap = 0;
};

// A guard run (sample = false) counts in the work, windows and runs, not as a sample.
void account(Sample& s, const FrequencyResult& f, const Model& m, bool sample = true) {
  Evaluation::Point pt{f.frequency, f.sigma_x, f.sigma_x_stderr, 0, static_cast<int>(f.replicates.size())};
  for (const RunResult& r : f.replicates) pt.window_periods += window_periods_of(r, m) / f.replicates.size();
  if (sample) s.points.push_back(pt);
  for (const RunResult& r : f.replicates) {
    s.work += static_cast<double>(r.steps) * m.n;
    s.flown += static_cast<double>(r.flown_steps) * m.n;
    s.coarse += static_cast<double>(r.coarse_steps) * m.n;
    s.window += window_periods_of(r, m);
    s.energy = std::max(s.energy, r.energy.closing_error());
    s.overlap = std::max(s.overlap, r.max_overlap);
    ++s.runs;
  }
  if (sample) ++s.frequencies;
}

// R of a configured design, the solver's way.
Sample solve(const Design& d, const Solver& s, int threads, const std::atomic<bool>* stop) {
  Sample out;
  if (s.method == Method::sweep) {
    ParallelOptions po;
    po.threads = threads;
    po.stop = stop;
    const SweepResult sw = sweep(d, d.simulation.points, po);
    for (const FrequencyResult& f : sw.points) account(out, f, compile_model(d, f.frequency));
    out.ratio = sw.ratio;
    out.ratio_stderr = sw.ratio_stderr;
    out.peak_frequency = sw.peak_frequency;
    // The sweep's neighbours, one each side.
    const double spacing = sw.points.size() > 1 ? sw.points[1].frequency - sw.points[0].frequency : 0;
    const opt::PeakFit fit = opt::fit_peak(opt::peak_points(sw.points), 1.01 * spacing, 1);
    if (fit.used && sw.sigma_x0_max > 0) {
      out.ratio_fit = fit.value / sw.sigma_x0_max;
      out.ratio_fit_stderr = fit.se / sw.sigma_x0_max;
    }
  } else {
    opt::ObjectiveOptions oo;
    oo.threads = threads;
    oo.stop = stop;
    if (s.fit) oo.peak.estimate = opt::PeakEstimate::fit;
    if (s.cold) oo.peak.warm_transient = 0;
    if (s.largest) oo.peak.vertex_replicates = 0;
    if (s.fine) oo.peak.screen_steps_per_contact = 0;
    if (s.window_particles >= 0) oo.peak.window_particles = s.window_particles;
    if (s.vertex_flank >= 0) oo.peak.vertex_flank = s.vertex_flank;
    if (s.vertex_screen >= 0) oo.peak.vertex_screen = s.vertex_screen;
    if (s.sharp_points >= 0) oo.peak.sharp_points = s.sharp_points;
    opt::Objective obj(d, oo);
    opt::DesignPoint p{d.container.length, d.particles.count, d.particles.diameter, d.particles.density,
                       d.excitation.amplitude};
    const opt::Evaluation& e = obj.evaluate(p);
    const Design de = obj.design_at(obj.rounded(p));
    for (const FrequencyResult& f : e.samples) account(out, f, compile_model(de, f.frequency));
    const Design dg = opt::screen_design(de, oo.peak);
    for (const FrequencyResult& f : e.guards) account(out, f, compile_model(dg, f.frequency), false);
    // Every run the Objective makes is a sample's or a guard's; should one ever be neither, it
    // counts at the mean work of those kept rather than not at all.
    if (e.runs > out.runs && out.runs > 0) {
      out.work *= static_cast<double>(e.runs) / out.runs;
      out.window *= static_cast<double>(e.runs) / out.runs;
      out.runs = e.runs;
    }
    out.ratio = e.ratio;
    out.ratio_stderr = e.ratio_stderr;
    out.peak_frequency = e.peak_frequency;
    out.vertex = e.vertex;
    const opt::PeakFit fit = opt::fit_peak(opt::peak_points(e.samples, static_cast<size_t>(e.replicates)),
                                           oo.peak.step * d.structure.natural_frequency);
    if (fit.used) {
      out.ratio_fit = fit.value / e.sigma_x0_max;
      out.ratio_fit_stderr = fit.se / e.sigma_x0_max;
    }
  }
  if (out.runs > 0) out.window /= out.runs;
  return out;
}

// Particle-steps of a fixed-window evaluation, known before it runs; for a peak search, an
// estimate (the usual 6 frequencies); for an early stop, its cap.
double planned_work(const Design& d, const Solver& s, double f_hint) {
  if (s.method == Method::sweep) {
    double w = 0;
    for (double f : band_frequencies(d, d.simulation.points)) {
      const Model m = compile_model(d, f);
      w += static_cast<double>(m.total_steps) * m.n;
    }
    return w;
  }
  const Model m = compile_model(d, f_hint);
  return 6.0 * static_cast<double>(m.total_steps) * m.n;
}

// The reference's measured point at `frequency` (where an evaluation's sigma_x at the resonance
// was run), or null.
const ReferencePoint* reference_point_at(const Reference& ref, double frequency) {
  for (const ReferencePoint& p : ref.points)
    if (std::fabs(p.frequency - frequency) <= 1e-9 * std::fabs(frequency)) return &p;
  return nullptr;
}

// Whether an evaluation's wall time counts at `threads` worker threads (0: every one does): wall
// time on one thread and on two do not average.
bool timed_at(const Evaluation& e, int threads) {
  return threads <= 0 || e.threads == threads;
}

// A row's statistics over its evaluations, and its errors against the scene's reference.
// The wall-clock figures (seconds, rate, mean wall) come from the evaluations timed_at
// `timing_threads`; the errors, the work and the CPU seconds come from every evaluation.
void summarize(Row& row, const SceneResult& res, double target, int timing_threads = 0) {
  if (row.status != "ok" || row.evals.empty()) return;
  std::vector<double> r, rf, sg, pf, work, wall, cpu, win;
  double best = std::numeric_limits<double>::infinity();
  row.energy_error = 0;
  row.max_overlap = 0;
  for (const Evaluation& e : row.evals) {
    r.push_back(e.ratio);
    if (std::isfinite(e.ratio_fit)) rf.push_back(e.ratio_fit);
    if (std::isfinite(e.peak_frequency)) pf.push_back(e.peak_frequency);
    work.push_back(e.particle_steps);
    cpu.push_back(e.cpu_seconds);
    win.push_back(e.window_periods);
    if (timed_at(e, timing_threads)) {
      wall.push_back(e.wall_seconds);
      if (e.particle_steps > 0) best = std::min(best, e.wall_seconds / e.particle_steps);
    }
    row.energy_error = std::max(row.energy_error, e.energy_error);
    row.max_overlap = std::max(row.max_overlap, e.max_overlap);
  }
  row.ratio = stat_of(r);
  if (rf.size() == r.size()) row.ratio_fit = stat_of(rf);
  // sigma_x compares with the reference at one frequency. Evaluations pooled from runs against
  // different references may have run it at different ones: the largest group at a frequency the
  // reference measured (the earliest such frequency on a tie) stands for the row.
  std::map<double, int> at;
  for (const Evaluation& e : row.evals)
    if (std::isfinite(e.sigma_res_frequency) &&
        (!res.have_reference || reference_point_at(res.reference, e.sigma_res_frequency)))
      ++at[e.sigma_res_frequency];
  if (!at.empty()) {
    auto most = std::max_element(at.begin(), at.end(), [](auto& a, auto& b) { return a.second < b.second; });
    row.sigma_frequency = most->first;
    for (const Evaluation& e : row.evals)
      if (e.sigma_res_frequency == row.sigma_frequency) sg.push_back(e.sigma_res);
  }
  row.sigma_seeds = static_cast<int>(sg.size());
  row.sigma_res = stat_of(sg);
  row.peak_frequency = stat_of(pf);
  if (row.peak_frequency.n >= 2)
    row.peak_frequency_sd = row.peak_frequency.stderr_ * std::sqrt(row.peak_frequency.n);
  row.work = stat_of(work).mean;  // over every seed: the work does not depend on the threads
  row.seconds = std::isfinite(best) ? row.work * best : nan;
  row.rate = std::isfinite(best) ? 1 / best : nan;
  row.seconds_mean = stat_of(wall).mean;
  row.cpu_seconds = stat_of(cpu).mean;
  row.window_periods = stat_of(win).mean;
  if (res.have_reference) {
    row.ratio_error = error_of(row.ratio, res.reference.ratio, res.reference.ratio_stderr, target);
    if (const ReferencePoint* p =
            row.sigma_seeds > 0 ? reference_point_at(res.reference, row.sigma_frequency) : nullptr)
      row.sigma_error = error_of(row.sigma_res, p->sigma_x, p->sigma_x_stderr, target);
    if (row.ratio_fit.n > 0)
      row.ratio_fit_error = error_of(row.ratio_fit, res.reference.ratio, res.reference.ratio_stderr, target);
  }
}

}  // namespace

std::vector<SceneResult> run_bench(const std::vector<Scene>& scenes, const std::vector<const Solver*>& list,
                                   const Options& opt) {
  const int threads = opt.threads > 0 ? opt.threads : default_threads();
  std::vector<SceneResult> out;
  for (const Scene& sc : scenes) {
    SceneResult res;
    res.scene = sc;
    res.have_reference = load_reference(opt.reference_dir, sc, res.reference, res.reference_note);
    const Design& d = sc.design;
    const BandPeak bare =
        sigma_x0_band_max(d.excitation.band_lo, d.excitation.band_hi, d.structure.natural_frequency,
                          d.structure.damping_ratio, d.excitation.amplitude);
    const double f_res = res.have_reference ? res.reference.resonance_frequency : bare.frequency;
    if (!res.have_reference)
      say(opt.log, fmt::format("{}: {}; errors not measured", sc.name, res.reference_note));

    // Set-up: configured designs for every seed (errors surface before any work), cost estimates.
    std::vector<std::uint64_t> seeds;
    for (int k = 0; k < opt.seeds; ++k) seeds.push_back(opt.seed_base + static_cast<std::uint64_t>(k));
    std::vector<std::vector<Design>> designs(list.size());
    // (integrator, dt, pair search, wall early-out, rotation, coarse steps) -> seconds per
    // particle-step, one thread: the skip rows run the same step at another cost.
    using CostKey = std::tuple<int, double, int, bool, bool, int>;
    std::map<CostKey, double> sps;
    const auto cost_key = [](const Solver& s, const Model& m) {
      return CostKey(static_cast<int>(s.integrator), m.dt, static_cast<int>(m.pairs), m.skip_walls,
                     m.friction, m.rest_steps);
    };
    for (size_t c = 0; c < list.size(); ++c) {
      const Solver& s = *list[c];
      Row row;
      row.scene = sc.name;
      row.solver = s.name;
      row.particles = d.particles.count * d.container.units;
      for (std::uint64_t seed : seeds) designs[c].push_back(configure(d, s, seed));
      if (s.target_stderr > 0 && !early_stop_available())
        row.note =
            "early stop unavailable in this build (the design reader does not know "
            "simulation.target_stderr): "
            "fixed window";
      const Design& d0 = designs[c][0];
      const Model m0 = compile_model(d0, f_res);
      const CostKey key = cost_key(s, m0);
      if (!sps.count(key)) sps[key] = seconds_per_particle_step(d0, f_res);
      const int parallel = std::min(threads, s.method == Method::sweep ? d0.simulation.points : 2);
      const double est = planned_work(d0, s, f_res) * sps[key] / parallel;
      const bool fixed_work = s.method == Method::sweep && !(s.target_stderr > 0 && early_stop_available());
      if (est > opt.max_seconds) {
        if (fixed_work) {
          row.status = "scaled";
        } else if (!(s.target_stderr > 0 && early_stop_available())) {
          row.status = "skipped";
          row.note = fmt::format("skipped: one evaluation estimated at {:.0f} s > --max-seconds {:.0f}", est,
                                 opt.max_seconds);
        }
      }
      res.rows.push_back(row);
    }

    // A stop (SIGINT, SIGTERM) keeps what finished: the rows hold the seeds done, the scene is
    // marked, and later scenes are not started.
    const auto stopping = [&] { return opt.log.stop && opt.log.stop->load(); };
    try {
      // Scaled configurations: a few frequencies, a few periods, the cost scaled linearly.
      for (size_t c = 0; c < list.size(); ++c) {
        Row& row = res.rows[c];
        if (row.status != "scaled") continue;
        check_stop(opt.log);
        const Solver& s = *list[c];
        const Design& full = designs[c][0];
        const double work_full = planned_work(full, s, f_res);
        const Model m0 = compile_model(full, f_res);
        const double per_period =
            static_cast<double>(m0.steps_per_period) * m0.n;  // particle-steps per period, one run
        const double sp = sps[cost_key(s, m0)];
        // About a minute of measurement (at most max_seconds / 4) on `threads` frequencies at once.
        const double periods = std::clamp(std::floor(std::min(60.0, opt.max_seconds / 4) / (sp * per_period)),
                                          1.0, s.periods / 2);
        json j = full.raw;
        j["simulation"]["periods"] = periods;
        j["simulation"]["transient_periods"] = std::floor(periods / 2);
        const Design small = design_from_json(j, full.source);
        std::vector<double> fs = band_frequencies(full, full.simulation.points);
        fs.resize(std::min<size_t>(fs.size(), static_cast<size_t>(threads)));
        ParallelOptions po;
        po.threads = threads;
        po.stop = opt.log.stop;
        const double w0 = wall_now(), c0 = cpu_now();
        const auto got = run_frequencies(small, fs, po);
        const double wall = wall_now() - w0, cpu = cpu_now() - c0;
        Sample smp;
        for (const FrequencyResult& f : got) account(smp, f, compile_model(small, f.frequency));
        row.work = work_full;
        row.rate = smp.work / wall;
        row.seconds = work_full / row.rate;
        row.seconds_mean = row.seconds;
        row.cpu_seconds = cpu / smp.work * work_full;
        row.window_periods = s.periods - s.transient_periods;
        row.note = fmt::format(
            "scaled: measured on {} frequencies x {} periods ({:.3g} particle-steps, {:.1f} s) and "
            "scaled linearly to {} x {} periods; no error measured",
            fs.size(), periods, smp.work, wall, full.simulation.points, s.periods);
        say(opt.log, fmt::format("{} / {}: {}", sc.name, s.name, row.note));
      }

      // Full configurations, interleaved: for each seed, every configuration once.
      for (size_t k = 0; k < seeds.size(); ++k)
        for (size_t c = 0; c < list.size(); ++c) {
          Row& row = res.rows[c];
          if (row.status != "ok") continue;
          check_stop(opt.log);
          const Solver& s = *list[c];
          const Design& dk = designs[c][k];
          Evaluation ev;
          ev.seed = seeds[k];
          const double w0 = wall_now(), c0 = cpu_now();
          const Sample smp = solve(dk, s, threads, opt.log.stop);
          ev.wall_seconds = wall_now() - w0;
          ev.cpu_seconds = cpu_now() - c0;
          ev.threads = threads;
          ev.ratio = smp.ratio;
          ev.ratio_stderr = smp.ratio_stderr;
          ev.ratio_fit = smp.ratio_fit;
          ev.ratio_fit_stderr = smp.ratio_fit_stderr;
          ev.peak_frequency = smp.peak_frequency;
          ev.particle_steps = smp.work;
          ev.flown_steps = smp.flown;
          ev.coarse_steps = smp.coarse;
          ev.runs = smp.runs;
          ev.frequencies = smp.frequencies;
          ev.window_periods = smp.window;
          ev.samples = smp.points;
          ev.energy_error = smp.energy;
          ev.max_overlap = smp.overlap;
          // sigma_x at the resonance: one more run with the same settings, not part of the time.
          ParallelOptions po;
          po.threads = threads;
          po.stop = opt.log.stop;
          const FrequencyResult fr = run_frequencies(dk, {f_res}, po)[0];
          ev.sigma_res = fr.sigma_x;
          ev.sigma_res_stderr = fr.sigma_x_stderr;
          ev.sigma_res_frequency = f_res;
          row.evals.push_back(ev);
          say(opt.log,
              fmt::format("{} / {} seed {}: R = {:.4f} ({}), {:.1f} s, {} runs at {} frequencies{}{}",
                          sc.name, s.name, ev.seed, ev.ratio,
                          smp.vertex > 0 ? fmt::format("read at the vertex, {:.4f} Hz", smp.vertex)
                                         : fmt::format("parabola through the top: {:.4f}", ev.ratio_fit),
                          ev.wall_seconds, ev.runs, ev.frequencies,
                          ev.flown_steps > 0 ? fmt::format(", {:.1f} % of the steps flown",
                                                           100 * ev.flown_steps / ev.particle_steps)
                                             : "",
                          ev.coarse_steps > 0 ? fmt::format(", {:.1f} % of the steps in coarse steps",
                                                            100 * ev.coarse_steps / ev.particle_steps)
                                              : ""));
        }

    } catch (const StopRequested&) {  // a real SimulationError goes on up
      if (!stopping()) throw;
      res.stopped = true;
      for (Row& row : res.rows)
        if (row.status == "scaled" && !(row.rate > 0)) {
          row.status = "skipped";
          row.note = "stopped before its scaled measurement finished";
        } else if (row.status == "ok" && row.evals.empty()) {
          row.status = "skipped";
          row.note = "stopped before its first seed finished";
        } else if (row.status == "ok") {  // the rows of one scene can differ by a seed
          row.note += fmt::format("{}stopped after {} of {} seeds", row.note.empty() ? "" : "; ",
                                  row.evals.size(), seeds.size());
        }
    }

    // Statistics.
    for (Row& row : res.rows) summarize(row, res, opt.target);
    const bool stopped = res.stopped;
    out.push_back(std::move(res));
    if (stopped) break;
  }
  return out;
}

// ---------------------------------------------------------------------------------------------
// Output.

namespace {

std::string pct(double x, int digits = 2) {
  return std::isfinite(x) ? fmt::format("{:.{}f}", 100 * x, digits) : "-";
}
std::string num(double x, const char* f = "{:.4g}") {
  return std::isfinite(x) ? fmt::format(fmt::runtime(f), x) : "-";
}

json stat_json(const Stat& s) {
  return {{"mean", number_or_null(s.mean)}, {"stderr", number_or_null(s.stderr_)}, {"n", s.n}};
}
json err_json(const ErrorStat& e) {
  return {{"relative_error", number_or_null(e.error)},
          {"noise_floor", number_or_null(e.floor)},
          {"verdict", e.verdict}};
}

const Row* find_row(const SceneResult& s, const std::string& solver) {
  for (const Row& r : s.rows)
    if (r.solver == solver) return &r;
  return nullptr;
}

json samples_json(const std::vector<Evaluation::Point>& pts) {
  json a = json::array();
  for (const Evaluation::Point& p : pts)
    a.push_back({{"frequency_hz", p.frequency},
                 {"sigma_x", p.sigma_x},
                 {"sigma_x_stderr", p.sigma_x_stderr},
                 {"replicates", p.replicates},
                 {"window_periods", p.window_periods}});
  return a;
}

}  // namespace

json to_json(const std::vector<SceneResult>& results, const Options& opt) {
  json scenes = json::array();
  for (const SceneResult& s : results) {
    json rows = json::array();
    for (const Row& r : s.rows) {
      json ev = json::array();
      for (const Evaluation& e : r.evals)
        ev.push_back({{"seed", e.seed},
                      {"ratio", number_or_null(e.ratio)},
                      {"ratio_stderr", number_or_null(e.ratio_stderr)},
                      {"ratio_fit", number_or_null(e.ratio_fit)},
                      {"ratio_fit_stderr", number_or_null(e.ratio_fit_stderr)},
                      {"peak_frequency_hz", number_or_null(e.peak_frequency)},
                      {"sigma_res", number_or_null(e.sigma_res)},
                      {"sigma_res_stderr", number_or_null(e.sigma_res_stderr)},
                      {"sigma_res_frequency_hz", e.sigma_res_frequency},
                      {"wall_seconds", e.wall_seconds},
                      {"cpu_seconds", e.cpu_seconds},
                      {"threads", e.threads},
                      {"particle_steps", e.particle_steps},
                      {"flown_steps", e.flown_steps},
                      {"coarse_steps", e.coarse_steps},
                      {"runs", e.runs},
                      {"frequencies", e.frequencies},
                      {"window_periods", e.window_periods},
                      {"energy_closing_error", e.energy_error},
                      {"max_overlap_ratio", e.max_overlap},
                      {"samples", samples_json(e.samples)}});
      const Solver* sv = find_solver(r.solver);
      rows.push_back({{"solver", r.solver},
                      {"summary", sv ? sv->summary : ""},
                      {"settings", sv ? solver_settings(*sv) : json(nullptr)},
                      {"status", r.status},
                      {"note", r.note},
                      {"particles", r.particles},
                      {"seconds", number_or_null(r.seconds)},
                      {"seconds_mean", number_or_null(r.seconds_mean)},
                      {"cpu_seconds", number_or_null(r.cpu_seconds)},
                      {"particle_steps", r.work},
                      {"particle_steps_per_second", number_or_null(r.rate)},
                      {"window_periods", number_or_null(r.window_periods)},
                      {"ratio", stat_json(r.ratio)},
                      {"ratio_error", err_json(r.ratio_error)},
                      {"ratio_fit", stat_json(r.ratio_fit)},
                      {"ratio_fit_error", err_json(r.ratio_fit_error)},
                      {"sigma_res", stat_json(r.sigma_res)},
                      {"sigma_res_error", err_json(r.sigma_error)},
                      {"sigma_res_frequency_hz", number_or_null(r.sigma_frequency)},
                      {"sigma_res_seeds", r.sigma_seeds},
                      {"peak_frequency_hz", stat_json(r.peak_frequency)},
                      {"energy_closing_error", number_or_null(r.energy_error)},
                      {"max_overlap_ratio", number_or_null(r.max_overlap)},
                      {"evaluations", ev}});
    }
    json j = {{"scene", s.scene.name},
              {"path", s.scene.path},
              {"scene_physics", scene_fingerprint(s.scene.design)},
              {"rows", rows}};
    if (s.have_reference) {
      j["reference"] = {{"ratio", s.reference.ratio},
                        {"ratio_stderr", s.reference.ratio_stderr},
                        {"resonance_frequency_hz", s.reference.resonance_frequency},
                        {"sigma_res", s.reference.sigma_res},
                        {"sigma_res_stderr", s.reference.sigma_res_stderr},
                        {"ratio_top_selection_bias", number_or_null(top_selection_bias(s.reference.points))},
                        {"integrator", s.reference.integrator},
                        {"steps_per_contact", s.reference.steps_per_contact},
                        {"how", s.reference.how}};
    } else {
      j["reference"] = nullptr;
      j["reference_note"] = s.reference_note;
    }
    scenes.push_back(j);
  }
  return {{"seeds", opt.seeds},
          {"seed_base", opt.seed_base},
          {"threads", opt.threads > 0 ? opt.threads : default_threads()},
          {"max_seconds", opt.max_seconds},
          {"target", opt.target},
          {"early_stop_available", early_stop_available()},
          {"timing",
           "seconds = particle-steps of an evaluation x the smallest wall seconds per particle-step over its "
           "seeds "
           "(min-of-k); seeds of all configurations interleaved"},
          {"scenes", scenes}};
}

namespace {

Evaluation evaluation_from_json(const json& e, double sigma_frequency, int threads) {
  Evaluation v;
  v.threads = e.value("threads", threads);  // since session 13 each evaluation says; before, its file
  v.seed = e.at("seed").get<std::uint64_t>();
  v.ratio = number_or_nan(e, "ratio");
  v.ratio_stderr = number_or_nan(e, "ratio_stderr");
  v.ratio_fit = number_or_nan(e, "ratio_fit");
  v.ratio_fit_stderr = number_or_nan(e, "ratio_fit_stderr");
  v.peak_frequency = number_or_nan(e, "peak_frequency_hz");
  v.sigma_res = number_or_nan(e, "sigma_res");
  v.sigma_res_stderr = number_or_nan(e, "sigma_res_stderr");
  v.sigma_res_frequency =
      e.contains("sigma_res_frequency_hz") ? number_or_nan(e, "sigma_res_frequency_hz") : sigma_frequency;
  v.wall_seconds = e.at("wall_seconds").get<double>();
  v.cpu_seconds = e.at("cpu_seconds").get<double>();
  v.particle_steps = e.at("particle_steps").get<double>();
  v.flown_steps = e.value("flown_steps", 0.0);
  v.coarse_steps = e.value("coarse_steps", 0.0);
  v.runs = e.at("runs").get<int>();
  v.frequencies = e.at("frequencies").get<int>();
  v.window_periods = e.at("window_periods").get<double>();
  v.energy_error = e.at("energy_closing_error").get<double>();
  v.max_overlap = e.at("max_overlap_ratio").get<double>();
  for (const json& p : e.value("samples", json::array()))
    v.samples.push_back({p.at("frequency_hz").get<double>(), p.at("sigma_x").get<double>(),
                         p.at("sigma_x_stderr").get<double>(), p.at("window_periods").get<double>(),
                         p.at("replicates").get<int>()});
  return v;
}

}  // namespace

std::vector<SceneResult> pool(const std::vector<PooledFile>& files, const std::string& scene_dir,
                              const Options& opt, const std::map<std::string, std::string>& as) {
  for (const auto& [from_name, to_name] : as)
    if (!find_solver(to_name))
      throw std::runtime_error(
          fmt::format("--pool-as {}={}: no configuration {} in this build", from_name, to_name, to_name));
  std::vector<SceneResult> out;
  std::map<std::pair<std::string, std::string>, std::vector<std::string>> renamed;  // files, per row
  std::set<std::string> matched;  // the OLD names of `as` some file has
  std::map<std::pair<std::string, std::string>, std::string> summary_of, first_file;
  std::map<std::pair<std::string, std::string>, std::vector<std::string>> from;  // files that gave seeds
  std::map<std::tuple<std::string, std::string, std::uint64_t>, std::string> seen;
  for (const PooledFile& f : files) {
    auto fail = [&](const std::string& why) { throw std::runtime_error(f.path + ": " + why); };
    if (!f.json.is_object() || !f.json.contains("scenes") || !f.json["scenes"].is_array())
      fail("not the --json output of pdamp bench");
    if (f.json.value("early_stop_available", true) != early_stop_available())
      fail("made by a build without the early stop, which this one has (or the other way round)");
    try {
      for (const json& js : f.json.at("scenes")) {
        const std::string name = js.at("scene").get<std::string>();
        auto it =
            std::find_if(out.begin(), out.end(), [&](const SceneResult& r) { return r.scene.name == name; });
        if (it == out.end()) {
          SceneResult r;
          r.scene = load_scene(name, scene_dir);
          r.have_reference = load_reference(opt.reference_dir, r.scene, r.reference, r.reference_note);
          out.push_back(std::move(r));
          it = out.end() - 1;
        }
        // Files that recorded the physics must have run this scene's (older ones did not say).
        if (js.contains("scene_physics") && js["scene_physics"] != scene_fingerprint(it->scene.design))
          fail(fmt::format("scene {}: run on other physics than {} has now", name, it->scene.path));
        const double f_sx = js.contains("reference") && js["reference"].is_object()
                                ? number_or_nan(js["reference"], "resonance_frequency_hz")
                                : nan;
        for (const json& jr : js.at("rows")) {
          const std::string ran_as = jr.at("solver").get<std::string>(),
                            ran_summary = jr.value("summary", "");
          auto rename = as.find(ran_as);
          if (rename != as.end()) matched.insert(ran_as);
          // OLD = NEW renames the rows of earlier versions of NEW only: this build's pass as they are.
          if (rename != as.end() && rename->first == rename->second &&
              ran_summary == find_solver(rename->second)->summary)
            rename = as.end();
          const std::string solver = rename == as.end() ? ran_as : rename->second;
          const std::string summary = rename == as.end() ? ran_summary : find_solver(solver)->summary;
          const auto key = std::make_pair(name, solver);
          if (rename != as.end())
            renamed[key].push_back(
                fmt::format("{} (ran as {})", fs::path(f.path).filename().string(), ran_as));
          // The summary, and the settings where the file has them (since session 11); the code
          // behind a configuration is not recorded, so pool runs of builds whose solver is the same.
          const Solver* known = find_solver(solver);
          if (jr.contains("settings") && known && jr["settings"] != solver_settings(*known))
            fail(fmt::format("{} / {} has other settings than this build's {}", name, ran_as, solver));
          if (!summary_of.count(key)) {
            summary_of[key] = summary;
            first_file[key] = f.path;
          } else if (summary_of[key] != summary) {
            fail(fmt::format("{} / {} is another configuration than {} in {}", name, ran_as, solver,
                             first_file[key]));
          }
          auto row = std::find_if(it->rows.begin(), it->rows.end(),
                                  [&](const Row& r) { return r.solver == solver; });
          if (row == it->rows.end()) {
            Row r;
            r.scene = name;
            r.solver = solver;
            r.particles = jr.at("particles").get<int>();
            it->rows.push_back(std::move(r));
            row = it->rows.end() - 1;
          }
          const std::string status = jr.at("status").get<std::string>();
          if (status != "ok") {  // scaled or skipped: no seeds to pool
            // A scaled row's cost is its measurement: kept, so that the pooled table, the speed
            // factors and the picture have it, its wall time only from the pool's thread count.
            // The first scaled row with such a time stands; a skipped one never replaces it.
            const bool have_scaled = row->status == "scaled";
            const bool timed_scaled = have_scaled && std::isfinite(row->seconds);
            const bool take = row->evals.empty() && !timed_scaled && !(have_scaled && status != "scaled");
            if (take) {
              row->status = status;
              row->note = jr.value("note", "");
              row->work = row->seconds = row->seconds_mean = row->cpu_seconds = row->rate = nan;
              row->window_periods = nan;
              if (status == "scaled") {
                row->work = number_or_nan(jr, "particle_steps");
                row->cpu_seconds = number_or_nan(jr, "cpu_seconds");
                row->window_periods = number_or_nan(jr, "window_periods");
                const int ran_on = f.json.value("threads", 0);
                if (opt.threads <= 0 || ran_on == opt.threads) {
                  row->seconds = number_or_nan(jr, "seconds");
                  row->seconds_mean = number_or_nan(jr, "seconds_mean");
                  row->rate = number_or_nan(jr, "particle_steps_per_second");
                } else {
                  row->note +=
                      fmt::format("; no wall time: measured on {} thread(s), not {}", ran_on, opt.threads);
                }
              }
            }
            continue;
          }
          for (const json& e : jr.at("evaluations")) {
            Evaluation v = evaluation_from_json(e, f_sx, f.json.value("threads", 0));
            const auto id = std::make_tuple(name, solver, v.seed);
            if (seen.count(id))
              fail(
                  fmt::format("{} / {} seed {} is also in {}: the same evaluation twice would understate the "
                              "standard error",
                              name, solver, v.seed, seen[id]));
            seen[id] = f.path;
            auto& files_of_row = from[key];
            const std::string file = fs::path(f.path).filename().string();
            if (files_of_row.empty() || files_of_row.back() != file) files_of_row.push_back(file);
            row->status = "ok";
            row->note.clear();
            row->evals.push_back(std::move(v));
          }
        }
      }
    } catch (const json::exception& e) {
      fail(e.what());
    }
  }
  for (const auto& [from_name, to_name] : as)
    if (!matched.count(from_name))
      throw std::runtime_error(
          fmt::format("--pool-as {}={}: no file has a row {} (a misspelt name renames nothing)", from_name,
                      to_name, from_name));
  for (SceneResult& r : out)
    for (Row& row : r.rows) {
      std::sort(row.evals.begin(), row.evals.end(), [](auto& a, auto& b) { return a.seed < b.seed; });
      summarize(row, r, opt.target, opt.threads);
      if (row.status == "ok") {
        row.note = fmt::format("{} seeds pooled from {}", row.evals.size(),
                               fmt::join(from[{r.scene.name, row.solver}], ", "));
        const auto timed = std::count_if(row.evals.begin(), row.evals.end(),
                                         [&](const Evaluation& e) { return timed_at(e, opt.threads); });
        if (timed == 0)
          row.note += fmt::format(
              "; no wall times: none of its seeds ran on {} thread(s); CPU seconds from all", opt.threads);
        else if (timed < static_cast<std::ptrdiff_t>(row.evals.size()))
          row.note += fmt::format("; wall times from the {} on {} thread(s) only, CPU seconds from all",
                                  timed, opt.threads);
        if (row.sigma_seeds == 0)
          row.note += "; no sigma_x error: none of its seeds ran it at a frequency the reference measured";
        else if (row.sigma_seeds < static_cast<int>(row.evals.size()))
          row.note += fmt::format(
              "; sigma_x from the {} seeds that ran it at {:g} Hz (the other {} at other frequencies)",
              row.sigma_seeds, row.sigma_frequency, row.evals.size() - row.sigma_seeds);
        const auto& ren = renamed[{r.scene.name, row.solver}];
        if (!ren.empty()) row.note += fmt::format("; renamed by --pool-as: {}", fmt::join(ren, ", "));
      }
    }
  return out;
}

std::string to_csv(const std::vector<SceneResult>& results) {
  std::string out =
      "scene,solver,status,particles,seconds,seconds_mean,cpu_seconds,particle_steps,particle_steps_per_"
      "second,"
      "window_periods,seeds,ratio,ratio_stderr,ratio_ref,ratio_error,ratio_noise_floor,ratio_verdict,sigma_"
      "res,"
      "sigma_res_stderr,sigma_res_ref,sigma_error,sigma_noise_floor,energy_closing_error,max_overlap_ratio,"
      "ratio_fit,"
      "ratio_fit_error,note\n";
  auto f = [](double x) { return std::isfinite(x) ? fmt::format("{:.9g}", x) : std::string(); };
  for (const SceneResult& s : results)
    for (const Row& r : s.rows) {
      std::string note = r.note;
      std::replace(note.begin(), note.end(), '"', '\'');
      out += fmt::format(
          "{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},\"{}\"\n",
          s.scene.name, r.solver, r.status, r.particles, f(r.seconds), f(r.seconds_mean), f(r.cpu_seconds),
          f(r.work), f(r.rate), f(r.window_periods), r.ratio.n, f(r.ratio.mean), f(r.ratio.stderr_),
          s.have_reference ? f(s.reference.ratio) : "", f(r.ratio_error.error), f(r.ratio_error.floor),
          r.ratio_error.verdict, f(r.sigma_res.mean), f(r.sigma_res.stderr_),
          s.have_reference ? f(s.reference.sigma_res) : "", f(r.sigma_error.error), f(r.sigma_error.floor),
          f(r.energy_error), f(r.max_overlap), r.ratio_fit.n > 0 ? f(r.ratio_fit.mean) : "",
          r.ratio_fit.n > 0 ? f(r.ratio_fit_error.error) : "", note);
    }
  return out;
}

std::string table(const std::vector<SceneResult>& results, const Options& opt) {
  std::string out;
  for (const SceneResult& s : results) {
    out += fmt::format("\n{} ({} particles)", s.scene.name,
                       s.scene.design.particles.count * s.scene.design.container.units);
    if (s.have_reference) {
      // Points extended apart (--extend-at, --add-point) hold different seed counts: say the range.
      int fewest = s.reference.seeds, most = s.reference.seeds;
      for (const ReferencePoint& p : s.reference.points) {
        fewest = std::min(fewest, p.seeds);
        most = std::max(most, p.seeds);
      }
      out += fmt::format(
          ": reference R = {:.4f} +- {:.4f}, sigma_x = {:.4e} m +- {:.2g} % at {:.4g} Hz ({} at {} steps "
          "per contact, {} seeds x {} periods)\n",
          s.reference.ratio, s.reference.ratio_stderr, s.reference.sigma_res,
          100 * s.reference.sigma_res_stderr / s.reference.sigma_res, s.reference.resonance_frequency,
          s.reference.integrator, s.reference.steps_per_contact,
          fewest == most ? fmt::format("{}", most) : fmt::format("{}-{}", fewest, most), s.reference.periods);
    }
    const double bias =
        s.have_reference && s.reference.points.size() > 1 ? top_selection_bias(s.reference.points) : nan;
    if (std::isfinite(bias))
      out += fmt::format(
          "  (R_ref is the largest of {} measured means; from their noise alone it reads high by about "
          "{:.2f} %)\n",
          s.reference.points.size(), 100 * bias);
    if (s.have_reference && s.reference.points.size() > 1) {
      // R_ref is the largest point; at the edge of those measured, the maximum may lie beyond.
      const auto [lo, hi] = std::minmax_element(s.reference.points.begin(), s.reference.points.end(),
                                                [](auto& a, auto& b) { return a.frequency < b.frequency; });
      if (s.reference.resonance_frequency == lo->frequency ||
          s.reference.resonance_frequency == hi->frequency)
        out += fmt::format(
            "  (the top, {:.4g} Hz, is the {} frequency measured: the maximum is not bracketed; "
            "--extend-reference N --add-point F measures beyond it)\n",
            s.reference.resonance_frequency,
            s.reference.resonance_frequency == hi->frequency ? "highest" : "lowest");
    }
    if (!s.have_reference) out += fmt::format(": {}\n", s.reference_note);
    size_t w = 13;  // the solver column: the longest name's width, so a long one keeps the columns
    for (const Row& r : s.rows) w = std::max(w, r.solver.size());
    out += fmt::format("  {:<{}} {:>9} {:>9} {:>10} {:>7} {:>15} {:>8} {:>7} {:>5} {:>8} {:>7} {:>8}\n",
                       "solver", w, "time [s]", "mean [s]", "psteps/s", "window", "R (+- se)", "err R %",
                       "floor %", "", "err sx %", "floor %", "ledger");
    for (const Row& r : s.rows) {
      if (r.status == "skipped") {
        out += fmt::format("  {:<{}} {}\n", r.solver, w, r.note);
        continue;
      }
      const std::string rr = std::isfinite(r.ratio.mean)
                                 ? fmt::format("{:.4f}+-{}", r.ratio.mean, num(r.ratio.stderr_, "{:.4f}"))
                                 : std::string("-");
      out += fmt::format("  {:<{}} {:>9} {:>9} {:>10} {:>7} {:>15} {:>8} {:>7} {:>5} {:>8} {:>7} {:>8}{}\n",
                         r.solver, w, num(r.seconds, "{:.4g}"), num(r.seconds_mean, "{:.4g}"),
                         num(r.rate, "{:.3g}"), num(r.window_periods, "{:.0f}"), rr, pct(r.ratio_error.error),
                         pct(r.ratio_error.floor), r.ratio_error.verdict, pct(r.sigma_error.error),
                         pct(r.sigma_error.floor), num(r.energy_error, "{:.1e}"),
                         r.status == "scaled" ? "  (scaled)" : "");
      if (!r.note.empty() && r.status != "scaled") out += fmt::format("  {:<{}}   note: {}\n", "", w, r.note);
    }
    for (const Row& r : s.rows)
      if (r.status == "scaled") out += fmt::format("  {}: {}\n", r.solver, r.note);
    // Where the rows read R against where the reference's top is (a diagnostic: a search whose
    // readings sit off the top, or spread about it, reads low by the curvature times that).
    for (const Row& r : s.rows)
      if (r.status == "ok" && r.peak_frequency.n >= 2 && s.have_reference)
        out += fmt::format(
            "  {}: R read at {:.4f} +- {:.4f} Hz over the seeds (sd {:.4f} Hz); the reference's top is "
            "at {:.4g} Hz\n",
            r.solver, r.peak_frequency.mean, r.peak_frequency.stderr_, r.peak_frequency_sd,
            s.reference.resonance_frequency);
    // The same samples read by a parabola (a diagnostic beside every row, see peak_fit.h).
    for (const Row& r : s.rows)
      if (r.ratio_fit.n > 0)
        out += fmt::format(
            "  {}: R read by a parabola through the top samples {:.4f} +- {}, err {} % (floor {} %) {}\n",
            r.solver, r.ratio_fit.mean, num(r.ratio_fit.stderr_, "{:.4f}"), pct(r.ratio_fit_error.error),
            pct(r.ratio_fit_error.floor), r.ratio_fit_error.verdict);
  }
  out += fmt::format(
      "\ntime: particle-steps x the best seconds per particle-step over the seeds (at most {}) on {} "
      "thread(s); mean: mean wall seconds per evaluation on those threads; window: mean measurement periods "
      "per run; errors relative to the reference, "
      "floor = "
      "combined standard error (seeds of the configuration and of the reference); verdict against {} %: ok = "
      "|err| + 2 "
      "floor <= target, ok? = within 2 floors of it, FAIL = beyond; one seed: ok? or FAIL? (its own spread "
      "unknown); sx = sigma_x at the "
      "reference's "
      "resonance (an "
      "extra run per seed, not timed); ledger = worst energy closing error.\n",
      opt.seeds, opt.threads > 0 ? opt.threads : default_threads(), 100 * opt.target);
  return out;
}

std::string speed_factors(const std::vector<SceneResult>& results, const std::string& fast,
                          const std::string& slow) {
  std::string out;
  for (const SceneResult& s : results) {
    const Row* a = find_row(s, fast);
    const Row* b = find_row(s, slow);
    if (!a || !b || !std::isfinite(a->seconds) || !std::isfinite(b->seconds) || a->seconds <= 0) continue;
    out += fmt::format(
        "{}: {} is {:.1f} x faster than {} ({:.4g} s vs {:.4g} s{}); {} error of R {} % (floor {} %): {}\n",
        s.scene.name, fast, b->seconds / a->seconds, slow, a->seconds, b->seconds,
        b->status == "scaled" ? ", the latter scaled" : "", fast, pct(a->ratio_error.error),
        pct(a->ratio_error.floor), a->ratio_error.verdict.empty() ? "not measured" : a->ratio_error.verdict);
  }
  return out;
}

void plot(const std::vector<SceneResult>& results, const std::string& path) {
  const bool svg = path.ends_with(".svg");
  if (!svg && !path.ends_with(".png"))
    throw std::runtime_error(fmt::format("{}: the picture must end in .svg or .png", path));
  const int n = static_cast<int>(results.size());
  const int cols = n <= 1 ? 1 : 2, rows = (n + cols - 1) / cols;
  std::string g;
  g += fmt::format(
      "set multiplot layout {},{} title 'pdamp bench: |error of R| against time (Pareto front in red)'\n",
      rows, cols);
  g += "set logscale xy\nset grid\nset key off\nset xlabel 'time per evaluation [s]'\nset ylabel '|error of "
       "R| [%]'\n";
  g += "set format y '%g'\n";
  int block = 0;
  for (const SceneResult& s : results) {
    struct P {
      double t, e, f;
      std::string name;
    };
    std::vector<P> pts, timed;
    for (const Row& r : s.rows) {
      if (!std::isfinite(r.seconds)) continue;
      if (std::isfinite(r.ratio_error.error))
        pts.push_back({r.seconds, std::max(1e-4, 100 * std::fabs(r.ratio_error.error)),
                       100 * r.ratio_error.floor, r.solver});
      else
        timed.push_back({r.seconds, 0, 0, r.solver});
    }
    std::sort(pts.begin(), pts.end(), [](const P& a, const P& b) { return a.t < b.t; });
    std::vector<P> front;
    for (const P& p : pts)
      if (front.empty() || p.e < front.back().e) front.push_back(p);
    double ymax = 1, ymin = 0.01;
    for (const P& p : pts) ymax = std::max(ymax, p.e + p.f), ymin = std::min(ymin, std::max(1e-4, p.e));
    const double ytop = ymax * 3;
    // Only non-empty data blocks: gnuplot 5.4 crashes on a block of NaN under a log scale.
    std::vector<std::string> clauses = {"1 with lines dashtype 2 lc rgb 'gray' title 'target'"};
    if (!pts.empty()) {
      g += fmt::format("$d{} << EOD\n", block);
      for (const P& p : pts)
        g += fmt::format("{:.6g} {:.6g} {:.6g} {:.6g} \"{}\"\n", p.t, p.e, std::max(ymin / 2, p.e - p.f),
                         p.e + p.f, p.name);
      g += "EOD\n";
      g += fmt::format("$f{} << EOD\n", block);
      for (const P& p : front) g += fmt::format("{:.6g} {:.6g}\n", p.t, p.e);
      g += "EOD\n";
      clauses.push_back(fmt::format("$d{} using 1:2:3:4 with yerrorbars pt 7 lc rgb 'black'", block));
      clauses.push_back(fmt::format("$d{} using 1:2:5 with labels offset 1,0.6 left font ',9'", block));
      clauses.push_back(fmt::format("$f{} using 1:2 with steps lw 2 lc rgb 'red'", block));
    }
    if (!timed.empty()) {
      g += fmt::format("$t{} << EOD\n", block);
      for (const P& p : timed)
        g += fmt::format("{:.6g} {:.6g} \"{} (time only)\"\n", p.t, ytop / 1.5, p.name);
      g += "EOD\n";
      clauses.push_back(fmt::format("$t{} using 1:2 with points pt 6 lc rgb 'blue'", block));
      clauses.push_back(fmt::format("$t{} using 1:2:3 with labels offset 1,-0.6 left font ',9'", block));
    }
    std::string title = s.scene.name;
    if (s.have_reference)
      title += fmt::format(" (R_{{ref}} = {:.4f})", s.reference.ratio);
    else
      title += " (no reference: time only)";
    g += fmt::format("set title '{}'\nset yrange [{:.3g}:{:.3g}]\n", title, ymin / 2, ytop);
    g += fmt::format("plot {}\n", fmt::join(clauses, ", "));
    ++block;
  }
  g += "unset multiplot\n";
  const std::string why = opt::run_gnuplot(g, path, {640 * cols, 420 * rows});
  if (!why.empty()) throw std::runtime_error(fmt::format("--plot: {}", why));
}

// ---------------------------------------------------------------------------------------------
// LAMMPS peer.

std::string default_peer_dir() { return (bench_dir() / "peers" / "lammps").string(); }

std::string peer_unavailable(const PeerOptions& o) {
  std::error_code ec;
  if (!fs::is_regular_file(fs::path(o.peer_dir) / "in.damper", ec) ||
      !fs::is_regular_file(fs::path(o.peer_dir) / "gen_scene.py", ec))
    return fmt::format("the LAMMPS peer's files (in.damper, gen_scene.py) are not in {}", o.peer_dir);
  if (shell(fmt::format("command -v {} > /dev/null 2>&1", quote(o.lmp))) != 0)
    return fmt::format("{} is not installed (apt-get install -y --no-install-recommends lammps)", o.lmp);
  if (shell(fmt::format("command -v {} > /dev/null 2>&1", quote(o.python))) != 0)
    return fmt::format("{} is not installed (gen_scene.py needs it)", o.python);
  return "";
}

bool parse_loop_time(const std::string& log, double& seconds, std::int64_t& steps, int& atoms) {
  const std::string key = "Loop time of ";
  const size_t p = log.rfind(key);
  if (p == std::string::npos) return false;
  std::istringstream in(log.substr(p + key.size()));
  std::string on, procs_word, for_word, steps_word, with_word;
  int procs = 0;
  in >> seconds >> on >> procs >> procs_word >> for_word >> steps >> steps_word >> with_word >> atoms;
  return static_cast<bool>(in) && on == "on" && for_word == "for" && with_word == "with";
}

Design peer_design(const PeerCase& c, const PeerOptions& o) {
  // LAMMPS moves the walls as prescribed motion, x_w = -A cos(w t), A = 5 mm at 11.4 Hz; pdamp's
  // container hangs on a structure. A heavy, stiff structure (M = 100 kg, fn = 1000 Hz, zeta =
  // 0.1) driven at 11.4 Hz with a = 5 mm follows the base within 0.02 % and is not moved by the
  // particles, so the container moves as LAMMPS's walls do (phase aside).
  const double f = 11.4;
  json j = {
      {"name", fmt::format("lammps-peer-{}", c.n)},
      {"description", "pdamp's side of the LAMMPS peer scene (optimize/bench.cpp, peer_design)"},
      {"structure", {{"mass", 100.0}, {"natural_frequency", 1000.0}, {"damping_ratio", 0.1}}},
      {"excitation", {{"amplitude", 0.005}, {"band", {0.9 * f, 1.1 * f}}}},
      {"container", {{"length", c.dx}, {"width", c.dy}, {"height", c.dz}}},
      {"particles", {{"count", c.n}, {"diameter", c.d}, {"density", 7800}}},
      {"contact",
       {{"restitution", 0.75}, {"friction", 0.05}, {"wall_stiffness", 1.3e5}, {"particle_stiffness", 1.3e5}}},
      {"gravity", 9.81},
      {"simulation",
       {{"periods", o.duration * f},
        {"transient_periods", 0},
        {"integrator", "verlet"},
        {"time_step", o.dt},
        {"seed", 12345},
        {"replicates", 1}}}};
  return design_from_json(j, "<lammps peer>");
}

std::vector<PeerResult> run_lammps_peer(const PeerOptions& o) {
  std::vector<PeerResult> out;
  TempDir tmp;
  const fs::path gen = fs::path(o.peer_dir) / "gen_scene.py", in = fs::path(o.peer_dir) / "in.damper";
  for (const PeerCase& c : o.cases) {
    PeerResult r;
    r.c = c;
    const fs::path dir = tmp.path / fmt::format("s{}", c.n);
    const fs::path err = tmp.path / "err.txt";
    const std::string g =
        fmt::format("{} {} --n {} --d {} --dx {} --dy {} --dz {} --seed 12345 --outdir {} > /dev/null 2> {}",
                    quote(o.python), quote(gen.string()), c.n, c.d, c.dx, c.dy, c.dz, quote(dir.string()),
                    quote(err.string()));
    if (shell(g) != 0) {
      r.note = "gen_scene.py failed: " + read_text(err);
      out.push_back(r);
      continue;
    }
    // pdamp's side: the same spheres, read from positions.csv, at rest.
    const Design d = peer_design(c, o);
    const Model m = compile_model(d, 11.4);
    State s0 = initial_state(m, d.simulation.seed);
    {
      std::istringstream csv(read_text(dir / "positions.csv"));
      std::string line;
      std::getline(csv, line);  // id,x,y,z,d
      int i = 0;
      while (std::getline(csv, line) && i < m.n) {
        std::replace(line.begin(), line.end(), ',', ' ');
        std::istringstream ls(line);
        int id;
        double x, y, z, dd;
        if (ls >> id >> x >> y >> z >> dd) s0.p[i++] = Vec3(x, y, z);
      }
      if (i != m.n) {
        r.note = fmt::format("positions.csv holds {} spheres, expected {}", i, m.n);
        out.push_back(r);
        continue;
      }
    }
    r.pdamp_dt = m.dt;
    r.pdamp_steps = m.total_steps;
    const std::string lmp_cmd = fmt::format(
        "cd {} && {} -in {} -var POSFILE {} -var D {} -var DX {} -var DY {} -var DZ {} -var DT {} -var T {} "
        "-var SKIN {} "
        "-var DIAG 0 -var OUTDIR {} -log {} -screen none > /dev/null 2> {}",
        quote(dir.string()), quote(o.lmp), quote(in.string()), quote((dir / "positions.in").string()), c.d,
        c.dx, c.dy, c.dz, o.dt, o.duration, c.skin, quote(dir.string()), quote((dir / "log.lammps").string()),
        quote(err.string()));
    for (int k = 0; k < std::max(1, o.repeats); ++k) {
      check_stop(o.log);
      // LAMMPS.
      if (shell(lmp_cmd) != 0) {
        r.note = "lmp failed: " + read_text(err).substr(0, 400);
        break;
      }
      double secs = 0;
      std::int64_t steps = 0;
      int atoms = 0;
      if (!parse_loop_time(read_text(dir / "log.lammps"), secs, steps, atoms)) {
        r.note = "no 'Loop time of' line in LAMMPS's log";
        break;
      }
      if (atoms != c.n) r.note = fmt::format("LAMMPS ended with {} of {} atoms (some lost)", atoms, c.n);
      r.steps = steps;
      if (!std::isfinite(r.lmp_seconds) || secs < r.lmp_seconds) r.lmp_seconds = secs;
      // pdamp, one thread.
      RunControl ctl;
      ctl.stop = o.log.stop;
      const RunResult rr = run_from(m, s0, d.simulation.seed, ctl);
      if (!std::isfinite(r.pdamp_seconds) || rr.wall_seconds < r.pdamp_seconds)
        r.pdamp_seconds = rr.wall_seconds;
      r.pdamp_steps = rr.steps;
      say(o.log, fmt::format("peer {} particles, try {}: LAMMPS {:.2f} s, pdamp {:.2f} s", c.n, k + 1, secs,
                             rr.wall_seconds));
    }
    if (std::isfinite(r.lmp_seconds) && r.lmp_seconds > 0)
      r.lmp_rate = static_cast<double>(c.n) * r.steps / r.lmp_seconds;
    if (std::isfinite(r.pdamp_seconds) && r.pdamp_seconds > 0)
      r.pdamp_rate = static_cast<double>(c.n) * r.pdamp_steps / r.pdamp_seconds;
    if (std::isfinite(r.lmp_rate) && std::isfinite(r.pdamp_rate)) r.ratio = r.pdamp_rate / r.lmp_rate;
    out.push_back(r);
  }
  return out;
}

std::string peer_table(const std::vector<PeerResult>& r) {
  std::string out = fmt::format("  {:>6} {:>9} {:>11} {:>9} {:>11} {:>12} {:>12} {:>7}\n", "N", "steps",
                                "LAMMPS [s]", "pdamp [s]", "pdamp dt", "LAMMPS ps/s", "pdamp ps/s", "ratio");
  for (const PeerResult& p : r) {
    out +=
        fmt::format("  {:>6} {:>9} {:>11} {:>9} {:>11} {:>12} {:>12} {:>7}\n", p.c.n, p.steps,
                    num(p.lmp_seconds, "{:.3f}"), num(p.pdamp_seconds, "{:.3f}"), num(p.pdamp_dt, "{:.4g}"),
                    num(p.lmp_rate, "{:.3g}"), num(p.pdamp_rate, "{:.3g}"), num(p.ratio, "{:.2f}"));
    if (!p.note.empty()) out += fmt::format("         note: {}\n", p.note);
  }
  return out;
}

json to_json(const std::vector<PeerResult>& r, const PeerOptions& o) {
  json rows = json::array();
  for (const PeerResult& p : r)
    rows.push_back({{"particles", p.c.n},
                    {"diameter", p.c.d},
                    {"box", {p.c.dx, p.c.dy, p.c.dz}},
                    {"steps", p.steps},
                    {"lammps_seconds", number_or_null(p.lmp_seconds)},
                    {"lammps_particle_steps_per_second", number_or_null(p.lmp_rate)},
                    {"pdamp_seconds", number_or_null(p.pdamp_seconds)},
                    {"pdamp_particle_steps_per_second", number_or_null(p.pdamp_rate)},
                    {"pdamp_dt", p.pdamp_dt},
                    {"pdamp_steps", p.pdamp_steps},
                    {"ratio", number_or_null(p.ratio)},
                    {"note", p.note}});
  return {{"peer", "lammps"},
          {"dt", o.dt},
          {"duration_s", o.duration},
          {"repeats", o.repeats},
          {"positions", "the same spheres: gen_scene.py's positions.csv read by pdamp"},
          {"threads", 1},
          {"cases", rows}};
}

}  // namespace pdamp::bench
