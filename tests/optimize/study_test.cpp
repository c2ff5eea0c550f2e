// pdamp study (optimize/study.h): the --vary parser, the derived fields, CSV resume, the command
// line, and the cheapest claims of the paper's section 4 scaled far down, each asserting the
// direction of the effect with a margin larger than the standard errors involved.
#include "optimize/study.h"

#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <atomic>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <numbers>
#include <sstream>

#include "sim/response.h"
#include "tests/cli_run.h"

namespace {

namespace fs = std::filesystem;
using nlohmann::json;
using namespace pdamp;
using namespace pdamp::opt;

const fs::path& scratch() {
  static const pdamp::testing::ScratchDir dir("pdamp_study_test");
  return dir.path();
}

std::string slurp(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

// The paper's baseline structure (section 4) with a small, cheap damper.
const char* kTiny = R"({
  "name": "tiny",
  "structure":  { "mass": 0.573, "natural_frequency": 11.4, "damping_ratio": 0.02 },
  "excitation": { "amplitude": 2.69e-4 },
  "container":  { "length": 0.030, "width": 0.0476, "height": 0.050 },
  "particles":  { "count": 1, "diameter": 0.0156, "density": 7800 },
  "contact":    { "restitution": 0.75, "friction": 0.05, "wall_stiffness": 1.3e5, "particle_stiffness": 1.0e5 },
  "simulation": { "periods": 12, "transient_periods": 4, "seed": 3, "replicates": 1 },
  "search":     { "peak": { "max_points": 1, "guard": 0 } }
})";

Design tiny(const std::vector<Override>& ov = {}) {
  json j = json::parse(kTiny);
  apply_overrides(j, ov, "<tiny>");
  return design_from_json(j, "<tiny>");
}

FieldValues fixed(const std::string& name, double v) {
  FieldValues f;
  f.name = name;
  f.derived = derived_of(name);
  f.values = {v};
  return f;
}

// ---------------------------------------------------------------------------------------------
// The --vary parser.

TEST(Vary, RangeListSingleAndGeometric) {
  FieldValues r = parse_vary("clearance_normalized=1:3:5", false);
  EXPECT_EQ(r.name, "clearance_normalized");
  EXPECT_EQ(r.derived, Derived::clearance_normalized);
  ASSERT_EQ(r.values.size(), 5u);
  EXPECT_DOUBLE_EQ(r.values[0], 1.0);
  EXPECT_DOUBLE_EQ(r.values[2], 2.0);
  EXPECT_DOUBLE_EQ(r.values[4], 3.0);  // TO exactly, not FROM + 4 steps

  FieldValues l = parse_vary("contact.restitution=0.9,0.5,0.75", false);
  EXPECT_EQ(l.derived, Derived::none);
  EXPECT_EQ(l.values, (std::vector<double>{0.9, 0.5, 0.75}));  // kept in the order given

  EXPECT_EQ(parse_vary("excitation.amplitude=1e-4", false).values, std::vector<double>{1e-4});

  FieldValues g = parse_vary("structure.damping_ratio=0.001:0.1:3:log", false);
  ASSERT_EQ(g.values.size(), 3u);
  EXPECT_NEAR(g.values[1], 0.01, 1e-15);
  EXPECT_DOUBLE_EQ(g.values[2], 0.1);
}

TEST(Vary, IntegerFieldsAreRoundedAndRepeatsDropped) {
  FieldValues n = parse_vary("particles.count=1:4:7", true);
  EXPECT_TRUE(n.integer);
  EXPECT_EQ(n.values, (std::vector<double>{1, 2, 3, 4}));  // 1, 1.5, 2, ... rounded half away from zero
  EXPECT_TRUE(integer_path(tiny().raw, "particles.count"));
  EXPECT_TRUE(integer_path(tiny().raw, "simulation.replicates"));
  EXPECT_FALSE(integer_path(tiny().raw, "contact.restitution"));
}

