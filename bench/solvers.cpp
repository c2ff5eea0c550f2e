#include "bench/solvers.h"

#include <algorithm>

namespace pdamp::bench {

using nlohmann::json;

namespace {

const char* integrator_name(Integrator i) {
  return i == Integrator::rk4 ? "rk4" : "verlet";
}

}  // namespace

const std::vector<Solver>& solvers() {
  // Each row differs from a neighbour in one switch, so the table shows what each one buys:
  //   paper -> verlet-fixed: the integrator;  paper -> rk4-peak: the peak search;
  //   verlet-fixed -> verlet-peak: the peak search; verlet-fixed -> verlet-early: the early stop;
  //   verlet-peak -> default, verlet-early -> default: the other of the two;
  //   default -> default-25: half the steps per contact; default -> default-fit: how R is read;
  //   default -> settled: a longer transient and more seeds at the top;
  //   default -> free-flight: the largest step the contacts present allow;
  //   verlet-peak -> window: more seeds at the top, over the paper's whole window.
  //   default -> bracket: the peak search's method (a model of sigma_x(f), or a bracket).
  // The bracket method's features, each off alone in a row of its own:
  //   bracket-cold: warm starts after the first round (a bed's);
  //   bracket-max: R at the vertex with fresh seeds rather than the largest sample (a bed's);
  //   bracket-fine: a bed's screening runs at 25 steps per contact rather than the scene's step;
  //   bracket-early: a large bed's vertex from rest over the whole window rather than warm and
  //   early-stopped; no-flank: a large bed's vertex placed from flanks at 0.85 of the centre or
  //   more; no-vertex-screen: a large bed's vertex placed from a step either side with 6 seeds
  //   each; no-sharp-refine: a few balls' sharp top refined past the budget.
  // The skips, each forced (default-pairs-brute, default-pairs-list, default-walls-all,
  // default-walls-cull, default-rotation): the answer unchanged (tests/skips_test.cpp), so the
  // time is what the skip buys; default-rest4, default-rest8: resting contacts at reduced
  // resolution.
  static const std::vector<Solver> s = [] {
    const auto bracket_row = [](const char* name, const char* summary, Solver r) {
      r.name = name;
      r.summary = summary;
      r.bracket = true;
      return r;
    };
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
         "the default: Verlet, early stop (target_stderr 0.01), the model's peak search (a grid over the "
         "band, then samples where a model of sigma_x(f) with the seeds' noise puts its upper bound highest)",
         Integrator::verlet, 0, 250, 50, 0.01, Method::peak, 0},
        bracket_row("bracket",
                    "default with the bracket peak search: three frequencies around the bare peak, bracketed "
                    "and refined; a bed of 100 balls or more read at its vertex from rest over the whole "
                    "window, placed from flanks at 0.85 of the centre or more and from a step either side "
                    "with 6 seeds each; fewer than 8 balls refine a sharp top past the budget",
                    {"", "", Integrator::verlet, 0, 250, 50, 0.01, Method::peak, 0}),
        {"default-25", "default at 25 steps per contact instead of 50: the step's cost against its error",
         Integrator::verlet, 25, 250, 50, 0.01, Method::peak, 0},
        {"default-fit",
         "default with R from a parabola through the top samples instead of the largest sample",
         Integrator::verlet, 0, 250, 50, 0.01, Method::peak, 0, true},
        {"settled",
         "default with a 100-period transient and 4 seeds at the samples near the top: what a dense bed's "
         "slow settling and seed spread ask for",
         Integrator::verlet, 0, 250, 100, 0.01, Method::peak, 0, false, 4},
        {"free-flight",
         "default with free flight: while no contact is in reach the particles jump along their parabolas "
         "and the structure steps alone (simulation.free_flight)",
         Integrator::verlet, 0, 250, 50, 0.01, Method::peak, 0, false, 1, true},
        {"window",
         "verlet-peak with 4 seeds at the samples near the top: the paper's whole window (model.md) for a "
         "bed that settles for longer than an early stop looks",
         Integrator::verlet, 0, 250, 50, 0, Method::peak, 0, false, 4},
        bracket_row(
            "bracket-cold",
            "bracket with every run from rest: no warm starts on the equivalent linear orbit after the first "
            "round (peak.warm_transient 0); a bed of 100 balls or more screens from rest in the default too",
            {"", "", Integrator::verlet, 0, 250, 50, 0.01, Method::peak, 0, false, 1, false, true}),
        bracket_row(
            "bracket-max",
            "bracket with R the largest sample: no last sample at the vertex with fresh seeds "
            "(peak.vertex_replicates 0)",
            {"", "", Integrator::verlet, 0, 250, 50, 0.01, Method::peak, 0, false, 1, false, false, true}),
        bracket_row("bracket-fine",
                    "bracket with a bed's screening runs (guards, flanks) at the scene's step, not 25 steps "
                    "per contact "
                    "(peak.screen_steps_per_contact 0)",
                    {"", "", Integrator::verlet, 0, 250, 50, 0.01, Method::peak, 0, false, 1, false, false,
                     false, true}),
        bracket_row(
            "bracket-early",
            "bracket with a bed of 100 balls or more read at its vertex warm and early-stopped like its "
            "neighbours, not from rest over the whole window (peak.window_particles 0)",
            {"", "", Integrator::verlet, 0, 250, 50, 0.01, Method::peak, 0, false, 1, false, false, false,
             false, 0}),
        bracket_row(
            "no-flank",
            "bracket with a large bed's vertex placed from the first top three close enough, whatever their "
            "flanks, not from flanks at 0.85 of the centre or more (peak.vertex_flank 0)",
            {"", "", Integrator::verlet, 0, 250, 50, 0.01, Method::peak, 0, false, 1, false, false, false,
             false, -1, 0}),
        bracket_row(
            "no-vertex-screen",
            "bracket with a large bed's vertex placed from the top three as found, one seed each, not from a "
            "step either side with 6 seeds each (peak.vertex_screen 1); screened from rest as in the default",
            {"", "", Integrator::verlet, 0, 250, 50, 0.01, Method::peak, 0, false, 1, false, false, false,
             false, -1, -1, 1}),
    };
    // The skip rows: the default with one skip forced, run only when named; and no-sharp-refine, whose
    // switch acts only on a few balls (a bed's search is the bracket row's to the bit).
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
    skip("no-sharp-refine",
         "bracket with a few balls' refinement cut by peak.max_points even where its top is still sharp "
         "(peak.sharp_points 0); a bed of 8 balls or more searches alike",
         [](Solver& r) {
           r.bracket = true;
           r.sharp_points = 0;
         });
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
    // The paper's rows keep its fixed window; every other row settles (docs/model.md section 4).
    for (Solver& r : v)
      if (r.name == "paper" || r.name == "rk4-peak" || r.name == "verlet-fixed" || r.name == "verlet-peak")
        r.fixed_window = true;
    return v;
  }();
  return s;
}

