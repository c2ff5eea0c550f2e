// One leapfrog step of a settled bench scene, with impact tracking on (as in the measurement
// window). Each scene is first run from rest for `settle` periods at its resonance, so the
// contacts are those of a working damper, not of particles still falling. Items per second are
// particle-steps per second. The `_pairs_brute`, `_pairs_list`, `_walls_all`, `_walls_cull` and
// `_rotation` variants force a skip (simulation.pair_search, skip_walls, skip_rotation) one way:
// beside the plain one (the automatic choice) they time what the choice buys on that scene.
//
//   cmake -S . -B build-micro -DCMAKE_BUILD_TYPE=Release -DPDAMP_BUILD_BENCH=ON
//   cmake --build build-micro --target pdamp_micro && build-micro/bench/pdamp_micro
#include <benchmark/benchmark.h>

#include <fstream>
#include <memory>
#include <string>

#include "sim/design.h"
#include "sim/forces.h"
#include "sim/integrate.h"
#include "sim/model.h"
#include "sim/state.h"

namespace pdamp {
namespace {

struct Scene {
  Model m;
  State s;
  Scratch scratch;
  ImpactTally tally;
  Tracker track;
  Powers last;
};

// `physics`: a JSON merge patch on the scene (the contact's friction). `skip_off`: one more, a
// skip turned off; the scene is settled without it and only the timed steps take it, so the
// plain and the switched benchmark time the same kind of state.
std::unique_ptr<Scene> settled(const std::string& name, double frequency, double periods, const char* physics,
                               const char* skip_off) {
  std::ifstream in(std::string(PDAMP_SCENE_DIR) + "/" + name + ".json");
  nlohmann::json j = nlohmann::json::parse(in);
  j.merge_patch(nlohmann::json::parse(physics));
  const Design d = design_from_json(j, name);
  auto sc = std::make_unique<Scene>();
  sc->m = compile_model(d, frequency);
  sc->s = initial_state(sc->m, 1);
  State& s = sc->s;
  s.force.assign(sc->m.n, Vec3::Zero());
  s.torque.assign(sc->m.n, Vec3::Zero());
  s.wall.assign(sc->m.n * wall_slots(sc->m), WallEpisode{});
  s.wall_active.assign(sc->m.n, 0);
  prepare(sc->m, s, sc->scratch);
  sc->track.wall = s.wall.data();
  sc->track.state = &s;
  sc->track.tally = &sc->tally;
  sc->track.dt = sc->m.dt;
  sc->track.in_window = true;
  leapfrog_begin(sc->m, s);
  const auto steps = static_cast<std::int64_t>(periods * sc->m.steps_per_period);
  for (std::int64_t k = 0; k < steps; ++k) leapfrog_step(sc->m, s, sc->scratch, &sc->track, sc->last, k == 0);
  j.merge_patch(nlohmann::json::parse(skip_off));
  sc->m = compile_model(design_from_json(j, name), frequency);  // the same physics and step
  sc->scratch = Scratch{};
  // The switched model's own pair list. prepare() takes the leapfrog's half-step velocities for
  // the step's: the forces of one step off, harmless for a timing.
  prepare(sc->m, s, sc->scratch);
  return sc;
}

void step_bench(benchmark::State& st, const char* name, double frequency, double periods, const char* physics,
                const char* skip_off) {
  auto sc = settled(name, frequency, periods, physics, skip_off);
  for (auto _ : st) {
    leapfrog_step(sc->m, sc->s, sc->scratch, &sc->track, sc->last, false);
    benchmark::DoNotOptimize(sc->s.x);
  }
  st.SetItemsProcessed(st.iterations() * sc->m.n);
  st.counters["particles"] = sc->m.n;
}

// Resonances from the bench references (baseline-16: 11.4 Hz) or near the damped peak.
constexpr const char* as_is = "{}";
constexpr const char* frictionless = R"({"contact": {"friction": 0}})";
constexpr const char* pairs_brute = R"({"simulation": {"pair_search": "brute"}})";
constexpr const char* pairs_list = R"({"simulation": {"pair_search": "list"}})";
constexpr const char* walls_all = R"({"simulation": {"skip_walls": false}})";
constexpr const char* walls_cull = R"({"simulation": {"skip_walls": true}})";
constexpr const char* rotation = R"({"simulation": {"skip_rotation": false}})";
BENCHMARK_CAPTURE(step_bench, single_nograv, "single-nograv", 11.24, 20, as_is, as_is);
BENCHMARK_CAPTURE(step_bench, single_nograv_pairs_list, "single-nograv", 11.24, 20, as_is, pairs_list);
BENCHMARK_CAPTURE(step_bench, single_nograv_walls_cull, "single-nograv", 11.24, 20, as_is, walls_cull);
BENCHMARK_CAPTURE(step_bench, baseline_16, "baseline-16", 11.4, 20, as_is, as_is);
BENCHMARK_CAPTURE(step_bench, baseline_16_pairs_brute, "baseline-16", 11.4, 20, as_is, pairs_brute);
BENCHMARK_CAPTURE(step_bench, baseline_16_walls_cull, "baseline-16", 11.4, 20, as_is, walls_cull);
BENCHMARK_CAPTURE(step_bench, baseline_16_frictionless, "baseline-16", 11.4, 20, frictionless, as_is);
BENCHMARK_CAPTURE(step_bench, baseline_16_frictionless_rotation, "baseline-16", 11.4, 20, frictionless,
                  rotation);
BENCHMARK_CAPTURE(step_bench, baseline_128, "baseline-128", 11.4, 5, as_is, as_is);
BENCHMARK_CAPTURE(step_bench, baseline_128_pairs_brute, "baseline-128", 11.4, 5, as_is, pairs_brute);
BENCHMARK_CAPTURE(step_bench, baseline_128_walls_cull, "baseline-128", 11.4, 5, as_is, walls_cull);
BENCHMARK_CAPTURE(step_bench, fig9_200, "fig9-200", 9.6, 5, as_is, as_is);
BENCHMARK_CAPTURE(step_bench, fig9_200_pairs_brute, "fig9-200", 9.6, 5, as_is, pairs_brute);
BENCHMARK_CAPTURE(step_bench, fig9_200_walls_all, "fig9-200", 9.6, 5, as_is, walls_all);
BENCHMARK_CAPTURE(step_bench, bed_1000, "bed-1000", 9.6, 1, as_is, as_is);
BENCHMARK_CAPTURE(step_bench, bed_1000_walls_all, "bed-1000", 9.6, 1, as_is, walls_all);

}  // namespace
}  // namespace pdamp

BENCHMARK_MAIN();