TEST(Vary, BadSpecificationsAreRefused) {
  for (const char* bad : {"clearance_normalized", "=1:2:3", "x=", "x=1:2", "x=1:2:0", "x=1:2:2.5", "x=a,b",
                          "x=1:2:3:lin", "x=0:1:3:log", "x=1,1", "x=1:2:1", "x=nan", "x=1:inf:2"})
    EXPECT_THROW(parse_vary(bad, false), StudyError) << bad;
}

// ---------------------------------------------------------------------------------------------
// Derived fields.

TEST(Derived, ClearanceLengthDiameterWidthAgainstSigmaX0) {
  const Design d = tiny();
  const double s0 = sigma_x0_band_max(d.excitation.band_lo, d.excitation.band_hi, 11.4, 0.02, 2.69e-4).sigma;
  EXPECT_NEAR(sigma_x0_of_json(d.raw), s0, 1e-15);

  Study s = make_study(d, {fixed("diameter_normalized", 2.0), fixed("width_normalized", 12)},
                       {parse_vary("clearance_normalized=3", false)}, MassBy::density);
  const Design p = point_design(s, {3.0});
  EXPECT_NEAR(p.particles.diameter, 2 * s0, 1e-12);
  EXPECT_NEAR(p.container.length, 5 * s0, 1e-12);  // dx = d + 3 sigma_x0, from the final d
  EXPECT_NEAR(p.container.width, 12 * s0, 1e-12);
  EXPECT_NEAR(mass_ratio(p), mass_ratio(d), 1e-12);  // density followed d

  Study l = make_study(d, {}, {parse_vary("length_normalized=7", false)}, MassBy::none);
  EXPECT_NEAR(point_design(l, {7.0}).container.length, 7 * s0, 1e-12);
}

TEST(Derived, MassRatioByCountDiameterOrDensity) {
  const Design d = tiny({{"particles.count", 8}, {"particles.diameter", 0.006}});
  const double mu0 = mass_ratio(d);
  Study by_d = make_study(d, {}, {parse_vary("mass_ratio=0.05", false)}, MassBy::diameter);
  const Design a = point_design(by_d, {0.05});
  EXPECT_NEAR(mass_ratio(a), 0.05, 1e-12);
  EXPECT_EQ(a.particles.count, 8);
  EXPECT_EQ(a.particles.density, 7800);

  Study by_rho = make_study(d, {}, {parse_vary("mass_ratio=0.05", false)}, MassBy::density);
  const Design b = point_design(by_rho, {0.05});
  EXPECT_NEAR(mass_ratio(b), 0.05, 1e-12);
  EXPECT_EQ(b.particles.diameter, 0.006);

  // By count: the nearest whole number of the same particles.
  Study by_n = make_study(d, {}, {parse_vary("mass_ratio=0.05", false)}, MassBy::count);
  const Design c = point_design(by_n, {0.05});
  EXPECT_EQ(c.particles.count, static_cast<int>(std::lround(8 * 0.05 / mu0)));
  EXPECT_NEAR(mass_ratio(c), 0.05, 0.5 * mu0 / 8);

  // mass_by with no mass ratio assigned keeps the base design's while the count varies.
  Study keep = make_study(d, {}, {parse_vary("particles.count=2,32", true)}, MassBy::diameter);
  for (double n : {2.0, 32.0}) EXPECT_NEAR(mass_ratio(point_design(keep, {n})), mu0, 1e-12);
}

TEST(Derived, SigmaX0ScalesTheAmplitude) {
  const Design d = tiny();
  Study s = make_study(d, {}, {parse_vary("structure.damping_ratio=0.004,0.02", false)}, MassBy::none);
  s.fixed.push_back(fixed("sigma_x0", 0.004));
  for (double z : {0.004, 0.02}) {
    const Design p = point_design(s, {z});
    EXPECT_NEAR(
        sigma_x0_band_max(p.excitation.band_lo, p.excitation.band_hi, 11.4, z, p.excitation.amplitude).sigma,
        0.004, 1e-12);
  }
}