json solver_settings(const Solver& s) {
  json j = {{"integrator", integrator_name(s.integrator)},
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
  // The switches below are recorded only where a row sets them: a row that leaves one to the
  // default records no key for it, so its settings compare equal with bench files that have none.
  if (s.vertex_flank >= 0) j["vertex_flank"] = s.vertex_flank;
  if (s.vertex_screen >= 0) j["vertex_screen"] = s.vertex_screen;
  if (s.sharp_points >= 0) j["sharp_points"] = s.sharp_points;
  if (!s.pair_search.empty()) j["pair_search"] = s.pair_search;
  if (!s.walls.empty()) j["walls"] = s.walls;
  if (s.rotation) j["rotation"] = true;
  if (s.rest_steps > 1) j["rest_steps"] = s.rest_steps;
  if (s.fixed_window) j["fixed_window"] = true;
  if (s.method == Method::peak) j["peak_method"] = s.bracket ? "bracket" : "model";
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
  if (s.fixed_window) sim["settle_periods"] = 0;
  // The skips are the row's, as the fingerprint says: a scene's own are dropped.
  for (const char* k : {"pair_search", "skip_walls", "skip_rotation", "rest_steps"}) sim.erase(k);
  if (!s.pair_search.empty()) sim["pair_search"] = s.pair_search;
  if (!s.walls.empty()) sim["skip_walls"] = s.walls == "cull";
  if (s.rotation) sim["skip_rotation"] = false;
  if (s.rest_steps > 1) sim["rest_steps"] = s.rest_steps;
  j.erase("search");
  return design_from_json(j, scene.source);
}

}  // namespace pdamp::bench
