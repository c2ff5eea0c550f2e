// The solver configurations: how R of a design is computed. Which integrator at which step, a
// fixed measurement window or an early stop, a dense band sweep or a peak search, and the peak
// search's features and the simulator's skips one at a time. Each configuration is a handful
// of plain fields, so an ablation is one field changed from its neighbour and its effect is one
// row of the table.
#pragma once

#include <cstdint>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "sim/design.h"

namespace pdamp::bench {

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
  bool cold = false;         // peak only: every run from rest, no warm starts (peak.warm_transient 0)
  bool largest = false;      // peak only: R the largest sample, no vertex run (peak.vertex_replicates 0)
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
  // 0: cut by the budget; -1: the default's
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
  // The paper's fixed window (simulation.settle_periods 0): no settling check moves it.
  bool fixed_window = false;
  // peak only: the bracket method (search.peak.method bracket) instead of the model's
  bool bracket = false;
};

// The built-in configurations: "paper", "default" and one row per switch between them.
const std::vector<Solver>& solvers();
// A configuration's fields as JSON: what bench --json records and --pool compares.
nlohmann::json solver_settings(const Solver& s);
const Solver* find_solver(const std::string& name);

// Whether this build's design reader knows simulation.target_stderr (the early stop). Where it
// does not, a configuration asking for it runs with the fixed window and says so.
bool early_stop_available();

// The design a configuration evaluates: the scene with the configuration's integrator, step,
// window and early stop, one replicate, seed `seed`. Throws DesignError.
Design configure(const Design& scene, const Solver& s, std::uint64_t seed);

}  // namespace pdamp::bench
