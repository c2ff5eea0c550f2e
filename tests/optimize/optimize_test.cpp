// The design optimiser: search settings, the NLopt wrapper on noisy analytic stand-ins, the
// objective's peak search and cache, COBYLA and Sbplx against a dense scan on a deterministic
// single-particle design, constraints, reproducibility, reports and the CLI's JSON.
#include <fmt/format.h>
#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <numbers>
#include <random>
#include <sstream>
#include <thread>

#include "optimize/objective.h"
#include "optimize/optimizer.h"
#include "optimize/peak_model.h"
#include "optimize/search.h"
#include "optimize/search_spec.h"
#include "optimize/trade.h"
#include "report/report.h"
#include "sim/design.h"
#include "sim/response.h"
#include "sim/run.h"
#include "tests/cli_run.h"

namespace pdamp::opt {
namespace {

using nlohmann::json;
namespace fs = std::filesystem;

// One steel ball, no gravity, no friction: the response for a given seed is deterministic, and
// it is cheap (one particle, no pair search, no tangential pass). zeta = 0.05 and e = 0.5 give
// R(clearance) that falls smoothly to a minimum near dx = 42.5 mm, where the periodic
// two-impacts-per-cycle motion ends, and rises, noisily, beyond it.
const char* kSingle = R"({
  "name": "single-particle",
  "structure":  { "mass": 0.573, "natural_frequency": 11.4, "damping_ratio": 0.05 },
  "excitation": { "amplitude": 7.5e-4 },
  "container":  { "length": 0.040, "width": 0.025, "height": 0.025 },
  "particles":  { "count": 1, "diameter": 0.019, "density": 7800 },
  "contact":    { "restitution": 0.5, "friction": 0, "wall_stiffness": 1.3e5, "particle_stiffness": 1.0e5 },
  "gravity": 0,
  "simulation": { "periods": 60, "transient_periods": 30, "seed": 1, "replicates": 1 },
  "search": { "length": [0.030, 0.052], "max_evals": 16, "stall": 0, "confirm_replicates": 0,
              "robustness": { "max_evals": 4, "amplitude": false }, "report": { "curve_points": 0 } }
})";

Design single(const std::vector<std::pair<std::string, json>>& set = {}) {
  json j = json::parse(kSingle);
  std::vector<Override> ov;
  for (const auto& [path, value] : set) ov.push_back({path, value});
  apply_overrides(j, ov, "single.json");
  return design_from_json(j, "single.json");
}

std::string error_of(const Design& d) {
  try {
    read_search_spec(d);
  } catch (const DesignError& e) {
    return e.what();
  }
  return "";
}

// ---------------------------------------------------------------------------------------------
// Search settings

TEST(SearchSpec, DefaultsWithoutASearchSection) {
  json j = json::parse(kSingle);
  j.erase("search");
  const Design d = design_from_json(j, "single.json");
  const SearchSpec s = read_search_spec(d);
  EXPECT_EQ(s.counts, std::vector<int>{1});
  EXPECT_NEAR(s.mass_ratio, mass_ratio(d), 1e-12);
  EXPECT_EQ(s.algorithm, Algorithm::cobyla);
  EXPECT_LT(s.length.lo, s.length.hi);
  EXPECT_GT(s.length.lo, d.particles.diameter);
}

TEST(SearchSpec, ReadsTheBaselineSection) {
  const Design d = load_design(std::string(PDAMP_SOURCE_DIR) + "/designs/parametric-baseline.json");
  const SearchSpec s = read_search_spec(d);
  EXPECT_NEAR(s.mass_ratio, 0.027, 1e-12);
  EXPECT_EQ(s.counts, (std::vector<int>{1, 2, 4, 8, 16, 32, 64, 128}));      // the paper's Figure 11's counts
  EXPECT_NEAR(diameter_for(d, s.mass_ratio, 16, 7800), 0.0061863582, 1e-8);  // the design's own d
}

// Without a count range the search takes the powers of two below the design's count, and that count.
TEST(SearchSpec, WithoutACountRangeTheCountsArePowersOfTwoUpToTheDesigns) {
  json j = json::parse(testing::slurp_file(std::string(PDAMP_SOURCE_DIR) + "/designs/quickstart.json"));
  j["search"].erase("counts");
  j["particles"]["count"] = 12;
  EXPECT_EQ(read_search_spec(design_from_json(j, "q.json")).counts, (std::vector<int>{1, 2, 4, 8, 12}));
  j["particles"]["count"] = 1;
  EXPECT_EQ(read_search_spec(design_from_json(j, "q.json")).counts, (std::vector<int>{1}));
}

TEST(SearchSpec, UnknownKeyNamesFilePathAndValue) {
  const std::string e = error_of(single({{"search.bogus", 3}}));
  EXPECT_NE(e.find("single.json: search.bogus: unknown key (got 3)"), std::string::npos) << e;
  const std::string e2 = error_of(single({{"search.peak.stepp", 0.1}}));
  EXPECT_NE(e2.find("search.peak.stepp: unknown key"), std::string::npos) << e2;
  const std::string e3 = error_of(single({{"search.peak.warm_transient", -1}}));
  EXPECT_NE(e3.find("search.peak.warm_transient: must be in [0, 1000000] (got -1)"), std::string::npos) << e3;
  const std::string e4 = error_of(single({{"search.peak.screen_steps_per_contact", 2}}));
  EXPECT_NE(e4.find("search.peak.screen_steps_per_contact: must be 0 or at least pi"), std::string::npos)
      << e4;
}

TEST(SearchSpec, EmptyBoundsAreRejected) {
  std::string e = error_of(single({{"search.length", json::array({0.05, 0.03})}}));
  EXPECT_NE(e.find("search.length: empty bounds"), std::string::npos) << e;
  e = error_of(single({{"search.count", json::array({5, 2})}}));
  EXPECT_NE(e.find("search.count: empty bounds"), std::string::npos) << e;
  e = error_of(single({{"search.length", json::array({-0.01, 0.03})}}));
  EXPECT_NE(e.find("search.length: bounds must be positive"), std::string::npos) << e;
  e = error_of(single({{"search.counts", json::array()}}));
  EXPECT_NE(e.find("search.counts"), std::string::npos) << e;
}

TEST(SearchSpec, MassRatioThatCannotFit) {
  // mu = 5: one steel ball of 2.9 kg is 89 mm across, wider than the 25 mm container.
  std::string e = error_of(single({{"search.mass_ratio", 5.0}}));
  EXPECT_NE(e.find("single.json: search.mass_ratio: the particle mass cannot fit"), std::string::npos) << e;
  EXPECT_NE(e.find("(got 5"), std::string::npos) << e;
  // Free material whose density range cannot give the mass in the diameter range.
  e = error_of(single({{"search.material", "free"},
                       {"search.diameter", json::array({0.010, 0.012})},
                       {"search.density", json::array({1000, 2000})}}));
  EXPECT_NE(e.find("search.mass_ratio: the particle mass cannot fit"), std::string::npos) << e;
  // Filling limit that no container in the bounds can meet.
  e = error_of(single({{"search.filling_max", 0.01}}));
  EXPECT_NE(e.find("above filling_max"), std::string::npos) << e;
}

TEST(SearchSpec, UnknownAlgorithmAndOtherBadValues) {
  std::string e = error_of(single({{"search.algorithm", "bfgs"}}));
  EXPECT_NE(e.find("search.algorithm: unknown algorithm"), std::string::npos) << e;
  EXPECT_NE(e.find("\"bfgs\""), std::string::npos) << e;
  EXPECT_THROW(parse_algorithm("nelder", "--algorithm"), DesignError);
  e = error_of(single({{"search.material", "wood"}}));
  EXPECT_NE(e.find("search.material"), std::string::npos) << e;
  e = error_of(single({{"search.diameter", json::array({0.01, 0.02})}}));
  EXPECT_NE(e.find("only with material \"free\""), std::string::npos) << e;
  e = error_of(single({{"search.max_evals", 0}}));
  EXPECT_NE(e.find("search.max_evals"), std::string::npos) << e;
  e = error_of(single({{"search.simulation.transient_periods", 80}}));
  EXPECT_NE(e.find("search.simulation.transient_periods"), std::string::npos) << e;
  e = error_of(single({{"search.count", json::array({1.5, 3})}}));
  EXPECT_NE(e.find("search.count: must be [lo, hi], integers"), std::string::npos) << e;
  e = error_of(single({{"search.count", json::array({1, 2})}, {"search.counts", json::array({1, 2})}}));
  EXPECT_NE(e.find("not both"), std::string::npos) << e;
}

TEST(SearchSpec, ErrorsAreOneLine) {
  for (const std::string& e :
       {error_of(single({{"search.algorithm", "x"}})), error_of(single({{"search.mass_ratio", 9.0}})),
        error_of(single({{"search.length", json::array({0.05, 0.03})}}))}) {
    EXPECT_FALSE(e.empty());
    EXPECT_EQ(e.find('\n'), std::string::npos) << e;
  }
}