TEST(Derived, ConflictsAreRefused) {
  const Design d = tiny();
  auto v = [](const char* t, bool integer = false) { return parse_vary(t, integer); };
  EXPECT_THROW(make_study(d, {}, {v("mass_ratio=0.01,0.02")}, MassBy::none), StudyError);
  EXPECT_THROW(make_study(d, {}, {v("particles.count=1,2", true)}, MassBy::count), StudyError);
  EXPECT_THROW(make_study(d, {}, {v("diameter_normalized=1,2")}, MassBy::diameter), StudyError);
  EXPECT_THROW(
      make_study(d, {}, {v("clearance_normalized=1,2"), v("container.length=0.03,0.04")}, MassBy::none),
      StudyError);
  EXPECT_THROW(
      make_study(d, {fixed("clearance_normalized", 1)}, {v("clearance_normalized=1,2")}, MassBy::none),
      StudyError);
  EXPECT_THROW(make_study(d, {}, {v("a=1"), v("b=1"), v("c=1")}, MassBy::none), StudyError);
  EXPECT_THROW(make_study(d, {}, {}, MassBy::none), StudyError);
  // A path the design does not know fails up front, naming it.
  try {
    make_study(d, {}, {v("contact.restitutoin=0.5,0.6")}, MassBy::none);
    FAIL() << "no error";
  } catch (const DesignError& e) {
    EXPECT_NE(std::string(e.what()).find("contact.restitutoin"), std::string::npos) << e.what();
  }
}

TEST(Derived, PointsThatCannotBePlacedAreRefusedNotFatal) {
  Study s = make_study(tiny(), {}, {parse_vary("container.length=0.010,0.030", false)}, MassBy::none);
  EXPECT_FALSE(misfit_of_json(point_json(s, {0.010})).empty());  // d = 15.6 mm > dx
  EXPECT_TRUE(misfit_of_json(point_json(s, {0.030})).empty());
  StudyOptions o;
  o.threads = 1;
  const StudyResult r = run_study(s, o);
  ASSERT_EQ(r.points.size(), 2u);
  EXPECT_EQ(r.refused, 1);
  EXPECT_EQ(r.computed, 1);
  EXPECT_NE(r.points[0].refused.find("does not fit dx"), std::string::npos) << r.points[0].refused;
  EXPECT_GT(r.points[1].ratio, 0);
}

TEST(Derived, HashFollowsTheDesignAndSettingsNotTheGrid) {
  const Design d = tiny();
  auto study = [](const Design& base, const char* vary) {
    return make_study(base, {}, {parse_vary(vary, false)}, MassBy::none);
  };
  const std::string h = study_hash(study(d, "clearance_normalized=1,2"));
  EXPECT_EQ(h.size(), 16u);
  EXPECT_EQ(h, study_hash(study(d, "clearance_normalized=1,2,5")));  // another grid, same study
  EXPECT_NE(h, study_hash(study(tiny({{"simulation.seed", 4}}), "clearance_normalized=1,2")));
  EXPECT_NE(h, study_hash(study(tiny({{"search.peak.max_points", 3}}), "clearance_normalized=1,2")));
  EXPECT_NE(h, study_hash(study(d, "length_normalized=1,2")));
}

// ---------------------------------------------------------------------------------------------
// CSV: appended as points finish, resumed after a stop or a kill, foreign files refused.

Study resume_study(const Design& d) {
  return make_study(
      d, {},
      {parse_vary("clearance_normalized=0.5,2,4", false), parse_vary("contact.restitution=0.5,0.9", false)},
      MassBy::none);
}

