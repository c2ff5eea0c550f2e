// The soak (bench/soak.h): its generator draws only designs the reader accepts, the same ones
// for the same seed, within the run budget; a small soak of 40 designs is sound under the
// stress watcher; `pdamp bench --soak` and `--memory` answer through the CLI.
#include "bench/soak.h"

#include <fmt/format.h>
#include <gtest/gtest.h>

#include <chrono>
#include <set>
#include <string>
#include <vector>

#include "exec/limits.h"
#include "sim/design.h"
#include "sim/model.h"
#include "tests/cli_run.h"

namespace pdamp {
namespace {

using nlohmann::json;

// The reader is the judge: every drawn design loads as a design file does (design_from_json),
// compiles at its frequency, is not refused as meaningless, and costs at most the budget.
TEST(Soak, DrawsOnlyDesignsTheReaderAccepts) {
  std::set<std::string> shapes, integrators, starts;
  int coarse = 0;
  for (const stress::Case& c : soak::designs(1, 300)) {
    SCOPED_TRACE(c.name + ": " + c.design.dump());
    Design d;
    ASSERT_NO_THROW(d = load_design_json(c.design, c.name));
    EXPECT_NO_THROW(compile_model(d, c.frequency));
    EXPECT_NO_THROW(check_meaningful(d, {c.frequency}));
    EXPECT_GE(c.frequency, d.excitation.band_lo);
    EXPECT_LE(c.frequency, d.excitation.band_hi);
    EXPECT_LE(estimate_run(d, {c.frequency}, 1).particle_steps, 1.001 * soak::kParticleSteps);
    EXPECT_EQ(c.overlap, soak::kOverlap);
    EXPECT_EQ(c.ledger, soak::kLedger);
    shapes.insert(c.design["container"]["shape"].get<std::string>());
    integrators.insert(c.design["simulation"]["integrator"].get<std::string>());
    starts.insert(c.design["simulation"]["start"].get<std::string>());
    coarse += d.simulation.rest_steps > 1;
  }
  // Every choice the generator makes is drawn somewhere in 300.
  EXPECT_EQ(shapes.size(), 2u);
  EXPECT_EQ(integrators.size(), 2u);
  EXPECT_EQ(starts.size(), 2u);
  EXPECT_GT(coarse, 0);
}

// Design i of a seed is the same whatever the count (a longer soak begins with the shorter one),
// and another seed draws other designs.
TEST(Soak, IsReproducibleBySeed) {
  const std::vector<stress::Case> a = soak::designs(7, 20), b = soak::designs(7, 40),
                                  c = soak::designs(8, 20);
  for (size_t i = 0; i < a.size(); ++i) {
    EXPECT_EQ(a[i].design, b[i].design) << i;
    EXPECT_EQ(a[i].frequency, b[i].frequency) << i;
    EXPECT_EQ(a[i].design, soak::draw(7, static_cast<int>(i)).design) << i;
    EXPECT_NE(a[i].design["structure"], c[i].design["structure"]) << i;
  }
}

// A small soak: 40 designs, every one sound (the stress watcher: finite, contained, ledger closed).
TEST(Soak, FortyDesignsAreSound) {
  const std::vector<stress::Case> cases = soak::designs(1, 40);
  const auto t0 = std::chrono::steady_clock::now();
  const std::vector<stress::Outcome> out = stress::run_all(cases, 2, nullptr);
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  ASSERT_EQ(out.size(), cases.size());
  for (size_t i = 0; i < cases.size(); ++i) {
    EXPECT_TRUE(out[i].sound(cases[i])) << cases[i].name << ": " << out[i].fault(cases[i]) << "\n"
                                        << cases[i].design.dump();
    EXPECT_GT(out[i].checks, 0) << cases[i].name;
  }
  const soak::Summary s = soak::summarise(cases, out, seconds);
  EXPECT_EQ(s.designs, 40);
  EXPECT_EQ(s.failures, 0);
  EXPECT_LT(s.worst_overlap, soak::kOverlap);
  EXPECT_LT(s.worst_ledger, soak::kLedger);
  std::printf(
      "[ soak     ] 40 designs in %.1f s: worst ledger %.2e, worst overlap %.3g r, %.3g particle-steps\n",
      seconds, s.worst_ledger, s.worst_overlap, s.particle_steps);
}

// The CLI: --soak N [--seed S] prints the summary (and JSON); --seed alone and --soak with the
// grid's options are refused; --memory reports both cases beside their estimates.
TEST(SoakCli, ReportsTheSummaryAndRefusesWhatDoesNotBelong) {
  const auto r = testing::run_cli("bench --soak 4 --seed 3 --threads 2 --json");
  ASSERT_EQ(r.code, 0) << r.err;
  const json j = json::parse(r.out);
  EXPECT_EQ(j.at("designs"), 4);
  EXPECT_EQ(j.at("failures"), 0);
  EXPECT_EQ(j.at("seed"), 3);
  EXPECT_TRUE(j.at("failed").empty());
  const auto text = testing::run_cli("bench --soak 2 --threads 2");
  ASSERT_EQ(text.code, 0) << text.err;
  EXPECT_NE(text.out.find("worst ledger error"), std::string::npos) << text.out;
  EXPECT_NE(text.out.find("2 of 2 designs sound"), std::string::npos) << text.out;
  const auto seed_alone = testing::run_cli("bench --seed 3 --stress");
  EXPECT_EQ(seed_alone.code, 2);
  EXPECT_NE(seed_alone.err.find("--seed"), std::string::npos) << seed_alone.err;
  const auto mixed = testing::run_cli("bench --soak 2 --scene baseline-16");
  EXPECT_EQ(mixed.code, 2);
  EXPECT_NE(mixed.err.find("--soak"), std::string::npos) << mixed.err;
}

TEST(MemoryCli, MeasuresBothCasesBesideTheirEstimates) {
  const auto r = testing::run_cli("bench --memory --json");
  ASSERT_EQ(r.code, 0) << r.err;
  const json j = json::parse(r.out);
  const double floor = j.at("floor_bytes").get<double>();
  EXPECT_GT(floor, 0);
  ASSERT_EQ(j.at("cases").size(), 2u);
  for (const json& c : j["cases"]) {
    SCOPED_TRACE(c.dump());
    EXPECT_EQ(c.at("error"), "");
    EXPECT_GT(c.at("estimate_bytes").get<double>(), 0);
    // The run holds more than the bare binary, and the estimate is within a small factor of
    // what it adds (docs/benchmarks.md, "Memory"). Under AddressSanitizer every allocation has
    // red zones and a quarantine, so the factor is the sanitizer's, not the simulator's.
    const double added = c.at("peak_bytes").get<double>() - floor;
    EXPECT_GT(added, 0);
#ifndef __SANITIZE_ADDRESS__
    EXPECT_LT(added, 4 * c.at("estimate_bytes").get<double>());
#endif
  }
}

}  // namespace
}  // namespace pdamp
