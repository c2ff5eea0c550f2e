// An optimum a designer can trust: R of a settled response (the bare structure reads 1), the
// best design evaluated kept, proposals that cannot be built treated as constraints, an optimum
// on a bound flagged.
#include <fmt/format.h>
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "optimize/dense_scan.h"
#include "optimize/optimizer.h"
#include "optimize/search_spec.h"
#include "sim/design.h"
#include "sim/response.h"
#include "sim/run.h"
#include "tests/cli_run.h"

namespace pdamp {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

// R of the bare structure (no particles) at its band peak: sigma_x / sigma_x0 there. A response
// read before the start-up transient has died reads low (0.71 on the quick start's 60-period
// search window from rest).
double bare_ratio(Design d) {
  d.particles.count = 0;
  const BandPeak peak =
      sigma_x0_band_max(d.excitation.band_lo, d.excitation.band_hi, d.structure.natural_frequency,
                        d.structure.damping_ratio, d.excitation.amplitude);
  const std::vector<FrequencyResult> r = run_frequencies(d, {peak.frequency});
  EXPECT_EQ(r[0].unsettled, 0) << d.name;
  return r[0].sigma_x / peak.sigma;
}

std::vector<fs::path> shipped_designs() {
  std::vector<fs::path> out;
  for (const auto& e : fs::directory_iterator(fs::path(PDAMP_SOURCE_DIR) / "designs"))
    if (e.path().extension() == ".json") out.push_back(e.path());
  return out;
}

// Every shipped design, under its own settings and under its search's, reads R = 1 within 1 %
// for the bare structure.
TEST(Settled, TheBareStructureReadsOneUnderEveryShippedDesignsSettings) {
  int seen = 0;
  for (const fs::path& p : shipped_designs()) {
    const Design d = load_design(p.string());
    Design own = d;
    own.simulation.replicates = 1;
    EXPECT_NEAR(bare_ratio(own), 1.0, 0.01) << p.filename() << " (its own settings)";
    Design searched = opt::search_design(d, opt::read_search_spec(d));
    searched.simulation.replicates = 1;
    EXPECT_NEAR(bare_ratio(searched), 1.0, 0.01) << p.filename() << " (its search settings)";
    ++seen;
  }
  EXPECT_GE(seen, 5);
}

// From rest (the paper's start), the window moves until its batch means stop trending: the
// quick start's 60-period window, 40 of them transient, reads 0.71 fixed and within 1 % of 1
// settled, and says how far the window moved.
TEST(Settled, FromRestTheWindowMovesUntilTheResponseHasSettled) {
  Design d = load_design((fs::path(PDAMP_SOURCE_DIR) / "designs" / "quickstart.json").string());
  d.simulation.start = Start::rest;
  d.simulation.periods = 60;
  d.simulation.transient_periods = 40;
  d.simulation.replicates = 1;
  d.simulation.settle_periods = 0;  // the paper's fixed window
  d.particles.count = 0;
  const BandPeak peak =
      sigma_x0_band_max(d.excitation.band_lo, d.excitation.band_hi, d.structure.natural_frequency,
                        d.structure.damping_ratio, d.excitation.amplitude);
  const FrequencyResult fixed = run_frequencies(d, {peak.frequency})[0];
  EXPECT_LT(fixed.sigma_x / peak.sigma, 0.9);
  EXPECT_EQ(fixed.replicates[0].settle_periods, 0.0);
  EXPECT_NEAR(fixed.replicates[0].window_periods, 20.0, 1e-9);

  d.simulation.settle_periods = -1;  // ln(1000) / (2 pi zeta) = 275 periods at zeta = 0.004
  const FrequencyResult settled = run_frequencies(d, {peak.frequency})[0];
  EXPECT_NEAR(settled.sigma_x / peak.sigma, 1.0, 0.01);
  EXPECT_GT(settled.replicates[0].settle_periods, 50.0);
  EXPECT_EQ(settled.unsettled, 0);

  // A budget too small to settle in is said, not hidden.
  d.simulation.settle_periods = 10;
  const FrequencyResult cut = run_frequencies(d, {peak.frequency})[0];
  EXPECT_EQ(cut.unsettled, 1);
  EXPECT_FALSE(cut.replicates[0].settled);
}

opt::Evaluation eval_at(double length, double ratio, double se) {
  opt::Evaluation e;
  e.point = {length, 4, 0.007, 7800, 1e-4};
  e.ratio = ratio;
  e.ratio_stderr = se;
  return e;
}

// The rule that keeps the best design evaluated: an evaluation lower than the optimum by more
// than twice the combined standard error challenges it; one within the noise does not.
TEST(BestKept, AnEvaluationLowerByMoreThanTheNoiseChallengesTheOptimum) {
  const opt::Evaluation cur = eval_at(0.020, 0.70, 0.002);
  const opt::Evaluation within = eval_at(0.021, 0.697, 0.002);  // 3e-3 below, 2 x 2.8e-3 noise
  const opt::Evaluation beyond = eval_at(0.025, 0.66, 0.003);   // 7 standard errors below
  const opt::Evaluation other = eval_at(0.030, 0.65, 0.003);    // lower still, not eligible
  const std::vector<const opt::Evaluation*> all = {&cur, &within, &beyond, &other};
  auto eligible = [](const opt::Evaluation& e) { return e.point.length < 0.029; };
  EXPECT_EQ(opt::lower_than(all, cur, 1.0, eligible), &beyond);
  EXPECT_EQ(opt::lower_than({&cur, &within}, cur, 1.0, eligible), nullptr);
}

// Confirmed designs are ranked by R plus its standard error: the quick start's two confirmed
// candidates at the default step, N = 2 (seeds apart: 0.3665 +- 0.0733 over 4 seeds) and N = 4
// (0.3845 +- 0.0053), choose N = 4, whose every seed reads about its mean; with equal spreads
// the lower mean wins.
TEST(BestKept, ADesignWhoseSeedsDisagreeLosesToOneThatReadsAlikeFromEveryStart) {
  EXPECT_LT(opt::ranking(0.3845, 0.0053), opt::ranking(0.3665, 0.0733));
  EXPECT_LT(opt::ranking(0.3665, 0.0053), opt::ranking(0.3845, 0.0053));
}

// A short optimisation of the quick start, with `extra` --set arguments: a fixed window (these
// tests are of the search's bookkeeping, not of settling) and few evaluations.
testing::CliResult optimize_quickstart(const std::string& extra) {
  return testing::run_cli(
      fmt::format("optimize {}/designs/quickstart.json --json --threads 2 --set simulation.settle_periods=0 "
                  "--set search.simulation.periods=30 "
                  "--set search.simulation.transient_periods=20 --set search.simulation.replicates=1 "
                  "--set search.confirm_replicates=1 --set search.robustness.max_evals=2 "
                  "--set search.robustness.amplitude=false --set search.report.curve_points=0 {}",
                  PDAMP_SOURCE_DIR, extra));
}

// An optimum on search.length's upper bound is flagged with the bound to widen.
TEST(BoundFlag, AnOptimumOnTheLengthBoundSaysWhichBound) {
  const testing::CliResult r = optimize_quickstart(
      "--set 'search.length=[0.010,0.0105]' --set 'search.counts=[4]' --set search.max_evals=3");
  ASSERT_EQ(r.code, 0) << r.err;
  const json j = json::parse(r.out);
  const json& b = j.at("best");
  ASSERT_TRUE(b.at("on_bound").is_array());
  ASSERT_FALSE(b.at("on_bound").empty()) << b.dump();
  const std::string all = b.at("on_bound").dump();
  EXPECT_NE(all.find("search.length"), std::string::npos) << all;
}

// Proposals whose balls cannot be placed are constraints, not errors: 8 balls of 7.3 mm on the
// quick start's mass ratio in a 30 x 30 mm cross-section need a cavity longer than 8 mm. The
// bound is raised to what holds them, the search completes, its optimum is feasible.
TEST(Infeasible, ASearchWhoseProposalsDoNotFitCompletesWithAFeasibleOptimum) {
  const testing::CliResult r = optimize_quickstart(
      "--set container.width=0.009 --set container.height=0.009 --set 'search.length=[0.008,0.060]' "
      "--set 'search.counts=[8]' --set search.max_evals=3");
  ASSERT_EQ(r.code, 0) << r.err;
  const json j = json::parse(r.out);
  EXPECT_TRUE(j.at("best").at("feasible").get<bool>());
  const std::string notes = j.at("notes").dump();
  EXPECT_NE(notes.find("lower bound on dx is raised"), std::string::npos) << notes;
}

// The dense scans kept with the bench's references (bench/reference/scan-*.json, each with the
// command that made it): R over the container length at every candidate count, from a refined
// frequency grid with several seeds on the design's own settled windows.
opt::DenseScanResult stored_scan(const std::string& name) {
  std::ifstream in(fs::path(PDAMP_SOURCE_DIR) / "bench" / "reference" / ("scan-" + name + ".json"));
  EXPECT_TRUE(in) << name;
  return opt::scan_from_json(json::parse(in));
}

TEST(DenseScan, ReadsBetweenItsLengthsLinearlyAndNowhereElse) {
  opt::DenseScanResult s;
  for (double L : {0.01, 0.02, 0.03}) {
    opt::DenseScanPoint p;
    p.count = 4;
    p.length = L;
    p.ratio = 10 * L;
    s.points.push_back(p);
  }
  EXPECT_NEAR(opt::scan_at(s, 4, 0.025)->ratio, 0.25, 1e-12);
  EXPECT_NEAR(opt::scan_at(s, 4, 0.01)->ratio, 0.1, 1e-12);
  EXPECT_FALSE(opt::scan_at(s, 4, 0.031).has_value());
  EXPECT_FALSE(opt::scan_at(s, 2, 0.02).has_value());
  const opt::DenseScanResult back = opt::scan_from_json(opt::to_json(s));
  ASSERT_EQ(back.points.size(), 3u);
  EXPECT_EQ(back.points[1].ratio, s.points[1].ratio);
}

// The optimum of `pdamp optimize` with the design's default search settings, against the
// design's dense scan: it lands where the scan's R is within 3 % of the scan's smallest (over
// every count), and the R it reports from fresh seeds agrees with the scan's there within 3 %
// plus two combined standard errors. Both comparisons allow the scan's own noise (two combined
// standard errors of the two scan readings): a scan of a few seeds is no truer than that. The
// quick start is lightly damped (zeta = 0.004), the floor near 0.02; the floor's search runs on
// shorter windows than its scan (search.simulation), which the reported R is read from.
void expect_optimum_on_scan(const std::string& name) {
  const opt::DenseScanResult scan = stored_scan(name);
  ASSERT_GT(scan.best.count, 0);
  const testing::CliResult r =
      testing::run_cli(fmt::format("optimize {}/designs/{}.json --json", PDAMP_SOURCE_DIR, name));
  ASSERT_EQ(r.code, 0) << r.err;
  const json b = json::parse(r.out).at("best");
  const int n = b.at("count").get<int>();
  const double length = b.at("length_x").get<double>();
  const std::optional<opt::DenseScanPoint> there = opt::scan_at(scan, n, length);
  ASSERT_TRUE(there.has_value()) << "N = " << n << ", dx = " << length << " is outside the scan";
  const double scan_noise = 2 * std::hypot(there->ratio_stderr, scan.best.ratio_stderr);
  EXPECT_LE(there->ratio, 1.03 * scan.best.ratio + scan_noise)
      << name << ": the optimum N = " << n << ", dx = " << 1e3 * length << " mm reads R = " << there->ratio
      << " on the scan, whose smallest is " << scan.best.ratio << " at N = " << scan.best.count
      << ", dx = " << 1e3 * scan.best.length << " mm";
  const double fresh = b.at("fresh_ratio").get<double>(), fresh_se = b.at("fresh_ratio_stderr").get<double>();
  EXPECT_LE(std::abs(fresh - there->ratio),
            0.03 * there->ratio + 2 * std::hypot(fresh_se, there->ratio_stderr))
      << name << ": reported R = " << fresh << " +- " << fresh_se << ", the scan's there " << there->ratio;
}

TEST(DenseScanSlow, TheQuickStartsOptimumIsWithinThreePercentOfItsScansMinimum) {
  expect_optimum_on_scan("quickstart");
}

TEST(DenseScanSlow, TheFloorsOptimumIsWithinThreePercentOfItsScansMinimum) {
  expect_optimum_on_scan("floor-5hz");
}

}  // namespace
}  // namespace pdamp