// ---------------------------------------------------------------------------------------------
// The NLopt wrapper on analytic stand-ins with noise

// f(x) = sum (x_i - c_i)^2 + 0.05 + N(0, sd): a noisy bowl; the reported standard error is sd.
struct NoisyBowl {
  std::vector<double> centre;
  double sd;
  std::mt19937_64 rng{12345};
  int calls = 0;
  Sample operator()(const std::vector<double>& x) {
    ++calls;
    double v = 0.05;
    for (size_t i = 0; i < x.size(); ++i) v += (x[i] - centre[i]) * (x[i] - centre[i]);
    std::normal_distribution<double> n(0, sd);
    return {v + n(rng), sd, true};
  }
};

class Algorithms : public ::testing::TestWithParam<Algorithm> {};

TEST_P(Algorithms, FindsTheMinimumOfANoisyBowl) {
  auto bowl = std::make_shared<NoisyBowl>(NoisyBowl{{0.3}, 0.002});
  Problem p;
  p.lower = {0};
  p.upper = {1};
  p.start = {0.8};
  p.xtol = {0.01};
  p.f = [bowl](const std::vector<double>& x) { return (*bowl)(x); };
  Limits lim;
  lim.max_evals = 40;
  const Outcome o = minimize(p, GetParam(), lim);
  ASSERT_TRUE(o.found);
  // Noise sd 0.002 on a bowl of curvature 1: x is known to about sqrt(0.002) = 0.045.
  EXPECT_NEAR(o.x[0], 0.3, 0.07);
  EXPECT_LE(o.evaluations, 40);
  // Our own best-so-far: the answer is the lowest value evaluated, not the last one.
  double lowest = 1e9;
  for (const Step& s : o.history) lowest = std::min(lowest, s.f.value);
  EXPECT_EQ(o.f.value, lowest);
}

TEST_P(Algorithms, HonoursACoupledConstraint) {
  // min x^2 + y^2 + noise subject to x + y >= 1: the optimum is (0.5, 0.5), on the constraint.
  auto bowl = std::make_shared<NoisyBowl>(NoisyBowl{{0, 0}, 0.001});
  Problem p;
  p.lower = {0, 0};
  p.upper = {1, 1};
  p.start = {0.9, 0.9};
  p.xtol = {0.005, 0.005};
  p.f = [bowl](const std::vector<double>& x) { return (*bowl)(x); };
  p.constraints.push_back([](const std::vector<double>& x) { return 1 - x[0] - x[1]; });
  Limits lim;
  lim.max_evals = 120;
  const Outcome o = minimize(p, GetParam(), lim);
  ASSERT_TRUE(o.found);
  EXPECT_LE(1 - o.x[0] - o.x[1], 0.0) << "the reported optimum violates the constraint";
  if (GetParam() != Algorithm::grid) {
    EXPECT_NEAR(o.x[0] + o.x[1], 1.0, 0.1);
    EXPECT_NEAR(o.x[0], 0.5, 0.2);
  }
  // The function was never called at an infeasible point.
  for (const Step& s : o.history) EXPECT_LE(1 - s.x[0] - s.x[1], 0.0);
}

TEST_P(Algorithms, StopsAtMaxEvalsAndCachedSamplesAreFree) {
  int fresh = 0;
  Problem p;
  p.lower = {0};
  p.upper = {1};
  p.start = {0.5};
  p.xtol = {1e-9};
  // A rugged function that never lets NLopt converge; every second call "comes from a cache".
  p.f = [&fresh](const std::vector<double>& x) {
    const bool f = (fresh++ % 2) == 0;
    return Sample{std::sin(40 * x[0]) + x[0], 0, f};
  };
  Limits lim;
  lim.max_evals = 7;
  const Outcome o = minimize(p, GetParam(), lim);
  EXPECT_LE(o.evaluations, 7);
  if (GetParam() != Algorithm::grid) {
    EXPECT_GT(o.calls, o.evaluations);
  }
}

INSTANTIATE_TEST_SUITE_P(All, Algorithms,
                         ::testing::Values(Algorithm::cobyla, Algorithm::sbplx, Algorithm::grid),
                         [](const auto& info) { return std::string(algorithm_name(info.param)); });

TEST(Minimize, OwnWallClockLimit) {
  Problem p;
  p.lower = {0};
  p.upper = {1};
  p.start = {0.5};
  p.xtol = {1e-12};
  p.f = [](const std::vector<double>& x) {
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
    return Sample{std::sin(30 * x[0]), 0, true};
  };
  Limits lim;
  lim.max_evals = 1000;
  lim.deadline = std::chrono::steady_clock::now() + std::chrono::milliseconds(100);
  const auto t0 = std::chrono::steady_clock::now();
  const Outcome o = minimize(p, Algorithm::cobyla, lim);
  EXPECT_LT(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(), 1.0);
  EXPECT_LE(o.evaluations, 7);
  EXPECT_EQ(o.stop_reason, "time limit reached");
}

TEST(Minimize, StallsOnNoiseInsteadOfChasingIt) {
  // A flat function with noise: no improvement is real, so the search stops after `stall`.
  auto flat = std::make_shared<NoisyBowl>(NoisyBowl{{0.5}, 0.01});
  Problem p;
  p.lower = {0.45};
  p.upper = {0.55};
  p.start = {0.46};
  p.xtol = {1e-9};
  p.f = [flat](const std::vector<double>& x) { return (*flat)(x); };
  Limits lim;
  lim.max_evals = 200;
  lim.stall = 6;
  lim.noise_factor = 1;
  const Outcome o = minimize(p, Algorithm::sbplx, lim);
  EXPECT_LT(o.evaluations, 60);
  EXPECT_NE(o.stop_reason.find("no improvement beyond"), std::string::npos) << o.stop_reason;
}

TEST(Minimize, ObjectiveErrorsCrossNLoptIntact) {
  Problem p;
  p.lower = {0};
  p.upper = {1};
  p.start = {0.5};
  int n = 0;
  p.f = [&n](const std::vector<double>& x) {
    if (++n == 3) throw SimulationError("particle lost");
    return Sample{x[0], 0, true};
  };
  Limits lim;
  for (Algorithm a : {Algorithm::cobyla, Algorithm::sbplx}) {
    n = 0;
    try {
      minimize(p, a, lim);
      FAIL() << "no exception";
    } catch (const SimulationError& e) {
      EXPECT_STREQ(e.what(), "particle lost");
    }
  }
}

TEST(Minimize, FixedVariablesAreNotSearched) {
  Problem p;
  p.lower = {0.2, 0};
  p.upper = {0.2, 1};
  p.start = {0.2, 0.9};
  p.f = [](const std::vector<double>& x) {
    EXPECT_EQ(x[0], 0.2);
    return Sample{(x[1] - 0.4) * (x[1] - 0.4), 0, true};
  };
  Limits lim;
  lim.max_evals = 40;
  const Outcome o = minimize(p, Algorithm::sbplx, lim);
  EXPECT_NEAR(o.x[1], 0.4, 0.02);
}

// ---------------------------------------------------------------------------------------------
// The objective

// The tests below up to the model's are of the bracket method's rules (guards, beds' vertex,
// sharp tops), which it alone has.
ObjectiveOptions one_thread(PeakMethod method = PeakMethod::bracket) {
  ObjectiveOptions o;
  o.threads = 1;
  o.peak.method = method;
  return o;
}

DesignPoint point_at(const Design& d, double dx) {
  return {dx, d.particles.count, d.particles.diameter, d.particles.density, d.excitation.amplitude};
}

TEST(Objective, CachesEveryPointAndFrequency) {
  const Design d = single();
  Objective obj(d, one_thread());
  const Evaluation& e = obj.evaluate(point_at(d, 0.040));
  const int runs = obj.simulations();
  EXPECT_GT(runs, 0);
  EXPECT_GT(e.ratio, 0);
  EXPECT_LT(e.ratio, 1.2);
  EXPECT_GE(e.samples.size(), 3u);
  for (size_t i = 1; i < e.samples.size(); ++i) EXPECT_LT(e.samples[i - 1].frequency, e.samples[i].frequency);
  // The same point again, and one that rounds to it (1 micrometre): nothing new is simulated.
  const Evaluation& again = obj.evaluate(point_at(d, 0.040 + 3e-8));
  EXPECT_EQ(&again, &e);
  EXPECT_EQ(obj.simulations(), runs);
  EXPECT_GE(obj.cache_hits(), 1);
  // Frequencies already sampled by the peak search are reused.
  obj.at_frequencies(point_at(d, 0.040), {e.samples[0].frequency, e.samples[1].frequency});
  EXPECT_EQ(obj.simulations(), runs);
}