TEST(Resume, StoppedThenKilledMidLineThenResumedGivesTheSameFile) {
  const Study s = resume_study(tiny());
  const fs::path full = scratch() / "full.csv", part = scratch() / "part.csv";
  const std::string checkpoint = part.string() + ".checkpoint";
  StudyOptions o;
  o.threads = 1;
  o.csv = full.string();
  const StudyResult straight = run_study(s, o);
  ASSERT_EQ(straight.computed, 6);
  const std::string expected = slurp(full);
  EXPECT_EQ(std::count(expected.begin(), expected.end(), '\n'), 7);
  EXPECT_EQ(expected.substr(0, expected.find('\n') + 1), csv_header(s));
  EXPECT_FALSE(fs::exists(full.string() + ".checkpoint")) << "removed once the CSV is written";

  // Stop after two points (the stop flag, as SIGINT sets it), then a kill in the middle of a line.
  std::atomic<bool> stop{false};
  o.csv = part.string();
  o.stop = &stop;
  o.progress = [&](const StudyProgress& p) {
    if (p.done >= 2) stop = true;
  };
  const StudyResult first = run_study(s, o);
  EXPECT_TRUE(first.stopped);
  EXPECT_EQ(first.computed, 2);
  EXPECT_FALSE(fs::exists(part)) << "a stopped study writes no CSV";
  ASSERT_TRUE(fs::exists(checkpoint));
  const std::string kept = slurp(checkpoint);
  const long lines = std::count(kept.begin(), kept.end(), '\n');
  EXPECT_GE(lines, 3);  // the header and at least the two points' runs, flushed
  {
    std::ofstream app(checkpoint, std::ios::app | std::ios::binary);
    app << "{\"key\":\"0123\",\"res";  // a line cut short
  }
  stop = false;
  o.progress = {};
  o.resume = true;
  const StudyResult second = run_study(s, o);
  EXPECT_FALSE(second.stopped);
  EXPECT_EQ(second.computed, 6);
  EXPECT_EQ(second.reused_runs, lines - 1) << "every finished run is answered from the checkpoint";
  EXPECT_EQ(slurp(part), expected);
  for (size_t i = 0; i < straight.points.size(); ++i)
    EXPECT_EQ(second.points[i].ratio, straight.points[i].ratio) << i;
  EXPECT_FALSE(fs::exists(checkpoint));
}

TEST(Resume, ACheckpointOfAnotherDesignOrStudyIsRefused) {
  const fs::path csv = scratch() / "foreign.csv";
  const std::string checkpoint = csv.string() + ".checkpoint";
  std::atomic<bool> stop{false};
  StudyOptions o;
  o.threads = 1;
  o.csv = csv.string();
  o.stop = &stop;
  o.progress = [&](const StudyProgress&) { stop = true; };
  Study one = make_study(tiny(), {}, {parse_vary("clearance_normalized=2,3", false)}, MassBy::none);
  ASSERT_TRUE(run_study(one, o).stopped);
  const std::string before = slurp(checkpoint);
  o.resume = true;
  o.progress = {};
  stop = false;
  Study other_seed = make_study(tiny({{"simulation.seed", 9}}), {},
                                {parse_vary("clearance_normalized=2,3", false)}, MassBy::none);
  try {
    run_study(other_seed, o);
    FAIL() << "no error";
  } catch (const StudyError& e) {
    EXPECT_NE(std::string(e.what()).find("another design or other settings"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find(checkpoint), std::string::npos) << e.what();
  }
  Study other_fixed = make_study(tiny(), {parse_vary("diameter_normalized=2", false)},
                                 {parse_vary("clearance_normalized=2,3", false)}, MassBy::none);
  EXPECT_THROW(run_study(other_fixed, o), StudyError);
  EXPECT_EQ(slurp(checkpoint), before);  // a refused resume leaves the file alone
  EXPECT_FALSE(fs::exists(csv));
}

// ---------------------------------------------------------------------------------------------
// The command line.

using Result = pdamp::testing::CliResult;
Result pdamp(const std::string& args) {
  return pdamp::testing::run_cli(args);
}

TEST(StudyCliThreads, JsonCsvPictureAndStudyFile) {
  const fs::path design = scratch() / "tiny.json", csv = scratch() / "cli.csv", svg = scratch() / "cli.svg";
  std::ofstream(design) << kTiny;
  const Result r = pdamp("study " + design.string() +
                         " --vary clearance_normalized=1,3 --vary contact.restitution=0.5,0.9 --json --csv " +
                         csv.string() + " --plot " + svg.string() + " --threads 2");
  ASSERT_EQ(r.code, 0) << r.err;
  const json j = json::parse(r.out);
  ASSERT_EQ(j["points"].size(), 4u);
  for (const char* k :
       {"ratio", "ratio_stderr", "eme", "useful_ratio", "harmful_ratio", "filling_ratio", "mass_ratio",
        "clearance_normalized_actual", "clearance_normalized", "contact.restitution"})
    EXPECT_TRUE(j["points"][0].contains(k)) << k;
  EXPECT_EQ(j["design_hash"].get<std::string>().size(), 16u);
  const std::string rows = slurp(csv);
  EXPECT_EQ(std::count(rows.begin(), rows.end(), '\n'), 5);
  if (std::system("command -v gnuplot >/dev/null 2>&1") == 0) {
    EXPECT_TRUE(fs::exists(svg));
    EXPECT_NE(slurp(svg).find("<svg"), std::string::npos);
  }

  // A study file: the design relative to it, its --set (a derived one too) and --vary.
  const fs::path study = scratch() / "s.json";
  std::ofstream(study) << R"({"figure": "test", "design": "tiny.json", "set": ["diameter_normalized=1.5"],
                              "vary": ["clearance_normalized=2"], "mass_by": "density"})";
  const Result f = pdamp("study " + study.string() + " --json");
  ASSERT_EQ(f.code, 0) << f.err;
  const json fj = json::parse(f.out);
  EXPECT_NEAR(fj["points"][0]["diameter_normalized"].get<double>(), 1.5, 1e-9);
}

