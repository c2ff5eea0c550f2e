// Determinism: the same design, seed and thread count give bit-identical results, and the thread
// count does not change them either (run_frequencies returns results in input order, each task
// owning its Model and State). Compared bit for bit, not to a tolerance: any difference is a
// race or a hidden shared state.
#include <gtest/gtest.h>

#include <bit>
#include <cstdint>
#include <cstring>
#include <vector>

#include "exec/hash.h"
#include "sim/run.h"
#include "tests/physics_scene.h"

namespace pdamp {
namespace {

using nlohmann::json;

// Particles with friction in the paper's cavity, driven near fn.
Design scene(int count) {
  json j = json::parse(R"({
    "structure":  { "mass": 0.573, "natural_frequency": 11.4, "damping_ratio": 0.02 },
    "excitation": { "amplitude": 5.0e-4 },
    "container":  { "length": 0.04, "width": 0.064, "height": 0.1 },
    "particles":  { "diameter": 0.006, "density": 7800 },
    "contact":    { "restitution": 0.75, "friction": 0.3,
                    "wall_stiffness": 1.3e5, "particle_stiffness": 1.0e5 },
    "simulation": { "periods": 3, "transient_periods": 1, "seed": 7, "replicates": 2, "batches": 2 }
  })");
  j["particles"]["count"] = count;
  return design_from_json(j, "<determinism scene>");
}

// FNV-1a (exec/hash.h) over the little-endian bytes of every number in the state.
struct Hash {
  std::uint64_t h = kFnvOffset;
  void add(double x) {
    const auto bits = std::bit_cast<std::uint64_t>(x);
    char bytes[8];
    for (int b = 0; b < 8; ++b) bytes[b] = static_cast<char>((bits >> (8 * b)) & 0xff);
    h = fnv1a(std::string_view(bytes, 8), h);
  }
  void add(const Vec3& v) {
    for (int k = 0; k < 3; ++k) add(v[k]);
  }
};

std::uint64_t final_state_hash(const Design& d, double f, std::uint64_t seed, std::int64_t steps) {
  test::Stepper st(compile_model(d, f), seed);
  st.start();
  for (std::int64_t k = 0; k < steps; ++k) st.advance();
  Hash h;
  h.add(st.s.t);
  h.add(st.s.x);
  h.add(st.s.v);
  for (int i = 0; i < st.m.n; ++i) {
    h.add(st.s.p[i]);
    h.add(st.s.vel[i]);
    h.add(st.s.spin[i]);
  }
  h.add(st.s.flows.base_work);
  h.add(st.s.flows.contact_damping);
  h.add(st.s.flows.friction);
  return h.h;
}

// Box2D-style: the hash of the final state after 20000 steps (0.08 s: the lower particles have
// fallen onto the floor and the moving walls) is a function of the design and seed only. The
// pair searches are covered: 4 particles test every pair, 12 a neighbour list built from all
// pairs, 80 one built through the cell grid. No hash is committed: a golden value would change
// with every physics fix and with the compiler's floating-point contraction, which is not what
// this test is about.
TEST(Determinism, FinalStateHashIsReproducible) {
  for (int count : {4, 12, 80}) {
    const Design d = scene(count);
    const std::uint64_t a = final_state_hash(d, 11.4, 7, 20000);
    const std::uint64_t b = final_state_hash(d, 11.4, 7, 20000);
    EXPECT_EQ(a, b) << count << " particles";
    // The hash does see the state: another seed gives another one.
    EXPECT_NE(a, final_state_hash(d, 11.4, 8, 20000)) << count << " particles";
  }
}

void expect_identical(const FrequencyResult& x, const FrequencyResult& y) {
  ASSERT_EQ(x.replicates.size(), y.replicates.size());
  // EXPECT_EQ on doubles is exact equality, which is what we want here.
  EXPECT_EQ(x.sigma_x, y.sigma_x);
  EXPECT_EQ(x.sigma_x_stderr, y.sigma_x_stderr);
  EXPECT_EQ(x.eme, y.eme);
  EXPECT_EQ(x.energy_balance_error, y.energy_balance_error);
  for (size_t r = 0; r < x.replicates.size(); ++r) {
    const RunResult &a = x.replicates[r], &b = y.replicates[r];
    EXPECT_EQ(a.seed, b.seed);
    EXPECT_EQ(a.sigma_x, b.sigma_x);
    EXPECT_EQ(a.batch_sigma, b.batch_sigma);
    EXPECT_EQ(a.eme, b.eme);
    EXPECT_EQ(a.impacts.total(), b.impacts.total());
    EXPECT_EQ(a.impacts.j_useful, b.impacts.j_useful);
    EXPECT_EQ(a.energy.base_work, b.energy.base_work);
    EXPECT_EQ(a.energy.friction, b.energy.friction);
    EXPECT_EQ(a.energy.stored_change, b.energy.stored_change);
    EXPECT_EQ(a.max_overlap, b.max_overlap);
  }
}

// Two frequencies x two replicates = four tasks: on 1 thread, on 2 threads, and on 2 threads
// again. All three must agree bit for bit.
TEST(DeterminismThreads, RunFrequenciesIsIndependentOfTheThreadCount) {
  const Design d = scene(12);
  const std::vector<double> freqs = {10.5, 12.0};
  ParallelOptions one, two;
  one.threads = 1;
  two.threads = 2;
  const auto a = run_frequencies(d, freqs, one);
  const auto b = run_frequencies(d, freqs, two);
  const auto c = run_frequencies(d, freqs, two);
  ASSERT_EQ(a.size(), freqs.size());
  for (size_t i = 0; i < freqs.size(); ++i) {
    ASSERT_GT(a[i].sigma_x, 0);
    ASSERT_GT(a[i].impacts.total(), 0) << "the scene must have impacts to be a test of anything";
    expect_identical(a[i], b[i]);
    expect_identical(b[i], c[i]);
  }
  // The replicates are different starts, not copies.
  EXPECT_NE(a[0].replicates[0].sigma_x, a[0].replicates[1].sigma_x);
}

}  // namespace
}  // namespace pdamp