TEST(Objective, CommonRandomNumbers) {
  Design d = single({{"simulation.replicates", 3}, {"simulation.seed", 7}});
  Objective obj(d, one_thread());
  const std::vector<std::uint64_t> s = obj.seeds(3);
  ASSERT_EQ(s.size(), 3u);
  for (int r = 0; r < 3; ++r) EXPECT_EQ(s[r], replicate_seed(7, r));
  const Evaluation& a = obj.evaluate(point_at(d, 0.036));
  const Evaluation& b = obj.evaluate(point_at(d, 0.044));
  // Screened samples have the first replicate, the deciding ones all three: the same seeds, in
  // the same order, at every frequency of every design.
  for (const Evaluation* e : {&a, &b}) {
    EXPECT_EQ(e->replicates, 3);
    for (const FrequencyResult& f : e->samples)
      for (size_t r = 0; r < f.replicates.size(); ++r) EXPECT_EQ(f.replicates[r].seed, s[r]);
  }
  // A top-up continues the sequence.
  obj.top_up(point_at(d, 0.036), 2);
  const std::vector<std::uint64_t> s5 = obj.seeds(5);
  EXPECT_EQ(a.replicates, 5);
  for (const FrequencyResult& f : a.samples)
    for (size_t r = 0; r < f.replicates.size(); ++r) EXPECT_EQ(f.replicates[r].seed, s5[r]);
}

// In the periodic regime the response is single-peaked; a peak search's R must match the
// maximum of a dense sweep of the same design to within the sweep's own grid error. Returns
// how many frequencies the search took.
size_t expect_peak_search_agrees_with_a_dense_sweep(PeakMethod method) {
  const Design d = single();
  Objective obj(d, one_thread(method));
  const DesignPoint p = point_at(d, 0.040);
  const Evaluation& e = obj.evaluate(p);
  Design dd = obj.design_at(obj.rounded(p));
  dd.excitation.band_lo = 10.4;
  dd.excitation.band_hi = 11.2;
  ParallelOptions po;
  po.threads = 1;
  const SweepResult s = sweep(dd, 41, po);
  double dense = 0;
  for (const FrequencyResult& f : s.points) dense = std::max(dense, f.sigma_x);
  dense /= e.sigma_x0_max;
  EXPECT_NEAR(e.ratio, dense, 0.02 * dense)
      << "peak search " << e.ratio << " at " << e.peak_frequency << " Hz";
  return e.samples.size();
}

TEST(Objective, PeakSearchAgreesWithADenseSweep) {
  // A dozen frequencies at most, though the peak is 0.6 Hz below the bare one the search starts at.
  EXPECT_LE(expect_peak_search_agrees_with_a_dense_sweep(PeakMethod::bracket), 10u);
}

// The model's search on the same design: a grid over the band, then samples where the model
// says the top could be.
TEST(Objective, TheModelsPeakSearchAgreesWithADenseSweep) {
  EXPECT_LE(static_cast<int>(expect_peak_search_agrees_with_a_dense_sweep(PeakMethod::model)),
            PeakSpec{}.grid + 1 + PeakSpec{}.max_points);
}

// A response with two tops, the higher one off the grid and away from where a local search
// from the bare peak would climb: the model's upper bound sends samples to it.
TEST(Objective, TheModelFindsTheHigherOfTwoTops) {
  // Two linear structures' responses summed stand in for the split response of a particle
  // damper tuned near the structure (sim/ is not needed: the model is fed samples directly).
  auto y = [](double f) {
    auto top = [](double f, double f0, double w, double a) { return a / std::hypot(1.0, (f - f0) / w); };
    return top(f, 4.90, 0.04, 1.0) + top(f, 5.05, 0.04, 0.85);
  };
  std::vector<ModelSample> s;
  for (int k = 0; k < 9; ++k) {
    const double f = 4 + 0.25 * k;
    s.push_back({f, y(f), 0.003});
  }
  s.push_back({4.998, y(4.998), 0.003});
  for (int round = 0; round < 8; ++round) {
    const PeakModel m(s, 0.05, 0.5);
    double best = -1, bound = -1, at = 0;
    for (double f = 4; f <= 6; f += 0.01) {
      best = std::max(best, m.mean(f));
      if (m.mean(f) + kModelZ * m.sd(f) > bound) bound = m.mean(f) + kModelZ * m.sd(f), at = f;
    }
    if (bound - best <= kModelAccuracy * best) break;
    s.push_back({at, y(at), 0.003});
  }
  double top = 0;
  for (const ModelSample& x : s) top = std::max(top, x.y);
  EXPECT_GT(top, 0.99 * y(4.90)) << "the samples' largest; the truth " << y(4.90);
}

TEST(Objective, GuardRunsScreenApartFromTheSamples) {
  // The guards run beside the three frequencies around the bare peak, 0.05 fn either side of
  // it. They only decide whether the response there could beat the top: one seed, the
  // transient, then a window that stops at kGuardStderr, shorter than the design's full one
  // here (fixed, 30 periods). They are not samples, and a later request at a guard's
  // frequency simulates a full run rather than reusing the guard's. At a = 1e-5 m the structure
  // moves 0.1 mm and the ball, at rest in a 21 mm gap, never touches a wall: the top stays at
  // the bare peak, where the search starts, so the first round's guards are the ones used.
  // The counts below are the budget's: the bare top (half-power half-width 0.57 Hz) is sharp
  // enough at these spacings for a few balls' extension (PeakSpec::sharp_points, tested in
  // AFewBallsSharpTopIsRefinedPastTheBudget) to add a sample, which the search cannot know is
  // not needed (its top is where it starts), so it is off here.
  const Design d = single({{"excitation.amplitude", 1e-5}});
  ObjectiveOptions o = one_thread();
  o.peak.sharp_points = 0;
  Objective obj(d, o);
  const DesignPoint p = point_at(d, 0.040);
  const Evaluation& e = obj.evaluate(p);
  const double fn = d.structure.natural_frequency, g = PeakSpec{}.guard * fn;
  const Design at = obj.design_at(obj.rounded(p));
  const double fc = sigma_x0_band_max(at.excitation.band_lo, at.excitation.band_hi, fn,
                                      d.structure.damping_ratio, d.excitation.amplitude)
                        .frequency;
  ASSERT_EQ(e.guards.size(), 2u);
  const double top = e.ratio * e.sigma_x0_max;
  for (const FrequencyResult& r : e.guards) {
    ASSERT_EQ(r.replicates.size(), 1u);
    EXPECT_GE(r.replicates[0].window_periods, kGuardBatches * 5.0 - 1e-9);
    EXPECT_LT(r.replicates[0].window_periods, 30.0);
    EXPECT_LT(r.sigma_x, top);
    for (const FrequencyResult& s : e.samples) EXPECT_GT(std::fabs(s.frequency - r.frequency), 1e-6);
  }
  // The first round's pair, around the hint.
  EXPECT_NEAR(e.guards.front().frequency, fc - g, 1e-9);
  EXPECT_NEAR(e.guards.back().frequency, fc + g, 1e-9);
  // 3 around the hint and the 2 guards in the first round, then the refinement's 3 (the guards
  // count as samples in its share): nothing runs twice.
  EXPECT_EQ(e.samples.size(), 6u);
  EXPECT_EQ(e.runs, 8);
  const int runs = obj.simulations();
  EXPECT_EQ(runs, 8);
  const std::vector<FrequencyResult> full = obj.at_frequencies(p, {e.guards.front().frequency});
  EXPECT_EQ(obj.simulations(), runs + 1);
  ASSERT_EQ(full[0].replicates.size(), 1u);
  EXPECT_NEAR(full[0].replicates[0].window_periods, 30.0, 1e-9);
}

TEST(Objective, AGuardThatCouldBeatTheTopIsMeasuredAsASample) {
  // zeta = 0.5: the bare response is flat over +-5 % of fn (|H| changes by under 1 %), so a
  // guard's coarse run cannot tell that it is lower than the top and is measured again as a
  // full sample.
  const Design d = single({{"structure.damping_ratio", 0.5}});
  Objective obj(d, one_thread());
  const Evaluation& e = obj.evaluate(point_at(d, 0.040));
  ASSERT_FALSE(e.guards.empty());
  for (const FrequencyResult& r : e.guards) {
    bool sampled = false;
    for (const FrequencyResult& s : e.samples)
      if (std::fabs(s.frequency - r.frequency) <= 1e-6) {
        sampled = true;
        EXPECT_NEAR(s.replicates[0].window_periods, 30.0, 1e-9);
      }
    EXPECT_TRUE(sampled) << "guard at " << r.frequency << " Hz";
  }
}