TEST(StudyCli, BadInputExitsWithCode2AndOneLine) {
  const fs::path design = scratch() / "tiny2.json";
  std::ofstream(design) << kTiny;
  for (const std::string& args :
       {std::string("--vary clearance_normalized=1:2"), std::string(""),
        std::string("--vary mass_ratio=0.01,0.02"), std::string("--vary clearance_normalized=1 --resume"),
        std::string("--vary contact.restitutoin=0.5"),
        std::string("--vary clearance_normalized=1 --mass-by weight")}) {
    const Result r = pdamp("study " + design.string() + " " + args);
    EXPECT_EQ(r.code, 2) << args << ": " << r.err;
    EXPECT_TRUE(r.out.empty()) << args;
    EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << args << ": " << r.err;
  }
}

// ---------------------------------------------------------------------------------------------
// The paper's claims, scaled far down: 4 steel balls at the paper's mu = 0.027 on the baseline
// structure, zeta = 0.02 so that a 25-period transient is enough (the bare structure reads
// 0.96 of its steady state after it), a 15-period window, 2 or 3 seeds, a 3-frequency peak
// search. Measured on this design (R +- its standard error): clearance 0.5 / 3 / 15 sigma_x0:
// 0.92 +- 0.002 / 0.71 +- 0.005 / 0.93 +- 0.04; two nominally equal designs (the amplitude given
// directly or through sigma_x0) differed by 0.03, more than their standard errors, so every
// assertion also needs that much: kNoise. The window is the paper's fixed one (settle_periods
// 0), the method the claims were made with: settled, the middle clearance locks into a periodic
// regime with as many harmful impacts as useful ones (EME 0.000, R 0.76 +- 0.0001), so the EME
// half of the Figure 14 claim does not hold on this scene's settled response.
const char* kClaims = R"({
  "name": "claims",
  "structure":  { "mass": 0.573, "natural_frequency": 11.4, "damping_ratio": 0.02 },
  "excitation": { "amplitude": 2.6893e-4 },
  "container":  { "length": 0.030, "width": 0.0476, "height": 0.060 },
  "particles":  { "count": 4, "diameter": 0.0098, "density": 7800 },
  "contact":    { "restitution": 0.75, "friction": 0.05, "wall_stiffness": 1.3e5, "particle_stiffness": 1.0e5 },
  "simulation": { "periods": 40, "transient_periods": 25, "seed": 1, "replicates": 2, "settle_periods": 0 },
  "search":     { "peak": { "max_points": 3, "step": 0.02, "guard": 0 } }
})";
constexpr double kNoise = 0.03;

