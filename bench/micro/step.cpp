// One leapfrog step of a settled bench scene, with impact tracking on (as in the measurement
// window). Each scene is first run from rest for `settle` periods at its resonance, so the
// contacts are those of a working damper, not of particles still falling. Items per second are
// particle-steps per second.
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

std::unique_ptr<Scene> settled(const std::string& name, double frequency, double periods, double friction) {
  std::ifstream in(std::string(PDAMP_SCENE_DIR) + "/" + name + ".json");
  nlohmann::json j = nlohmann::json::parse(in);
  if (friction >= 0) j["contact"]["friction"] = friction;
  const Design d = design_from_json(j, name);
  auto sc = std::make_unique<Scene>();
  sc->m = compile_model(d, frequency);
  sc->s = initial_state(sc->m, 1);
  State& s = sc->s;
  const Model& m = sc->m;
  s.force.assign(m.n, Vec3::Zero());
  s.torque.assign(m.n, Vec3::Zero());
  s.wall.assign(m.n * wall_slots(m), WallEpisode{});
  s.wall_active.assign(m.n, 0);
  prepare(m, s, sc->scratch);
  sc->track.wall = s.wall.data();
  sc->track.state = &s;
  sc->track.tally = &sc->tally;
  sc->track.dt = m.dt;
  sc->track.in_window = true;
  leapfrog_begin(m, s);
  const auto steps = static_cast<std::int64_t>(periods * m.steps_per_period);
  for (std::int64_t k = 0; k < steps; ++k) leapfrog_step(m, s, sc->scratch, &sc->track, sc->last, k == 0);
  return sc;
}

void step_bench(benchmark::State& st, const char* name, double frequency, double periods, double friction) {
  auto sc = settled(name, frequency, periods, friction);
  for (auto _ : st) {
    leapfrog_step(sc->m, sc->s, sc->scratch, &sc->track, sc->last, false);
    benchmark::DoNotOptimize(sc->s.x);
  }
  st.SetItemsProcessed(st.iterations() * sc->m.n);
  st.counters["particles"] = sc->m.n;
}

// Resonances from the bench references (baseline-16: 11.4 Hz) or near the damped peak.
BENCHMARK_CAPTURE(step_bench, single_nograv, "single-nograv", 11.24, 20, -1);
BENCHMARK_CAPTURE(step_bench, baseline_16, "baseline-16", 11.4, 20, -1);
BENCHMARK_CAPTURE(step_bench, baseline_16_frictionless, "baseline-16", 11.4, 20, 0);
BENCHMARK_CAPTURE(step_bench, baseline_128, "baseline-128", 11.4, 5, -1);
BENCHMARK_CAPTURE(step_bench, fig9_200, "fig9-200", 9.6, 5, -1);
BENCHMARK_CAPTURE(step_bench, bed_1000, "bed-1000", 9.6, 1, -1);

}  // namespace
}  // namespace pdamp

BENCHMARK_MAIN();