TEST(Objective, AGuardClampedOntoASampleIsNotRun) {
  // zeta = 0.7: the bare response falls across the whole band, so the search starts at its
  // lower edge, where the lower guard clamps onto the first sample. Only the upper one runs
  // (and, the response being flat, is measured again as a sample).
  const Design d = single({{"structure.damping_ratio", 0.7}});
  Objective obj(d, one_thread());
  const Evaluation& e = obj.evaluate(point_at(d, 0.040));
  const Design at = obj.design_at(obj.rounded(point_at(d, 0.040)));
  ASSERT_EQ(e.guards.size(), 1u);
  EXPECT_NEAR(e.guards[0].frequency, at.excitation.band_lo + PeakSpec{}.guard * d.structure.natural_frequency,
              1e-9);
  EXPECT_EQ(e.runs, static_cast<int>(e.samples.size() + e.guards.size()));
}

// A bed whose peak lies at the band's lower edge (a heavily damped structure).
Design bed_peaking_at_the_bands_edge() {
  return single({{"structure.damping_ratio", 0.7},
                 {"particles.count", PeakSpec{}.bed_particles},
                 {"particles.diameter", 0.006}});
}

// The same for a bed: its lower flank clamps onto the hint at the band's edge, and the hint
// (where R is read, a peak at the band's edge having no vertex) runs in full, at the design's
// step, not as a screening run at 25 steps per contact.
TEST(Objective, ABedsHintAtTheBandsEdgeIsNotAScreeningRun) {
  const Design d = bed_peaking_at_the_bands_edge();
  Objective obj(d, one_thread());
  const Evaluation& e = obj.evaluate(point_at(d, 0.040));
  const Design at = obj.design_at(obj.rounded(point_at(d, 0.040)));
  const double lo = at.excitation.band_lo;
  ASSERT_FALSE(e.samples.empty());
  ASSERT_NEAR(e.samples.front().frequency, lo, 1e-9 * lo);
  const double dt = compile_model(at, lo).dt;
  for (const RunResult& r : e.samples.front().replicates) EXPECT_NEAR(r.dt, dt, 1e-9 * dt);
}

// The same scene reads no vertex (the top is at the band's edge), so R is the largest sample:
// the flank above the hint, first run to place a vertex at a guard's step and precision, is run
// again in full, and every sample R could be read off has the design's step and window.
TEST(Objective, ABedWithoutAVertexReadsNoScreeningRun) {
  const Design d = bed_peaking_at_the_bands_edge();
  Objective obj(d, one_thread());
  const Evaluation& e = obj.evaluate(point_at(d, 0.040));
  const Design at = obj.design_at(obj.rounded(point_at(d, 0.040)));
  ASSERT_LE(e.vertex, 0);
  ASSERT_GE(e.samples.size(), 2u);
  const double window = at.simulation.periods - at.simulation.transient_periods;
  for (const FrequencyResult& s : e.samples) {
    const double dt = compile_model(at, s.frequency).dt;
    for (const RunResult& r : s.replicates) {
      EXPECT_NEAR(r.dt, dt, 1e-9 * dt) << s.frequency << " Hz";
      EXPECT_NEAR(r.window_periods, window, 1e-6) << s.frequency << " Hz";
    }
  }
}

// Warm starts (PeakSpec::warm_transient): after the first round a sample starts on the
// equivalent linear orbit and discards warm_transient periods instead of the design's transient,
// with the design's window; only for a cavity of at least bed_particles balls. The transient a
// run was set is its steps x dt x f less its window and the periods settling moved it by.
TEST(Objective, WarmStartsAfterTheFirstRoundOnlyForBeds) {
  auto transient = [](const FrequencyResult& s) {
    const RunResult& r = s.replicates[0];
    return static_cast<double>(r.steps) * r.dt * s.frequency - r.window_periods - r.settle_periods;
  };
  const PeakSpec spec;
  ASSERT_LT(spec.warm_transient, 30.0);
  // A bed of bed_particles balls, no gravity: the hint's sample (the first round, alone) from rest
  // with the design's 30 periods, every later run warm with warm_transient.
  // At 50 steps per contact, so that the screening's 25 is twice the step.
  const Design bed = single({{"particles.count", spec.bed_particles},
                             {"particles.diameter", 0.006},
                             {"simulation.steps_per_contact", 50}});
  Objective obj(bed, one_thread());
  const DesignPoint p = point_at(bed, 0.040);
  const Evaluation& e = obj.evaluate(p);
  const Design at = obj.design_at(obj.rounded(p));
  const double fc =
      sigma_x0_band_max(at.excitation.band_lo, at.excitation.band_hi, at.structure.natural_frequency,
                        at.structure.damping_ratio, at.excitation.amplitude)
          .frequency;
  int warm = 0, flanks = 0;
  const double h = spec.step * at.structure.natural_frequency;
  // The screening runs (flanks, guards) at screen_steps_per_contact = 25: twice the design's step
  // (each run's dt is fitted to a whole number of steps a period, hence the 1e-3).
  ASSERT_EQ(spec.screen_steps_per_contact, 25.0);
  ASSERT_EQ(at.simulation.steps_per_contact, 50.0);
  double dt_full = 0;
  for (const FrequencyResult& s : e.samples)
    if (std::fabs(s.frequency - fc) <= 1e-9 * fc) dt_full = s.replicates[0].dt;
  ASSERT_GT(dt_full, 0);
  for (const FrequencyResult& s : e.samples) {
    const bool first = std::fabs(s.frequency - fc) <= 1e-9 * fc;
    EXPECT_NEAR(transient(s), first ? 30.0 : spec.warm_transient, 0.01) << s.frequency << " Hz";
    EXPECT_LE(s.replicates[0].window_periods, 30.0 + 1e-9);
    warm += first ? 0 : 1;
    // The flanks only place the vertex: a guard's window, shorter than the design's 30 periods.
    if (std::fabs(std::fabs(s.frequency - fc) - h) <= 1e-9 * fc) {
      ++flanks;
      EXPECT_GE(s.replicates[0].window_periods, kGuardBatches * 5.0 - 1e-9);
      EXPECT_LT(s.replicates[0].window_periods, 30.0) << "flank " << s.frequency;
      EXPECT_NEAR(s.replicates[0].dt, 2 * dt_full, 1e-3 * dt_full) << "flank " << s.frequency;
    } else {
      EXPECT_NEAR(s.replicates[0].dt, dt_full, 1e-3 * dt_full) << s.frequency << " Hz";
    }
  }
  EXPECT_EQ(flanks, 2);
  EXPECT_GE(warm, 2);
  // The guards run a round after the hint, warm too, and to a guard's precision.
  ASSERT_FALSE(e.guards.empty());
  for (const FrequencyResult& g : e.guards) {
    EXPECT_NEAR(transient(g), spec.warm_transient, 0.01) << "guard " << g.frequency;
    EXPECT_LT(g.replicates[0].window_periods, 30.0) << "guard " << g.frequency;
    EXPECT_NEAR(g.replicates[0].dt, 2 * dt_full, 1e-3 * dt_full) << "guard " << g.frequency;
  }

  // One ball fewer: every run as the design says, the same samples as with all of a bed's
  // switches off (the search before them).
  const Design few = single({{"particles.count", spec.bed_particles - 1}, {"particles.diameter", 0.006}});
  ObjectiveOptions cold = one_thread();
  cold.peak.warm_transient = 0;
  cold.peak.vertex_replicates = 0;
  cold.peak.screen_steps_per_contact = 0;
  Objective a(few, one_thread()), b(few, cold);
  const Evaluation &ea = a.evaluate(point_at(few, 0.040)), &eb = b.evaluate(point_at(few, 0.040));
  ASSERT_EQ(ea.samples.size(), eb.samples.size());
  for (size_t i = 0; i < ea.samples.size(); ++i) {
    EXPECT_EQ(ea.samples[i].frequency, eb.samples[i].frequency);
    EXPECT_EQ(ea.samples[i].sigma_x, eb.samples[i].sigma_x);
    EXPECT_NEAR(transient(ea.samples[i]), 30.0, 0.01);
  }
  ASSERT_FALSE(ea.guards.empty());
  ASSERT_EQ(ea.guards.size(), eb.guards.size());
  for (size_t i = 0; i < ea.guards.size(); ++i) EXPECT_EQ(ea.guards[i].sigma_x, eb.guards[i].sigma_x);
  for (const FrequencyResult& g : ea.guards) {
    EXPECT_NEAR(transient(g), 30.0, 0.01) << "guard " << g.frequency;
    EXPECT_NEAR(g.replicates[0].dt, ea.samples[0].replicates[0].dt, 1e-3 * g.replicates[0].dt)
        << "guard " << g.frequency;
  }
}