StudyResult claim_study(const std::vector<Override>& ov, std::vector<FieldValues> fixed_fields,
                        std::vector<std::string> vary, MassBy mass_by = MassBy::none) {
  json j = json::parse(kClaims);
  apply_overrides(j, ov, "<claims>");
  const Design d = design_from_json(j, "<claims>");
  std::vector<FieldValues> axes;
  for (const std::string& v : vary)
    axes.push_back(parse_vary(v, integer_path(d.raw, v.substr(0, v.find('=')))));
  return run_study(make_study(d, std::move(fixed_fields), std::move(axes), mass_by), StudyOptions{});
}

// `worse` has the higher R by more than twice the combined standard error and more than kNoise.
void expect_higher(const PointResult& worse, const PointResult& better, const std::string& what) {
  const double gap = worse.ratio - better.ratio;
  const double se = std::hypot(worse.ratio_stderr, better.ratio_stderr);
  EXPECT_GT(gap, std::max(2 * se, kNoise))
      << what << ": R " << worse.ratio << " +- " << worse.ratio_stderr << " should be above " << better.ratio
      << " +- " << better.ratio_stderr;
}

// Paper Fig. 14 (section 4.2), and Fig. 11(e-h): R has a minimum in the gap clearance, and the
// point with the lowest R has the highest EME.
TEST(PaperClaimsSlow, RHasAMinimumInTheClearanceWhereEmeIsHighest) {
  const StudyResult r = claim_study({}, {}, {"clearance_normalized=0.5,3,15"});
  ASSERT_EQ(r.points.size(), 3u);
  expect_higher(r.points[0], r.points[1], "small container against the middle one");
  expect_higher(r.points[2], r.points[1], "large container against the middle one");
  EXPECT_GT(r.points[1].eme, r.points[0].eme);
  EXPECT_GT(r.points[1].eme, r.points[2].eme);
}

// Fig. 15 (section 4.3): a higher mass ratio (more of the same balls) lowers R.
TEST(PaperClaimsSlow, HigherMassRatioLowersR) {
  const StudyResult r =
      claim_study({}, {fixed("clearance_normalized", 3)}, {"mass_ratio=0.0135,0.054"}, MassBy::count);
  ASSERT_EQ(r.points.size(), 2u);
  EXPECT_EQ(r.points[0].count, 2);
  EXPECT_EQ(r.points[1].count, 8);
  expect_higher(r.points[0], r.points[1], "mu = 0.0135 against 0.054");
}

// Fig. 18 (section 4.6): less structural damping, larger reduction (the bare response held).
TEST(PaperClaimsSlow, LessStructuralDampingLowersR) {
  const StudyResult r = claim_study({}, {fixed("clearance_normalized", 3), fixed("sigma_x0", 0.0047589)},
                                    {"structure.damping_ratio=0.02,0.05"});
  ASSERT_EQ(r.points.size(), 2u);
  expect_higher(r.points[1], r.points[0], "zeta = 0.05 against 0.02");
}

// Fig. 17 (section 4.5): a higher e is worse in a small container and better in a large one.
TEST(PaperClaimsSlow, HigherRestitutionWorseInSmallBetterInLargeContainers) {
  const StudyResult r = claim_study({}, {}, {"clearance_normalized=0.5,15", "contact.restitution=0.3,0.95"});
  ASSERT_EQ(r.points.size(), 4u);  // (0.5, 0.3), (15, 0.3), (0.5, 0.95), (15, 0.95)
  expect_higher(r.points[2], r.points[0], "small container: e = 0.95 against 0.3");
  expect_higher(r.points[1], r.points[3], "large container: e = 0.3 against 0.95");
}

// Fig. 20 (section 4.8): large friction is detrimental at a low filling ratio (0.018 here).
TEST(PaperClaimsSlow, FrictionIsDetrimentalAtLowFilling) {
  const StudyResult r = claim_study({{"simulation.replicates", 3}}, {fixed("clearance_normalized", 6)},
                                    {"contact.friction=0.05,1.0"});
  ASSERT_EQ(r.points.size(), 2u);
  EXPECT_LT(r.points[0].filling_ratio, 0.02);
  expect_higher(r.points[1], r.points[0], "mu_s = 1 against 0.05");
}

}  // namespace