// A bed's refinement ends at the vertex of the parabola through the top three samples, run with
// PeakSpec::vertex_replicates fresh seeds, and R is read there rather than off the largest
// sample. At a = 1e-5 m the balls never reach a wall and the response is the bare structure's
// (zeta 0.05, so it is settled long before the window): the vertex lies within 0.05 of the first
// step's spacing, 5e-4 fn, of the bare peak, where |H| is below its maximum by (5e-4 / zeta)^2 / 2
// = 5e-5; Verlet's phase error at 100 steps a period shifts it by about 2e-4. So R = 1 to 1e-3.
TEST(Objective, ABedIsReadAtTheVertexWithFreshSeeds) {
  const PeakSpec spec;
  const Design bed = single({{"particles.count", spec.bed_particles},
                             {"particles.diameter", 0.006},
                             {"excitation.amplitude", 1e-5}});
  Objective obj(bed, one_thread());
  const Evaluation& e = obj.evaluate(point_at(bed, 0.040));
  EXPECT_EQ(e.replicates, spec.vertex_replicates);
  EXPECT_NEAR(e.ratio, 1.0, 1e-3);
  const FrequencyResult* at = nullptr;
  for (const FrequencyResult& s : e.samples)
    if (std::fabs(s.frequency - e.peak_frequency) <= 1e-12) at = &s;
  ASSERT_NE(at, nullptr);
  EXPECT_EQ(static_cast<int>(at->replicates.size()), spec.vertex_replicates);
  EXPECT_GT(e.peak_frequency, e.samples.front().frequency);
  EXPECT_LT(e.peak_frequency, e.samples.back().frequency);
  // The optimiser's confirmation tops up the vertex alone, and R stays read there.
  const DesignPoint p = point_at(bed, 0.040);
  const double at_f = e.peak_frequency;
  const size_t n = e.samples.size();
  EXPECT_EQ(obj.top_up(p, 2), 2);
  const Evaluation& after = *obj.find(p);
  EXPECT_EQ(after.peak_frequency, at_f);
  EXPECT_EQ(after.replicates, spec.vertex_replicates + 2);
  ASSERT_EQ(after.samples.size(), n);
  for (const FrequencyResult& s : after.samples) {
    if (s.frequency != at_f) {
      EXPECT_EQ(s.replicates.size(), 1u) << s.frequency;
    }
  }
  // Without it, the largest of single runs, as for a few balls.
  ObjectiveOptions off = one_thread();
  off.peak.vertex_replicates = 0;
  Objective plain(bed, off);
  EXPECT_EQ(plain.evaluate(point_at(bed, 0.040)).replicates, 1);
}

// A bed of PeakSpec::window_particles balls or more runs its vertex from rest over the design's
// whole window, early stop or not (R over the window, docs/model.md section 4, for a bed that settles
// for hundreds of periods); its other samples are screening runs from rest, early-stopped at a
// guard's precision and at screen_steps_per_contact (they only place the vertex; warm starts
// tilt such a bed's screening curve). A smaller bed's stay warm. The transient a run used is its
// steps x dt x f less its window.
TEST(Objective, ALargeBedsVertexRunsFromRestOverTheWholeWindow) {
  auto transient = [](const RunResult& r, double f) {
    return static_cast<double>(r.steps) * r.dt * f - r.window_periods;
  };
  const PeakSpec spec;
  const Design bed = single({{"particles.count", spec.bed_particles},
                             {"particles.diameter", 0.006},
                             {"excitation.amplitude", 1e-5},
                             {"simulation.periods", 80},              // a 50-period window: the early stop's
                             {"simulation.target_stderr", 0.05},      // 40-period minimum can end it
                             {"simulation.steps_per_contact", 50}});  // twice the screening's 25
  const double window = bed.simulation.periods - bed.simulation.transient_periods;
  const auto vertex_runs = [&](int window_particles) {
    ObjectiveOptions o = one_thread();
    o.peak.window_particles = window_particles;
    Objective obj(bed, o);
    const DesignPoint p = point_at(bed, 0.040);
    const Evaluation& e = obj.evaluate(p);
    EXPECT_GT(e.vertex, 0);
    EXPECT_EQ(obj.top_up(p, 1), 1);  // the optimiser's confirmation: the same protocol
    const Evaluation& after = *obj.find(p);
    std::vector<RunResult> at, others;
    for (const FrequencyResult& s : after.samples)
      for (const RunResult& r : s.replicates) (s.frequency == after.vertex ? at : others).push_back(r);
    EXPECT_EQ(static_cast<int>(at.size()), spec.vertex_replicates + 1);
    for (const RunResult& r : others) EXPECT_LT(r.window_periods, window) << "early-stopped";
    return std::tuple(at, after.vertex, others);
  };
  const auto [whole, f, screened] = vertex_runs(spec.bed_particles);
  for (const RunResult& r : whole) {
    EXPECT_NEAR(r.window_periods, window, 1e-9);
    EXPECT_NEAR(transient(r, f), bed.simulation.transient_periods, 0.01);
  }
  ASSERT_LT(spec.screen_steps_per_contact, bed.simulation.steps_per_contact);
  ASSERT_FALSE(screened.empty());
  for (const RunResult& r : screened) {
    EXPECT_NEAR(transient(r, r.frequency), bed.simulation.transient_periods, 0.01) << r.frequency;
    // dt fits a whole number of steps in a period, which moves the ratio by about 1e-4
    EXPECT_NEAR(r.dt / whole.front().dt, bed.simulation.steps_per_contact / spec.screen_steps_per_contact,
                1e-3)
        << r.frequency;
  }
  // Off, and for a bed below the threshold (the default's 100 here): warm and early-stopped like
  // its neighbours.
  ASSERT_GT(spec.window_particles, spec.bed_particles);
  for (int n : {0, spec.bed_particles + 1, spec.window_particles}) {
    const auto [runs, fv, others] = vertex_runs(n);
    for (const RunResult& r : runs) {
      EXPECT_LT(r.window_periods, window) << n;
      EXPECT_NEAR(transient(r, fv), spec.warm_transient, 0.01) << n;
    }
  }
}

// The linear scene of the two tests below: `count` 1 mm balls float (no gravity) and the walls,
// 0.1 mm of travel away at most, never reach them, so sigma_x(f) is the bare structure's.
Design floating(int count, double zeta = 0.02) {
  return single({{"structure.natural_frequency", 10.0},
                 {"structure.damping_ratio", zeta},
                 {"excitation.amplitude", 2e-6},
                 {"particles.count", count},
                 {"particles.diameter", 0.001},
                 {"particles.density", 1000},
                 {"contact.wall_stiffness", 1.0},
                 {"contact.particle_stiffness", 1.0},
                 {"simulation.periods", 140},  // the transient at zeta 0.02, e^(-2 pi zeta 100) = 4e-6
                 {"simulation.transient_periods", 100}});
}

// A large bed places its vertex from flanks near the top (PeakSpec::vertex_flank). The scene is
// linear: eight 1 mm balls float (no gravity) and the walls, 0.1 mm of travel away at most, never
// reach them, so sigma_x(f) is the bare structure's and the exact R at any frequency is
// sigma_x0(f) / sigma_x0_max. Its peak is sharp for a first step of 0.3 Hz (half-power width
// 2 zeta fn = 0.4 Hz), and the search starts 0.12 Hz above it: the first three read 0.74, 0.86
// and 0.43 of the peak, whose parabola's vertex loses about 1.3 % by a Lorentzian estimate.
// Halving the spacing until the flanks are 0.85 of the centre brings that under 0.1 %.
TEST(Objective, ALargeBedPlacesItsVertexFromFlanksNearTheTop) {
  const Design d = floating(8);
  const BandPeak bare =
      sigma_x0_band_max(d.excitation.band_lo, d.excitation.band_hi, d.structure.natural_frequency,
                        d.structure.damping_ratio, d.excitation.amplitude);
  const auto read = [&](double flank, int window_particles) {
    ObjectiveOptions o = one_thread();
    o.peak.window_particles = window_particles;
    o.peak.vertex_flank = flank;
    o.peak.step = 0.03;
    o.peak.max_points = 12;  // room to halve twice; the default 6 allows one halving and a vertex
    o.peak.guard = 0;
    Objective obj(d, o);
    const Evaluation& e = obj.evaluate(point_at(d, 0.040), bare.frequency + 0.12);
    EXPECT_GT(e.vertex, 0) << flank;
    return e;
  };
  const int n = d.particles.count;
  const Evaluation& off = read(0, n);
  const double off_ratio = off.ratio, off_points = static_cast<double>(off.samples.size());
  const Evaluation& on = read(PeakSpec{}.vertex_flank, n);
  // Nothing touches: R is the bare response's at the vertex.
  const double exact_on =
      sigma_x0(on.vertex, d.structure.natural_frequency, d.structure.damping_ratio, d.excitation.amplitude) /
      bare.sigma;
  EXPECT_NEAR(on.ratio, exact_on, 2e-3);
  EXPECT_GT(on.ratio, 0.999);
  EXPECT_LT(off_ratio, 0.995);
  EXPECT_GT(static_cast<double>(on.samples.size()), off_points);
  fmt::print(
      "  vertex from flanks near the top: R = {:.5f} ({} samples); from the first three: {:.5f} ({})\n",
      on.ratio, on.samples.size(), off_ratio, off_points);
  // A bed below window_particles places its vertex the same with the flank rule or without it.
  const Evaluation& small_on = read(PeakSpec{}.vertex_flank, n + 1);
  const double small_on_ratio = small_on.ratio,
               small_on_points = static_cast<double>(small_on.samples.size());
  const Evaluation& small_off = read(0, n + 1);
  EXPECT_EQ(small_on_ratio, small_off.ratio);
  EXPECT_EQ(small_on_points, static_cast<double>(small_off.samples.size()));
  EXPECT_EQ(small_on_points, off_points);
}

// A few balls' sharp top is refined past the budget (PeakSpec::sharp_points). The linear scene of
// the test above with one ball: sigma_x(f) is the bare structure's, half-power width
// 2 zeta fn = 0.4 Hz, and the search starts 0.9 Hz above the peak with a first step of 0.4 Hz.
// Bracketing takes 5 samples and leaves 2 refinements: the budget cuts the refinement with the
// top between samples 0.4 Hz apart. Finished, it ends within a few hundredths of a hertz of the
// peak. A broad top searches the same with the switch on or off, and so does a bed of 8 (its
// vertex off, so that it too ends at the budget rather than at the vertex).
TEST(Objective, AFewBallsSharpTopIsRefinedPastTheBudget) {
  const auto read = [](const Design& d, int sharp_points,
                       int vertex_replicates = PeakSpec{}.vertex_replicates) {
    const BandPeak bare =
        sigma_x0_band_max(d.excitation.band_lo, d.excitation.band_hi, d.structure.natural_frequency,
                          d.structure.damping_ratio, d.excitation.amplitude);
    ObjectiveOptions o = one_thread();
    o.peak.sharp_points = sharp_points;
    o.peak.vertex_replicates = vertex_replicates;
    o.peak.step = 0.04;
    o.peak.guard = 0;
    Objective obj(d, o);
    const Evaluation e = obj.evaluate(point_at(d, 0.040), bare.frequency + 0.9);
    // Nothing touches: R is the bare response's at the largest sample.
    const FrequencyResult* top = deciding_sample(e);
    EXPECT_NE(top, nullptr);
    const double exact = sigma_x0(top->frequency, d.structure.natural_frequency, d.structure.damping_ratio,
                                  d.excitation.amplitude) /
                         bare.sigma;
    EXPECT_NEAR(e.ratio, exact, 2e-3) << sharp_points;
    return e;
  };
  const Design one = floating(1);
  const Evaluation cut = read(one, 0), finished = read(one, PeakSpec{}.sharp_points);
  EXPECT_LT(cut.ratio, 0.95);
  EXPECT_GT(finished.ratio, 0.99);
  EXPECT_EQ(static_cast<int>(cut.samples.size()), PeakSpec{}.max_points + 1);
  EXPECT_GT(finished.samples.size(), cut.samples.size());
  EXPECT_LE(static_cast<int>(finished.samples.size()),
            static_cast<int>(cut.samples.size()) + PeakSpec{}.sharp_points);
  fmt::print("  a sharp top refined past the budget: R = {:.5f} ({} samples); cut by it: {:.5f} ({})\n",
             finished.ratio, finished.samples.size(), cut.ratio, cut.samples.size());
  // A broad top is not chased, whatever its samples read: at zeta 0.2 (half-power half-width
  // 2 Hz) the cut reads 0.9988, and its top midway across the wider side would lose less than
  // kSharpLoss. (Checked by mutation: with every top sharp it takes 13 samples, not 7.)
  const Design broad = floating(1, 0.2);
  const Evaluation broad_cut = read(broad, 0), broad_on = read(broad, PeakSpec{}.sharp_points);
  EXPECT_EQ(broad_on.ratio, broad_cut.ratio);
  EXPECT_EQ(broad_on.samples.size(), broad_cut.samples.size());
  EXPECT_GT(broad_on.ratio, 0.995);
  const Design bed = floating(PeakSpec{}.bed_particles);
  const Evaluation bed_off = read(bed, 0, 0), bed_on = read(bed, PeakSpec{}.sharp_points, 0);
  EXPECT_LT(bed_on.ratio, 0.95);
  EXPECT_EQ(bed_on.ratio, bed_off.ratio);
  EXPECT_EQ(bed_on.samples.size(), bed_off.samples.size());
}

TEST(Objective, PoolingReplicates) {
  FrequencyResult a, b;
  for (double s : {1.0, 2.0}) {
    RunResult r;
    r.sigma_x = s;
    a.replicates.push_back(r);
  }
  a.sigma_x = 1.5;
  RunResult r;
  r.sigma_x = 3.0;
  b.replicates.push_back(r);
  b.sigma_x = 3.0;
  pool(a, b);
  EXPECT_EQ(a.replicates.size(), 3u);
  EXPECT_DOUBLE_EQ(a.sigma_x, 2.0);
  EXPECT_NEAR(a.sigma_x_stderr, 1.0 / std::sqrt(3.0), 1e-12);
}

// ---------------------------------------------------------------------------------------------
// The search on the simulator

TEST(OptimizeSlow, CobylaAndSbplxAgreeWithADenseScan) {
  const Design d = single();
  SearchSpec s = read_search_spec(d);
  RunOptions ro;
  ro.threads = 1;
  ro.amplitude = false;
  ro.curve = false;
  ro.clearance = false;

  s.length = {0.034, 0.050};
  SearchSpec grid = s;
  grid.algorithm = Algorithm::grid;
  grid.max_evals = 33;  // 0.5 mm apart
  const OptimizeResult scan = optimize_design(d, grid, ro);
  ASSERT_TRUE(scan.found);
  const double r_min = scan.best.eval.ratio, c_min = scan.best.gap_clearance;
  EXPECT_NEAR(c_min, 0.0235, 0.003) << "the scan's minimum moved: the test design changed?";
  // Beyond the minimum the motion turns chaotic and R is noisy from one 0.5 mm step to the next
  // (a scan point's standard error reaches 0.04 there, and neighbours differ by 0.1), so
  // "agrees" means: R within the robustness tolerance of the scan's minimum and the clearance
  // within 1.5 mm (0.3 sigma_x0) of the scan's.
  for (Algorithm a : {Algorithm::cobyla, Algorithm::sbplx}) {
    SearchSpec t = s;
    t.algorithm = a;
    t.max_evals = 16;
    const OptimizeResult r = optimize_design(d, t, ro);
    ASSERT_TRUE(r.found) << algorithm_name(a);
    EXPECT_LE(r.best.eval.ratio, 1.1 * r_min) << algorithm_name(a);
    EXPECT_NEAR(r.best.gap_clearance, c_min, 1.5e-3) << algorithm_name(a);
    EXPECT_LE(r.evaluations, 16);
    EXPECT_TRUE(r.best.feasible);
  }
}

TEST(Optimize, ConstraintsAreNeverViolated) {
  // Free material, and a filling limit that binds at small containers: d < dx and the filling
  // ratio are coupled constraints (COBYLA: inequality constraints; Sbplx: penalty).
  const Design d = single({{"search.material", "free"},
                           {"search.diameter", json::array({0.012, 0.022})},
                           {"search.density", json::array({2500, 9000})},
                           {"search.length", json::array({0.020, 0.045})},
                           {"search.filling_max", 0.15},
                           {"simulation.periods", 40},
                           {"simulation.transient_periods", 20}});
  for (Algorithm a : {Algorithm::cobyla, Algorithm::sbplx}) {
    SearchSpec s = read_search_spec(d);
    s.algorithm = a;
    s.max_evals = 10;
    s.robustness.max_evals = 2;
    RunOptions ro;
    ro.threads = 1;
    ro.amplitude = false;
    ro.curve = false;
    const OptimizeResult r = optimize_design(d, s, ro);
    ASSERT_TRUE(r.found);
    EXPECT_TRUE(r.best.feasible) << (r.best.violations.empty() ? "" : r.best.violations[0]);
    for (const HistoryEntry& h : r.history)
      if (h.phase == "search") {
        EXPECT_TRUE(violations(r.design, s, h.point).empty())
            << algorithm_name(a) << " evaluated an infeasible point";
        EXPECT_NEAR(h.point.count * h.point.density * std::numbers::pi / 6 * std::pow(h.point.diameter, 3) /
                        d.structure.mass,
                    s.mass_ratio, 1e-9);
      }
  }
}

TEST(Optimize, IntegerCountsByAnOuterLoop) {
  const Design d = single({{"search.counts", json::array({1, 2})},
                           {"container.width", 0.030},
                           {"simulation.periods", 40},
                           {"simulation.transient_periods", 20}});
  SearchSpec s = read_search_spec(d);
  s.max_evals = 8;
  RunOptions ro;
  ro.clearance = false;
  ro.threads = 1;
  ro.amplitude = false;
  ro.curve = false;
  const OptimizeResult r = optimize_design(d, s, ro);
  ASSERT_EQ(r.counts.size(), 2u);
  for (const HistoryEntry& h : r.history) EXPECT_TRUE(h.point.count == 1 || h.point.count == 2);
  EXPECT_LE(r.counts[0].outcome.evaluations, 4);  // an equal share each
  // Fixed material: d follows from N and mu.
  EXPECT_NEAR(r.counts[1].diameter, r.counts[0].diameter / std::cbrt(2.0), 1e-9);
}

TEST(Optimize, RobustnessMarginBracketsTheOptimum) {
  const Design d = single();
  SearchSpec s = read_search_spec(d);
  s.max_evals = 8;
  s.robustness.max_evals = 6;
  s.robustness.amplitude = true;
  s.robustness.amplitude_evals = 2;
  RunOptions ro;
  ro.threads = 1;
  ro.curve = false;
  const OptimizeResult r = optimize_design(d, s, ro);
  ASSERT_TRUE(r.found);
  const Margin& m = r.clearance;
  EXPECT_NEAR(m.threshold, r.best.eval.ratio * 1.1, 1e-12);
  EXPECT_LE(m.low, r.best.gap_clearance);
  EXPECT_GE(m.high, r.best.gap_clearance);
  EXPECT_GT(m.high - m.low, 0);
  for (const ScanPoint& p : m.points)
    if (p.x > m.low && p.x < m.high && p.x != r.best.gap_clearance && m.low_bracketed && m.high_bracketed) {
      EXPECT_LE(p.ratio, m.threshold * 1.0001);
    }
  EXPECT_TRUE(r.have_amplitude);
  EXPECT_LE(r.amplitude.low, 1.0);
  EXPECT_GE(r.amplitude.high, 1.0);
}

TEST(OptimizeSlowThreads, SameSeedsGiveTheSameReport) {
  const Design d = single({{"simulation.replicates", 2}});
  SearchSpec s = read_search_spec(d);
  s.max_evals = 6;
  s.confirm_replicates = 1;
  s.robustness.max_evals = 2;
  s.curve_points = 3;
  RunOptions ro;
  ro.threads = 2;  // the numbers must not depend on the thread count either
  const OptimizeResult a = optimize_design(d, s, ro);
  ro.threads = 1;
  const OptimizeResult b = optimize_design(d, s, ro);
  ro.threads = 4;  // more threads than this machine's cores: the order of finishing changes
  const OptimizeResult b4 = optimize_design(d, s, ro);
  auto strip = [](json j) {
    j.erase("wall_seconds");
    return j.dump();
  };
  EXPECT_EQ(strip(result_json(a, "x")), strip(result_json(b, "x")));
  EXPECT_EQ(strip(result_json(a, "x")), strip(result_json(b4, "x")));
  auto no_time = [](std::string t) {
    std::string out, line;
    std::istringstream in(t);
    while (std::getline(in, line))
      if (line.find("wall time") == std::string::npos && line.find(" s\n") == std::string::npos &&
          line.find("optimum by") == std::string::npos)
        out += line + "\n";
    return out;
  };
  EXPECT_EQ(no_time(text_report(a, "x")), no_time(text_report(b, "x")));
  // Another seed gives another history.
  const OptimizeResult c =
      optimize_design(single({{"simulation.replicates", 2}, {"simulation.seed", 99}}), s, ro);
  EXPECT_NE(strip(result_json(a, "x")), strip(result_json(c, "x")));
}

TEST(Optimize, TheConfirmationIsRecordedAndDecides) {
  // Two counts and the chaotic side of the single ball's clearance line, so that readings are
  // noisy and the search's lowest need not survive its extra seeds.
  const Design d = single({{"simulation.replicates", 2},
                           {"search.counts", json::array({1, 2})},
                           {"container.width", 0.030},
                           {"search.length", json::array({0.040, 0.052})}});
  SearchSpec s = read_search_spec(d);
  s.max_evals = 8;
  s.confirm_replicates = 2;
  s.confirm_candidates = 3;
  RunOptions ro;
  ro.clearance = false;
  ro.threads = 2;
  ro.amplitude = false;
  ro.curve = false;
  const OptimizeResult r = optimize_design(d, s, ro);
  ASSERT_TRUE(r.found);
  ASSERT_GE(r.confirmations.size(), 1u);
  ASSERT_LE(r.confirmations.size(), 3u);
  int chosen = 0;
  double lowest_before = 1e9;
  for (const HistoryEntry& h : r.history)
    if (h.phase == "search" && violations(r.design, s, h.point).empty())
      lowest_before = std::min(lowest_before, h.ratio);
  // The first candidate is the search's lowest reading, and every candidate's "before" is what
  // the search read: the history holds it as evaluated.
  EXPECT_EQ(r.confirmations.front().ratio_before, lowest_before);
  for (const Confirmation& c : r.confirmations) {
    const auto h = std::find_if(r.history.begin(), r.history.end(),
                                [&](const HistoryEntry& e) { return e.point == c.point; });
    ASSERT_NE(h, r.history.end());
    EXPECT_EQ(c.ratio_before, h->ratio);
    EXPECT_EQ(c.ratio_stderr_before, h->ratio_stderr);
    EXPECT_LE(c.ratio_before,
              lowest_before +
                  2 * std::hypot(c.ratio_stderr_before, r.confirmations.front().ratio_stderr_before) + 1e-15);
    EXPECT_GT(c.replicates, c.replicates_before) << "no replicate was added at the deciding sample";
    EXPECT_GE(c.ratio, r.best.eval.ratio) << "a confirmed candidate pooled below the optimum";
    if (c.chosen) {
      ++chosen;
      EXPECT_EQ(c.point, r.best.eval.point);
      EXPECT_EQ(c.ratio, r.best.eval.ratio);
      EXPECT_EQ(c.replicates, r.best.eval.replicates);
    }
  }
  EXPECT_EQ(chosen, 1);
  // Reported everywhere.
  const json j = result_json(r, "x");
  ASSERT_EQ(j["confirmation"].size(), r.confirmations.size());
  EXPECT_EQ(j["confirmation"][0]["ratio_before"].get<double>(), lowest_before);
  const std::string text = text_report(r, "x");
  EXPECT_NE(text.find(": the optimum"), std::string::npos) << text;
  EXPECT_NE(text.find("shared over 2 counts; N = 1: "), std::string::npos) << text;
  const fs::path md = fs::temp_directory_path() / fmt::format("pdamp-confirm-{}.md", getpid());
  write_markdown_report(r, md.string(), "x");
  std::stringstream ss;
  ss << std::ifstream(md).rdbuf();
  EXPECT_NE(ss.str().find("## How the optimum was chosen"), std::string::npos);
  EXPECT_NE(ss.str().find("**optimum**"), std::string::npos);
  // Where the lowest reading did not hold, the report says so, and names a runner-up within the noise.
  if (r.confirmations.size() >= 2) {
    OptimizeResult o = r;
    o.confirmations[0].chosen = false;
    o.confirmations[1].chosen = true;
    o.confirmations[0].ratio = o.confirmations[1].ratio + o.confirmations[1].ratio_stderr;
    write_markdown_report(o, md.string(), "x");
    std::stringstream so;
    so << std::ifstream(md).rdbuf();
    EXPECT_NE(
        so.str().find("The search's lowest reading, N = " + std::to_string(o.confirmations[0].point.count)),
        std::string::npos);
    EXPECT_NE(so.str().find("is within the noise of the optimum"), std::string::npos);
  }
  for (const char* pic : {"-response.svg", "-clearance.svg", "-convergence.svg", ".md"})
    fs::remove(fs::temp_directory_path() / fmt::format("pdamp-confirm-{}{}", getpid(), pic));
  // Without a confirmation step there is nothing to report.
  s.confirm_replicates = 0;
  const OptimizeResult n = optimize_design(d, s, ro);
  EXPECT_TRUE(n.confirmations.empty());
  EXPECT_TRUE(result_json(n, "x")["confirmation"].empty());
}

TEST(Report, MarkdownWithPictures) {
  const Design d = single();
  SearchSpec s = read_search_spec(d);
  s.max_evals = 5;
  s.robustness.max_evals = 2;
  s.curve_points = 5;
  RunOptions ro;
  ro.threads = 1;
  ro.amplitude = false;
  const OptimizeResult r = optimize_design(d, s, ro);
  const fs::path dir = fs::temp_directory_path() / fmt::format("pdamp-report-{}", getpid());
  fs::create_directories(dir);
  const std::string md = (dir / "design.md").string();
  const std::vector<std::string> files = write_markdown_report(r, md, "pdamp optimize single.json");
  std::ifstream in(md);
  std::stringstream ss;
  ss << in.rdbuf();
  const std::string text = ss.str();
  for (const char* want : {"## Optimum", "## Robustness", "## Convergence history", "## Reproduce",
                           "pdamp optimize single.json", "gap clearance", "\"algorithm\": \"cobyla\""})
    EXPECT_NE(text.find(want), std::string::npos) << want;
  const bool have_gnuplot = std::system("command -v gnuplot > /dev/null 2>&1") == 0;
  if (have_gnuplot) {
    EXPECT_EQ(files.size(), 4u);
    for (const char* pic : {"design-response.svg", "design-clearance.svg", "design-convergence.svg"}) {
      EXPECT_TRUE(fs::exists(dir / pic)) << pic;
      EXPECT_NE(text.find(std::string("](") + pic + ")"), std::string::npos) << pic;
    }
  }
  // What the particles do at the peak, from the sample that decides R: one ball without gravity
  // or friction has no partner and dissipates nothing by friction; its impacts are those of its
  // replicates' windows, and the three sinks share the whole dissipation.
  EXPECT_NE(text.find("## What the particles do at the peak"), std::string::npos);
  const FrequencyResult* top = deciding_sample(r.best.eval);
  ASSERT_NE(top, nullptr);
  const json at = result_json(r, "x")["best"]["at_peak"];
  EXPECT_EQ(at["frequency_hz"].get<double>(), r.best.eval.peak_frequency);
  EXPECT_EQ(at["replicates"].get<int>(), r.best.eval.replicates);
  // No early stop in this design: every replicate measures the whole window.
  EXPECT_EQ(at["window_periods"].get<double>(),
            r.best.eval.replicates * (d.simulation.periods - d.simulation.transient_periods));
  EXPECT_EQ(at["impacts"]["particle"].get<std::int64_t>(), 0);
  EXPECT_GT(at["impacts"]["useful"].get<std::int64_t>(), 0);
  std::int64_t useful = 0;
  for (const RunResult& run : top->replicates) useful += run.impacts.useful;
  EXPECT_EQ(at["impacts"]["useful"].get<std::int64_t>(), useful);
  EXPECT_EQ(at["dissipated_from_rest_j"]["friction"].get<double>(), 0.0);
  EXPECT_GT(at["dissipated_from_rest_j"]["contact_damping"].get<double>(), 0.0);
  EXPECT_GT(at["dissipated_from_rest_j"]["structure_damping"].get<double>(), 0.0);
  EXPECT_NEAR(at["useful_ratio"].get<double>() + at["harmful_ratio"].get<double>() +
                  static_cast<double>(at["impacts"]["other_wall"].get<std::int64_t>()) /
                      (useful + at["impacts"]["harmful"].get<std::int64_t>() +
                       at["impacts"]["other_wall"].get<std::int64_t>()),
              1.0, 1e-12);
  EXPECT_EQ(at["eme"].get<double>(), top->eme);
  // Nothing half-written is left behind.
  for (const auto& f : fs::directory_iterator(dir))
    EXPECT_EQ(f.path().string().find(".tmp"), std::string::npos);
  fs::remove_all(dir);
}

// ---------------------------------------------------------------------------------------------
// The command line

using Ran = pdamp::testing::CliResult;
Ran pdamp(const std::string& args) {
  return pdamp::testing::run_cli(args);
}

std::string design_file(const json& j, const std::string& name) {
  const std::string path = (fs::temp_directory_path() / fmt::format("{}-{}.json", name, getpid())).string();
  std::ofstream(path) << j.dump(2);
  return path;
}

TEST(OptimizeCli, OptimizeJsonHasTheRequiredKeys) {
  const std::string f = design_file(json::parse(kSingle), "single");
  const Ran r = pdamp(
      fmt::format("optimize {} --json --threads 1 --max-evals 4 --set search.robustness.max_evals=2", f));
  ASSERT_EQ(r.code, 0) << r.err;
  const json j = json::parse(r.out);
  for (const char* k : {"length_x", "count", "diameter", "density", "gap_clearance",
                        "gap_clearance_normalized", "ratio", "ratio_stderr"})
    EXPECT_TRUE(j["best"].contains(k)) << k;
  for (const char* k : {"tolerance", "clearance_low", "clearance_high", "margin", "margin_normalized"})
    EXPECT_TRUE(j["robustness"].contains(k)) << k;
  EXPECT_TRUE(j.contains("evaluations"));
  EXPECT_EQ(j["algorithm"], "cobyla");
  EXPECT_LE(j["history"].size(), 6u);
  EXPECT_TRUE(r.err.empty()) << "progress only on a terminal: " << r.err;
  fs::remove(f);
}

TEST(OptimizeCli, TradeJsonIsAnArrayWithMassRatios) {
  const std::string f = design_file(json::parse(kSingle), "single");
  const Ran r = pdamp(fmt::format(
      "trade {} --json --threads 1 --mass-ratios 0.06,0.03 --max-evals 3 --set search.robustness.max_evals=1 "
      "--set simulation.periods=40 --set simulation.transient_periods=20",
      f));
  ASSERT_EQ(r.code, 0) << r.err;
  const json j = json::parse(r.out);
  ASSERT_TRUE(j.is_array());
  ASSERT_EQ(j.size(), 2u);
  EXPECT_DOUBLE_EQ(j[0]["mass_ratio"].get<double>(), 0.03);  // ascending
  EXPECT_DOUBLE_EQ(j[1]["mass_ratio"].get<double>(), 0.06);
  for (const json& row : j) {
    EXPECT_TRUE(row["best"].contains("ratio"));
    EXPECT_TRUE(row["robustness"].contains("margin"));
    EXPECT_NEAR(row["best"]["mass_ratio"].get<double>(), row["mass_ratio"].get<double>(), 1e-9);
  }
  fs::remove(f);
}

TEST(OptimizeCli, BadSearchSettingsExitWithCode2AndOneLine) {
  json j = json::parse(kSingle);
  const std::string f = design_file(j, "single");
  struct Case {
    std::string args, want;
  };
  for (const Case& c :
       {Case{"--algorithm simplex", "--algorithm: unknown algorithm"},
        Case{"--set search.algorithm=simplex", "search.algorithm: unknown algorithm"},
        Case{"--set 'search.length=[0.05,0.03]'", "search.length: empty bounds"},
        Case{"--set search.mass_ratio=4", "search.mass_ratio: the particle mass cannot fit"},
        Case{"--set search.colour=1", "search.colour: unknown key"}, Case{"--max-evals 0", "--max-evals"}}) {
    const Ran r = pdamp(fmt::format("optimize {} {}", f, c.args));
    EXPECT_EQ(r.code, 2) << c.args << ": " << r.err;
    EXPECT_NE(r.err.find(c.want), std::string::npos) << c.args << ": " << r.err;
    EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
    if (c.args.find("--set") != std::string::npos) {
      EXPECT_NE(r.err.find(f), std::string::npos) << "names the file";
    }
  }
  const Ran t = pdamp(fmt::format("trade {} --mass-ratios 0.03,9", f));
  EXPECT_EQ(t.code, 2) << t.err;
  EXPECT_NE(t.err.find("search.mass_ratio"), std::string::npos) << t.err;
  fs::remove(f);
}

}  // namespace
// A one-seed sample's error is never below what the point's seeds' spread gives it: floor-5hz's
// optimum at 200 mm read 0.46 and 0.44 at 4.93 and 4.94 Hz on one seed each (batch errors
// 0.2 %), left below a top of 0.49 at 4.85 Hz as certain, while 16 seeds read 0.52 at 4.90 Hz.
TEST(PeakSearch, AOneSeedSampleIsAsUncertainAsTheSeedsAre) {
  auto sample = [](std::vector<double> sigma, double batch_se) {
    FrequencyResult f;
    for (double x : sigma) {
      RunResult r;
      r.sigma_x = x;
      r.sigma_x_stderr = batch_se;
      f.replicates.push_back(r);
      f.sigma_x += x / static_cast<double>(sigma.size());
    }
    f.sigma_x_stderr = batch_se / std::sqrt(static_cast<double>(sigma.size()));
    return f;
  };
  // Four seeds 10 % apart and two 2 % apart: their relative deviations pooled over 3 + 1 dof.
  const std::vector<FrequencyResult> s = {sample({0.9, 1.0, 1.0, 1.1}, 1e-3), sample({2.0, 2.04}, 1e-3),
                                          sample({1.5}, 1e-3)};
  const double spread = opt::seed_spread(s);
  const double dev = 0.02 / 2.02;  // each of the two about their mean 2.02
  EXPECT_NEAR(spread, std::sqrt((0.02 + 2 * dev * dev) / 4), 1e-12);
  EXPECT_NEAR(opt::seed_se(s[2], spread), 1.5 * spread, 1e-12);  // one seed: the spread, not 1e-3
  EXPECT_NEAR(opt::seed_se(s[0], spread), std::max(0.5e-3, spread / 2), 1e-12);
  // No sample of two seeds: nothing to pool, each keeps its own error.
  EXPECT_EQ(opt::seed_spread({sample({1.5}, 1e-3)}), 0.0);
  EXPECT_EQ(opt::seed_se(s[2], 0.0), 1e-3);
}

}  // namespace pdamp::opt
