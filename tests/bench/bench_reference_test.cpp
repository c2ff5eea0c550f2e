// `pdamp bench --make-reference --ref-frequencies`: a reference measured at given frequencies.
#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <numbers>
#include <thread>

#include "bench/bench.h"
#include "tests/cli_run.h"

namespace pdamp {
namespace {

using nlohmann::json;

TEST(BenchReference, GivenFrequenciesAreMeasuredExactlyWithoutASweep) {
  testing::ScratchDir dir("bench_reference");
  const auto r =
      testing::run_cli(fmt::format("bench --make-reference --scene single-nograv --reference-dir {} "
                                   "--ref-frequencies 11.24 11.2 --ref-seeds 2 "
                                   "--ref-periods 60 --ref-transient 20 --ref-no-half-step --threads 2",
                                   dir.path().string()));
  ASSERT_EQ(r.code, 0) << r.err;
  const json j = json::parse(testing::slurp_file(dir.path() / "single-nograv.json"));
  const json& pts = j.at("measure").at("points");
  ASSERT_EQ(pts.size(), 2u);  // no extension, no refinement
  EXPECT_DOUBLE_EQ(pts[0].at("frequency_hz").get<double>(), 11.2);
  EXPECT_DOUBLE_EQ(pts[1].at("frequency_hz").get<double>(), 11.24);
  EXPECT_TRUE(j.at("locate").at("points").empty());
  // R_ref is the larger of the two, and the command says how to make it again.
  const double top = std::max(pts[0].at("sigma_x").get<double>(), pts[1].at("sigma_x").get<double>());
  EXPECT_DOUBLE_EQ(j.at("sigma_res").get<double>(), top);
  EXPECT_NE(j.at("command").get<std::string>().find("--ref-frequencies 11.2 11.24"), std::string::npos);
}

TEST(BenchReference, RefusesARepeatedOrOutOfBandFrequencyAndWritesNothing) {
  testing::ScratchDir dir("bench_reference_bad");
  const auto twice = testing::run_cli(fmt::format(
      "bench --make-reference --scene single-nograv --reference-dir {} --ref-frequencies 11.2 11.2",
      dir.path().string()));
  EXPECT_EQ(twice.code, 2);
  EXPECT_NE(twice.err.find("--ref-frequencies"), std::string::npos) << twice.err;
  const auto outside = testing::run_cli(
      fmt::format("bench --make-reference --scene single-nograv --reference-dir {} --ref-frequencies 50",
                  dir.path().string()));
  EXPECT_NE(outside.code, 0);
  EXPECT_NE(outside.err.find("outside"), std::string::npos) << outside.err;
  EXPECT_FALSE(std::filesystem::exists(dir.path() / "single-nograv.json"));
}

TEST(BenchReference, PoolingMoreSeedsGivesTheMeanAndStandardErrorOfAllOfThem) {
  // Spread like fig9-200's seeds (about 4 % of sigma_x): the first three are known only by their
  // mean and standard error, as in a reference that records no per-seed values.
  const std::vector<double> all = {5.62e-3, 6.01e-3, 5.83e-3, 5.57e-3, 6.12e-3, 5.90e-3};
  const bench::Stat first = bench::stat_of({all.begin(), all.begin() + 3});
  bench::ReferencePoint p{9.75, first.mean, first.stderr_, 3, {}};
  const bench::ReferencePoint q = bench::pooled(p, {all.begin() + 3, all.end()});
  const bench::Stat whole = bench::stat_of(all);
  EXPECT_EQ(q.seeds, 6);
  EXPECT_NEAR(q.sigma_x, whole.mean, 1e-15 * whole.mean);
  EXPECT_NEAR(q.sigma_x_stderr, whole.stderr_, 1e-12 * whole.stderr_);
  EXPECT_EQ(q.values, std::vector<double>(all.begin() + 3, all.end()));
  // And once more: the values kept so far are the last seeds', in order.
  const bench::ReferencePoint r = bench::pooled(q, {5.75e-3});
  EXPECT_EQ(r.values, std::vector<double>({5.57e-3, 6.12e-3, 5.90e-3, 5.75e-3}));
  std::vector<double> seven = all;
  seven.push_back(5.75e-3);
  EXPECT_NEAR(r.sigma_x_stderr, bench::stat_of(seven).stderr_, 1e-12 * r.sigma_x_stderr);
  // One seed has no spread over seeds to pool (its stderr is a batch error): refused.
  EXPECT_THROW(bench::pooled({9.75, 5.8e-3, 1e-5, 1, {}}, {5.9e-3}), std::invalid_argument);
}

TEST(BenchReference, ExtendingByTwoSeedsIsMakingItWithTwoMore) {
  // Replicate k runs from the same seed whichever command runs it, so a reference of 2 seeds
  // extended by 2 is the reference of 4 seeds, to rounding.
  testing::ScratchDir two("bench_reference_two"), four("bench_reference_four");
  const std::string plan =
      "--scene single-nograv --ref-frequencies 11.24 11.2 --ref-periods 60 --ref-transient 20 "
      "--ref-no-half-step --threads 2";
  ASSERT_EQ(testing::run_cli(fmt::format("bench --make-reference {} --ref-seeds 2 --reference-dir {}", plan,
                                         two.path().string()))
                .code,
            0);
  ASSERT_EQ(testing::run_cli(fmt::format("bench --make-reference {} --ref-seeds 4 --reference-dir {}", plan,
                                         four.path().string()))
                .code,
            0);
  const auto r = testing::run_cli(
      fmt::format("bench --extend-reference 2 --scene single-nograv --reference-dir {} --threads 2",
                  two.path().string()));
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_FALSE(std::filesystem::exists(two.path() / "single-nograv.json.checkpoint"));
  const json a = json::parse(testing::slurp_file(two.path() / "single-nograv.json"));
  const json b = json::parse(testing::slurp_file(four.path() / "single-nograv.json"));
  const json &pa = a.at("measure").at("points"), &pb = b.at("measure").at("points");
  ASSERT_EQ(pa.size(), 2u);
  for (size_t i = 0; i < 2; ++i) {
    EXPECT_EQ(pa[i].at("seeds").get<int>(), 4);
    EXPECT_EQ(pa[i].at("sigma_x_of_the_last_seeds"), pb[i].at("sigma_x_of_the_last_seeds"));
    const double s = pb[i].at("sigma_x").get<double>(), se = pb[i].at("sigma_x_stderr").get<double>();
    EXPECT_NEAR(pa[i].at("sigma_x").get<double>(), s, 1e-14 * s);
    EXPECT_NEAR(pa[i].at("sigma_x_stderr").get<double>(), se, 1e-9 * se);
  }
  EXPECT_NEAR(a.at("ratio").get<double>(), b.at("ratio").get<double>(), 1e-14);
  EXPECT_EQ(a.at("measure").at("seeds").get<int>(), 4);
  ASSERT_EQ(a.at("extensions").size(), 1u);
  EXPECT_EQ(a["extensions"][0].at("seeds_per_point").get<int>(), 2);
  EXPECT_NE(a["extensions"][0].at("command").get<std::string>().find("--extend-reference 2"),
            std::string::npos);

  // A reference whose runs were made with other simulation settings than the scene now gives
  // (the physics fingerprint leaves them out) is not extended, and stays as it was.
  json edited = b;
  edited["measure"]["simulation"]["batches"] = 7;
  const std::string text = edited.dump(2);
  std::ofstream(four.path() / "single-nograv.json") << text;
  const auto refused = testing::run_cli(
      fmt::format("bench --extend-reference 1 --scene single-nograv --reference-dir {} --threads 2",
                  four.path().string()));
  EXPECT_EQ(refused.code, 2);
  EXPECT_NE(refused.err.find("simulation settings"), std::string::npos) << refused.err;
  EXPECT_EQ(testing::slurp_file(four.path() / "single-nograv.json"), text);
}

TEST(BenchReference, ExtendingAtOnePointAddsSeedsThereOnlyAndRefusesAFrequencyItDoesNotHave) {
  // 2 seeds at both points, extended by 2 at 11.24 Hz only: that point is the 4-seed reference's,
  // the other stays the 2-seed one's, and R_ref is read again from the pair.
  testing::ScratchDir two("bench_reference_at_two"), four("bench_reference_at_four");
  const std::string plan =
      "--scene single-nograv --ref-frequencies 11.24 11.2 --ref-periods 60 --ref-transient 20 "
      "--ref-no-half-step --threads 2";
  for (const auto& [dir, seeds] : {std::pair{&two, 2}, std::pair{&four, 4}})
    ASSERT_EQ(testing::run_cli(fmt::format("bench --make-reference {} --ref-seeds {} --reference-dir {}",
                                           plan, seeds, dir->path().string()))
                  .code,
              0);
  const std::filesystem::path file = two.path() / "single-nograv.json";
  const std::string before = testing::slurp_file(file);
  const auto bad =
      testing::run_cli(fmt::format("bench --extend-reference 2 --extend-at 11.24 11.3 --scene single-nograv "
                                   "--reference-dir {} --threads 2",
                                   two.path().string()));
  EXPECT_EQ(bad.code, 2);
  EXPECT_NE(bad.err.find("11.3 Hz is not one of the reference's points"), std::string::npos) << bad.err;
  EXPECT_EQ(testing::slurp_file(file), before);
  EXPECT_EQ(testing::run_cli("bench --extend-at 11.24 --scene single-nograv").code, 2);

  const auto r = testing::run_cli(fmt::format(
      "bench --extend-reference 2 --extend-at 11.24 --scene single-nograv --reference-dir {} --threads 2",
      two.path().string()));
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.out.find("seeds 11.2 Hz 2, 11.24 Hz 2 -> 4;"), std::string::npos) << r.out;
  const json a = json::parse(testing::slurp_file(file)), o = json::parse(before);
  const json b = json::parse(testing::slurp_file(four.path() / "single-nograv.json"));
  const json &pa = a.at("measure").at("points"), &pb = b.at("measure").at("points"),
             &po = o.at("measure").at("points");
  ASSERT_EQ(pa.size(), 2u);
  ASSERT_DOUBLE_EQ(pa[1].at("frequency_hz").get<double>(), 11.24);
  EXPECT_EQ(pa[1].at("seeds").get<int>(), 4);
  EXPECT_EQ(pa[1].at("sigma_x_of_the_last_seeds"), pb[1].at("sigma_x_of_the_last_seeds"));
  EXPECT_NEAR(pa[1].at("sigma_x").get<double>(), pb[1].at("sigma_x").get<double>(),
              1e-14 * pb[1].at("sigma_x").get<double>());
  EXPECT_EQ(pa[0], po[0]);                               // 11.2 Hz untouched
  EXPECT_EQ(a.at("measure").at("seeds").get<int>(), 2);  // the fewest at any point
  const double top = std::max(pa[0].at("sigma_x").get<double>(), pa[1].at("sigma_x").get<double>());
  EXPECT_DOUBLE_EQ(a.at("sigma_res").get<double>(), top);
  ASSERT_EQ(a.at("extensions").size(), 1u);
  const json& e = a["extensions"][0];
  EXPECT_EQ(e.at("seeds_per_point").get<int>(), 2);
  EXPECT_EQ(e.at("frequencies_hz"), json::array({11.24}));
  EXPECT_NE(e.at("command").get<std::string>().find("--extend-reference 2 --extend-at 11.24"),
            std::string::npos);
}

TEST(BenchReference, AnAddedPointIsMeasuredAsIfTheReferenceHadBeenMadeWithIt) {
  // A 2-seed reference at 11.2 Hz only, given 11.24 Hz with 3 seeds: that point is the one of a
  // reference made with 3 seeds at both (the same replicates and settings), 11.2 Hz is untouched,
  // and R_ref is read again from the pair.
  testing::ScratchDir one("bench_reference_add_one"), both("bench_reference_add_both");
  const std::string plan =
      "--scene single-nograv --ref-periods 60 --ref-transient 20 --ref-no-half-step --threads 2";
  ASSERT_EQ(testing::run_cli(fmt::format("bench --make-reference {} --ref-frequencies 11.2 --ref-seeds 2 "
                                         "--reference-dir {}",
                                         plan, one.path().string()))
                .code,
            0);
  ASSERT_EQ(testing::run_cli(fmt::format("bench --make-reference {} --ref-frequencies 11.2 11.24 "
                                         "--ref-seeds 3 --reference-dir {}",
                                         plan, both.path().string()))
                .code,
            0);
  const std::filesystem::path file = one.path() / "single-nograv.json";
  const std::string before = testing::slurp_file(file);
  const auto ext = [&](const std::string& args) {
    return testing::run_cli(fmt::format("bench {} --scene single-nograv --reference-dir {} --threads 2", args,
                                        one.path().string()));
  };
  // Refused, each naming what is wrong, the file as it was: a point it has, one outside the
  // band, one seed (no error over seeds), and --extend-at beside it.
  for (const auto& [args, says] :
       {std::pair<std::string, std::string>{"--extend-reference 3 --add-point 11.2",
                                            "11.2 Hz is already one"},
        {"--extend-reference 3 --add-point 99", "99 Hz is outside the scene's band"},
        {"--extend-reference 1 --add-point 11.24", "N >= 2"},
        {"--extend-reference 3 --add-point 11.24 --extend-at 11.2", "not with --extend-at"}}) {
    const auto r = ext(args);
    EXPECT_EQ(r.code, 2) << args;
    EXPECT_NE(r.err.find(says), std::string::npos) << args << ": " << r.err;
    EXPECT_EQ(testing::slurp_file(file), before) << args;
  }
  const auto r = ext("--extend-reference 3 --add-point 11.24");
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.out.find("seeds 11.2 Hz 2, 11.24 Hz 0 -> 3;"), std::string::npos) << r.out;
  const json a = json::parse(testing::slurp_file(file)), o = json::parse(before);
  const json b = json::parse(testing::slurp_file(both.path() / "single-nograv.json"));
  const json &pa = a.at("measure").at("points"), &pb = b.at("measure").at("points");
  ASSERT_EQ(pa.size(), 2u);
  EXPECT_EQ(pa[0], o.at("measure").at("points").at(0));  // 11.2 Hz untouched
  ASSERT_DOUBLE_EQ(pa[1].at("frequency_hz").get<double>(), 11.24);
  EXPECT_EQ(pa[1].at("seeds").get<int>(), 3);
  EXPECT_EQ(pa[1].at("sigma_x_of_the_last_seeds"), pb[1].at("sigma_x_of_the_last_seeds"));
  EXPECT_NEAR(pa[1].at("sigma_x").get<double>(), pb[1].at("sigma_x").get<double>(),
              1e-14 * pb[1].at("sigma_x").get<double>());
  EXPECT_NEAR(pa[1].at("sigma_x_stderr").get<double>(), pb[1].at("sigma_x_stderr").get<double>(),
              1e-9 * pb[1].at("sigma_x_stderr").get<double>());
  const bool upper = pa[1].at("sigma_x").get<double>() > pa[0].at("sigma_x").get<double>();
  EXPECT_DOUBLE_EQ(a.at("resonance_frequency_hz").get<double>(), upper ? 11.24 : 11.2);
  EXPECT_DOUBLE_EQ(a.at("sigma_res").get<double>(), pa[upper ? 1 : 0].at("sigma_x").get<double>());
  ASSERT_EQ(a.at("extensions").size(), 1u);
  EXPECT_EQ(a["extensions"][0].at("frequencies_hz"), json::array({11.24}));
  EXPECT_NE(
      a["extensions"][0].at("command").get<std::string>().find("--extend-reference 3 --add-point 11.24"),
      std::string::npos);
}

// The largest of noisy means reads high by what order statistics say: for k equal means with one
// standard error se, E[max] = m + c_k se with c_2 = 1 / sqrt(pi), c_3 = 3 / (2 sqrt(pi)) (the
// expected maxima of 2 and 3 standard normals); a point far below the top adds nothing.
TEST(BenchReference, TheLargestOfNoisyMeansReadsHighByTheirOrderStatistic) {
  const auto point = [](double m, double se) {
    bench::ReferencePoint p;
    p.sigma_x = m;
    p.sigma_x_stderr = se;
    p.seeds = 10;
    return p;
  };
  const double pi = std::numbers::pi;
  EXPECT_EQ(bench::top_selection_bias({point(2.0, 0.02)}), 0.0);
  EXPECT_NEAR(bench::top_selection_bias({point(2.0, 0.02), point(2.0, 0.02)}), 0.01 / std::sqrt(pi), 1e-9);
  EXPECT_NEAR(bench::top_selection_bias({point(2.0, 0.02), point(2.0, 0.02), point(2.0, 0.02)}),
              0.01 * 3 / (2 * std::sqrt(pi)), 1e-9);
  EXPECT_NEAR(bench::top_selection_bias({point(2.0, 0.02), point(1.0, 0.02)}), 0.0, 1e-12);
  // Unequal errors: max(X1, X2) for independent normals has E = m + sqrt(s1^2 + s2^2) / sqrt(2 pi)
  // when the means are equal (Clark 1961).
  EXPECT_NEAR(bench::top_selection_bias({point(2.0, 0.03), point(2.0, 0.04)}), 0.05 / std::sqrt(2 * pi) / 2.0,
              1e-9);
  // No standard error, no estimate.
  EXPECT_TRUE(std::isnan(bench::top_selection_bias({point(2.0, 0.02), point(2.0, 0.0)})));
}

TEST(BenchReference, ExtendingAMissingReferenceIsRefusedAndWritesNothing) {
  testing::ScratchDir dir("bench_reference_missing");
  const auto r = testing::run_cli(fmt::format(
      "bench --extend-reference 2 --scene single-nograv --reference-dir {}", dir.path().string()));
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("single-nograv.json"), std::string::npos) << r.err;
  EXPECT_TRUE(std::filesystem::is_empty(dir.path()));
  const auto unnamed = testing::run_cli("bench --extend-reference 2");
  EXPECT_EQ(unnamed.code, 2);
  EXPECT_NE(unnamed.err.find("--scene"), std::string::npos) << unnamed.err;
}

TEST(BenchPool, TwoRunsOnDisjointSeedsPoolToTheRunOnAllOfThem) {
  testing::ScratchDir dir("bench_pool");
  const auto run = [&](const std::string& args, const std::string& name) {
    const auto r =
        testing::run_cli("bench --scene single-nograv --solver default --threads 2 --json " + args);
    EXPECT_EQ(r.code, 0) << r.err;
    const std::filesystem::path p = dir.path() / name;
    std::ofstream(p) << r.out;
    return p.string();
  };
  const std::string a = run("--seeds 2", "a.json"), b = run("--seeds 2 --seed-base 3", "b.json"),
                    all = run("--seeds 4", "all.json");
  const auto pooled = testing::run_cli(fmt::format("bench --pool {} {} --json", a, b));
  ASSERT_EQ(pooled.code, 0) << pooled.err;
  const auto one = testing::run_cli(fmt::format("bench --pool {} --json", all));
  ASSERT_EQ(one.code, 0) << one.err;
  const json p = json::parse(pooled.out).at("scenes").at(0).at("rows").at(0);
  const json q = json::parse(one.out).at("scenes").at(0).at("rows").at(0);
  EXPECT_EQ(p.at("evaluations").size(), 4u);
  // Every seed's numbers are its own whichever run made them, so the statistics agree exactly;
  // only the timing differs (another run of the same work).
  for (const char* k : {"ratio", "sigma_res"}) {
    EXPECT_EQ(p.at(k).at("n").get<int>(), 4);
    EXPECT_DOUBLE_EQ(p.at(k).at("mean").get<double>(), q.at(k).at("mean").get<double>()) << k;
  }
  for (const char* k : {"ratio_error", "sigma_res_error"})
    EXPECT_DOUBLE_EQ(p.at(k).at("relative_error").get<double>(), q.at(k).at("relative_error").get<double>())
        << k;
  // ... and are those of the run on all four seeds as it printed them itself.
  const json live = json::parse(testing::slurp_file(all)).at("scenes").at(0).at("rows").at(0);
  for (const char* k : {"ratio", "sigma_res"}) {
    EXPECT_DOUBLE_EQ(p.at(k).at("mean").get<double>(), live.at(k).at("mean").get<double>()) << k;
    EXPECT_DOUBLE_EQ(p.at(k).at("stderr").get<double>(), live.at(k).at("stderr").get<double>()) << k;
  }
  for (const char* k : {"ratio_error", "sigma_res_error"}) {
    EXPECT_DOUBLE_EQ(p.at(k).at("relative_error").get<double>(),
                     live.at(k).at("relative_error").get<double>())
        << k;
    EXPECT_EQ(p.at(k).at("verdict"), live.at(k).at("verdict")) << k;
  }
  EXPECT_NE(p.at("note").get<std::string>().find("4 seeds pooled from a.json, b.json"), std::string::npos);
  // The same seeds twice would count one evaluation as two: refused, naming the seed.
  const auto twice = testing::run_cli(fmt::format("bench --pool {} {}", a, all));
  EXPECT_EQ(twice.code, 2);
  EXPECT_NE(twice.err.find("seed 1 is also in"), std::string::npos) << twice.err;
  EXPECT_TRUE(twice.out.empty());
  // Files on other thread counts pool: the errors from every seed, the wall times from the seeds
  // on the first file's count only (one thread's wall seconds are not two's), and the note says so.
  json one_thread = json::parse(testing::slurp_file(b));
  one_thread["threads"] = 1;
  for (json& e : one_thread["scenes"][0]["rows"][0]["evaluations"]) {
    e.erase("threads");        // as in files whose evaluations name no count: the file's count is theirs
    e["wall_seconds"] = 1e-6;  // would win the best rate and drag the mean, were it counted
  }
  const std::filesystem::path one_thread_path = dir.path() / "one-thread.json";
  std::ofstream(one_thread_path) << one_thread.dump();
  const auto threads_mixed =
      testing::run_cli(fmt::format("bench --pool {} {} --json", a, one_thread_path.string()));
  ASSERT_EQ(threads_mixed.code, 0) << threads_mixed.err;
  const json tm = json::parse(threads_mixed.out);
  const json& tm_row = tm.at("scenes").at(0).at("rows").at(0);
  EXPECT_EQ(tm.at("threads").get<int>(), 2);
  EXPECT_DOUBLE_EQ(tm_row.at("ratio").at("mean").get<double>(), live.at("ratio").at("mean").get<double>());
  const json a_evals =
      json::parse(testing::slurp_file(a)).at("scenes").at(0).at("rows").at(0).at("evaluations");
  EXPECT_DOUBLE_EQ(
      tm_row.at("seconds_mean").get<double>(),
      (a_evals[0].at("wall_seconds").get<double>() + a_evals[1].at("wall_seconds").get<double>()) / 2);
  const json a_row = json::parse(testing::run_cli(fmt::format("bench --pool {} --json", a)).out)
                         .at("scenes")
                         .at(0)
                         .at("rows")
                         .at(0);
  EXPECT_DOUBLE_EQ(tm_row.at("particle_steps_per_second").get<double>(),
                   a_row.at("particle_steps_per_second").get<double>());
  double cpu_all = 0;
  for (const json& e : a_evals) cpu_all += e.at("cpu_seconds").get<double>();
  for (const json& e : one_thread["scenes"][0]["rows"][0]["evaluations"])
    cpu_all += e.at("cpu_seconds").get<double>();
  EXPECT_NEAR(tm_row.at("cpu_seconds").get<double>(), cpu_all / 4, 1e-12 * cpu_all);
  EXPECT_NE(tm_row.at("note").get<std::string>().find("wall times from the 2 on 2 thread(s) only"),
            std::string::npos)
      << tm_row.at("note");
  EXPECT_EQ(tm_row.at("evaluations").at(2).at("threads").get<int>(), 1);
  // Runs made against another version of the reference may have run sigma_x at another of its
  // points (or at one it does not have). sigma_x is then compared over the largest group at one point the
  // reference measured; the others' values, made huge here, must not leak into it.
  const double f_res = live.at("sigma_res_frequency_hz").get<double>();
  const json ref = json::parse(
      testing::slurp_file(std::filesystem::path(PDAMP_SOURCE_DIR) / "bench/reference/single-nograv.json"));
  const double other_point = ref.at("measure").at("points").at(0).at("frequency_hz").get<double>();
  ASSERT_NE(other_point, f_res);
  json moved = json::parse(testing::slurp_file(b));
  json& moved_evals = moved["scenes"][0]["rows"][0]["evaluations"];
  moved_evals[0]["sigma_res_frequency_hz"] = other_point;
  moved_evals[0]["sigma_res"] = 1e9;
  const std::filesystem::path moved_path = dir.path() / "moved.json";
  std::ofstream(moved_path) << moved.dump();
  const auto at_two = testing::run_cli(fmt::format("bench --pool {} {} --json", a, moved_path.string()));
  ASSERT_EQ(at_two.code, 0) << at_two.err;
  const json mr = json::parse(at_two.out).at("scenes").at(0).at("rows").at(0);
  EXPECT_EQ(mr.at("sigma_res_seeds").get<int>(), 3);
  EXPECT_DOUBLE_EQ(mr.at("sigma_res_frequency_hz").get<double>(), f_res);
  EXPECT_EQ(mr.at("sigma_res").at("n").get<int>(), 3);
  const json& le = live.at("evaluations");
  EXPECT_NEAR(mr.at("sigma_res").at("mean").get<double>(),
              (le[0].at("sigma_res").get<double>() + le[1].at("sigma_res").get<double>() +
               le[3].at("sigma_res").get<double>()) /
                  3,
              1e-12 * le[0].at("sigma_res").get<double>());
  EXPECT_TRUE(mr.at("sigma_res_error").at("relative_error").is_number());
  EXPECT_NE(mr.at("note").get<std::string>().find(
                fmt::format("sigma_x from the 3 seeds that ran it at {:g} Hz (the other 1 at", f_res)),
            std::string::npos)
      << mr.at("note");
  // Runs that ran sigma_x only where the reference has no point (made before it existed): the
  // note says so, rather than naming no seeds at no frequency.
  json elsewhere = json::parse(testing::slurp_file(b));
  for (json& e : elsewhere["scenes"][0]["rows"][0]["evaluations"])
    e["sigma_res_frequency_hz"] = f_res + 0.123;
  const std::filesystem::path elsewhere_path = dir.path() / "elsewhere.json";
  std::ofstream(elsewhere_path) << elsewhere.dump();
  const auto none_at = testing::run_cli(fmt::format("bench --pool {} --json", elsewhere_path.string()));
  ASSERT_EQ(none_at.code, 0) << none_at.err;
  const json nr = json::parse(none_at.out).at("scenes").at(0).at("rows").at(0);
  EXPECT_EQ(nr.at("sigma_res_seeds").get<int>(), 0);
  EXPECT_FALSE(nr.at("sigma_res_error").at("relative_error").is_number());
  EXPECT_NE(
      nr.at("note").get<std::string>().find("no sigma_x error: none of its seeds ran it at a frequency the "
                                            "reference measured"),
      std::string::npos)
      << nr.at("note");
  // A configuration whose recorded settings are not this build's.
  json changed = json::parse(testing::slurp_file(b));
  changed["scenes"][0]["rows"][0]["settings"]["target_stderr"] = 0.02;
  const std::filesystem::path other_settings = dir.path() / "changed.json";
  std::ofstream(other_settings) << changed.dump();
  const auto mixed = testing::run_cli(fmt::format("bench --pool {} {}", a, other_settings.string()));
  EXPECT_EQ(mixed.code, 2);
  EXPECT_NE(mixed.err.find("other settings"), std::string::npos) << mixed.err;
  // A row an earlier build ran under another name and summary pools as this build's
  // configuration only when renamed, and then gives the statistics of the run on all four seeds.
  json old = json::parse(testing::slurp_file(b));
  old["scenes"][0]["rows"][0]["solver"] = "old-name";
  old["scenes"][0]["rows"][0]["summary"] = "what the old build called it";
  const std::filesystem::path old_path = dir.path() / "old.json";
  std::ofstream(old_path) << old.dump();
  const auto unrenamed = testing::run_cli(fmt::format("bench --pool {} {} --json", a, old_path.string()));
  ASSERT_EQ(unrenamed.code, 0) << unrenamed.err;
  EXPECT_EQ(json::parse(unrenamed.out).at("scenes").at(0).at("rows").size(), 2u);
  const auto renamed = testing::run_cli(
      fmt::format("bench --pool {} {} --pool-as old-name=default --json", a, old_path.string()));
  ASSERT_EQ(renamed.code, 0) << renamed.err;
  const json rows = json::parse(renamed.out).at("scenes").at(0).at("rows");
  ASSERT_EQ(rows.size(), 1u);
  EXPECT_DOUBLE_EQ(rows[0].at("ratio").at("mean").get<double>(), live.at("ratio").at("mean").get<double>());
  EXPECT_DOUBLE_EQ(rows[0].at("ratio").at("stderr").get<double>(),
                   live.at("ratio").at("stderr").get<double>());
  EXPECT_NE(rows[0].at("note").get<std::string>().find("old.json (ran as old-name)"), std::string::npos)
      << rows[0].at("note");
  // ... but not where the row recorded settings that are not the new name's.
  old["scenes"][0]["rows"][0]["settings"]["steps_per_contact"] = 25;
  std::ofstream(old_path) << old.dump();
  const auto unlike =
      testing::run_cli(fmt::format("bench --pool {} {} --pool-as old-name=default", a, old_path.string()));
  EXPECT_EQ(unlike.code, 2);
  EXPECT_NE(unlike.err.find("old-name has other settings than this build's default"), std::string::npos)
      << unlike.err;
  EXPECT_EQ(testing::run_cli(fmt::format("bench --pool {} --pool-as old-name=no-such", a)).code, 2);
  const auto misspelt = testing::run_cli(fmt::format("bench --pool {} --pool-as defualt=default", a));
  EXPECT_EQ(misspelt.code, 2);
  EXPECT_NE(misspelt.err.find("no file has a row defualt"), std::string::npos) << misspelt.err;
  // OLD = NEW renames only earlier versions (another summary): this build's rows pass as they are.
  const auto same =
      testing::run_cli(fmt::format("bench --pool {} {} --pool-as default=default --json", a, b));
  ASSERT_EQ(same.code, 0) << same.err;
  const json same_row = json::parse(same.out).at("scenes").at(0).at("rows").at(0);
  EXPECT_EQ(same_row.at("note").get<std::string>().find("renamed"), std::string::npos) << same_row.at("note");
  EXPECT_DOUBLE_EQ(same_row.at("ratio").at("mean").get<double>(), live.at("ratio").at("mean").get<double>());
  EXPECT_EQ(testing::run_cli("bench --pool-as old-name=default").code, 2);
  // Not bench output.
  const std::filesystem::path other = dir.path() / "design.json";
  std::ofstream(other) << R"({"structure": {}})";
  const auto wrong = testing::run_cli(fmt::format("bench --pool {}", other.string()));
  EXPECT_EQ(wrong.code, 2);
  EXPECT_NE(wrong.err.find("not the --json output of pdamp bench"), std::string::npos) << wrong.err;
}

// The verdict's rule. One seed has no spread of its own: however small or large its error
// against the reference's floor, it cannot show the error within the target or beyond it.
TEST(BenchError, OneSeedResolvesNeitherWayAndTwoCan) {
  bench::Stat one;
  one.n = 1;
  one.mean = 1.001;  // +0.1 %
  const bench::ErrorStat e1 = bench::error_of(one, 1.0, 0.001, 0.01);
  EXPECT_NEAR(e1.error, 0.001, 1e-12);
  EXPECT_NEAR(e1.floor, 0.001, 1e-12);  // the reference's alone
  EXPECT_EQ(e1.verdict, "ok?");
  bench::Stat two = one;
  two.n = 2;
  two.stderr_ = 0.001;
  const bench::ErrorStat e2 = bench::error_of(two, 1.0, 0.001, 0.01);
  EXPECT_NEAR(e2.floor, std::sqrt(2.0) * 0.001, 1e-12);
  EXPECT_EQ(e2.verdict, "ok");  // 0.1 % + 2 x 0.14 % <= 1 %
  two.stderr_ = 0.005;
  EXPECT_EQ(bench::error_of(two, 1.0, 0.001, 0.01).verdict, "ok?");  // 0.1 % + 2 x 0.51 % > 1 %
  // Beyond the target by more than the reference's noise: not resolved either, a seed may spread
  // that far (fig9-200: 2.2 % a seed).
  one.mean = 1.05;
  EXPECT_EQ(bench::error_of(one, 1.0, 0.001, 0.01).verdict, "FAIL?");
  two.mean = 1.05;
  EXPECT_EQ(bench::error_of(two, 1.0, 0.001, 0.01).verdict, "FAIL");  // 5 % - 2 x 0.51 % > 1 %
}

// A row that forces a skip (simulation.pair_search, skip_walls, skip_rotation) must cost more or
// less, never answer otherwise: on one particle without gravity the list finds no pair, skipping
// the wall tests of a particle out of reach changes nothing, and at zero friction (--set) the
// tangential stage adds zeros. The same seed gives the same R and sigma_x to the last bit.
TEST(BenchSkips, ARowWithASkipOffGivesTheDefaultsNumbers) {
  const auto r = testing::run_cli(
      "bench --scene single-nograv --set contact.friction=0 --solver default --solver default-walls-cull "
      "--solver default-pairs-list --solver default-rotation --seeds 1 --threads 2 --json");
  ASSERT_EQ(r.code, 0) << r.err;
  const json rows = json::parse(r.out).at("scenes").at(0).at("rows");
  ASSERT_EQ(rows.size(), 4u);
  const json& d = rows.at(0).at("evaluations").at(0);
  for (size_t k = 1; k < rows.size(); ++k) {
    const json& e = rows.at(k).at("evaluations").at(0);
    EXPECT_EQ(e.at("ratio").get<double>(), d.at("ratio").get<double>()) << rows.at(k).at("solver");
    EXPECT_EQ(e.at("sigma_res").get<double>(), d.at("sigma_res").get<double>()) << rows.at(k).at("solver");
    EXPECT_EQ(e.at("runs").get<int>(), d.at("runs").get<int>());
    EXPECT_EQ(e.at("particle_steps").get<double>(), d.at("particle_steps").get<double>());
  }
  // Recorded as settings, so that --pool keeps them apart from the default.
  EXPECT_EQ(rows.at(1).at("settings").at("walls"), "cull");
  EXPECT_EQ(rows.at(2).at("settings").at("pair_search"), "list");
  EXPECT_EQ(rows.at(3).at("settings").at("rotation"), true);
  EXPECT_FALSE(rows.at(0).at("settings").contains("pair_search"));
  // Run only when named: a plain bench leaves them out, and --list says so.
  const auto listed = testing::run_cli("bench --list");
  EXPECT_NE(
      listed.out.find("(simulation.pair_search brute): what the neighbour list buys a bed of 5 or more; one "
                      "particle a cavity has no pairs to test (run only when named)"),
      std::string::npos)
      << listed.out;
}

// A scaled row (the paper's way on a large scene) has no seeds to pool, but its cost is its
// measurement: the pooled table, the speed factors and the picture keep it, with its wall time
// only where it ran on the pool's thread count.
TEST(BenchPool, AScaledRowKeepsItsCost) {
  testing::ScratchDir dir("bench_pool_scaled");
  const auto run =
      testing::run_cli("bench --scene single-nograv --solver default --seeds 2 --threads 1 --json");
  ASSERT_EQ(run.code, 0) << run.err;
  json j = json::parse(run.out);
  json scaled = j["scenes"][0]["rows"][0];
  scaled["solver"] = "paper";
  scaled["summary"] = bench::find_solver("paper")->summary;
  scaled["settings"] = bench::solver_settings(*bench::find_solver("paper"));
  scaled["status"] = "scaled";
  scaled["note"] = "scaled: measured on 1 frequencies x 5 periods";
  scaled["evaluations"] = json::array();
  scaled["seconds"] = scaled["seconds_mean"] = 300.0;
  scaled["cpu_seconds"] = 290.0;
  scaled["particle_steps"] = 3e9;
  scaled["particle_steps_per_second"] = 1e7;
  j["scenes"][0]["rows"].push_back(scaled);
  const std::filesystem::path p = dir.path() / "with-paper.json";
  std::ofstream(p) << j.dump();
  const auto pooled = testing::run_cli(fmt::format("bench --pool {} --json", p.string()));
  ASSERT_EQ(pooled.code, 0) << pooled.err;
  const json rows = json::parse(pooled.out).at("scenes").at(0).at("rows");
  ASSERT_EQ(rows.size(), 2u);
  EXPECT_EQ(rows[1].at("status"), "scaled");
  EXPECT_DOUBLE_EQ(rows[1].at("seconds").get<double>(), 300.0);
  EXPECT_DOUBLE_EQ(rows[1].at("cpu_seconds").get<double>(), 290.0);
  EXPECT_DOUBLE_EQ(rows[1].at("particle_steps").get<double>(), 3e9);
  const auto table = testing::run_cli(fmt::format("bench --pool {}", p.string()));
  ASSERT_EQ(table.code, 0) << table.err;
  EXPECT_NE(table.out.find("single-nograv: default is"), std::string::npos) << table.out;
  EXPECT_NE(table.out.find("faster than paper"), std::string::npos) << table.out;
  EXPECT_NE(table.out.find("the latter scaled"), std::string::npos) << table.out;
  // On another thread count its wall time does not compare: CPU seconds only, and the note says so.
  const auto two = testing::run_cli(fmt::format("bench --pool {} --threads 2 --json", p.string()));
  ASSERT_EQ(two.code, 0) << two.err;
  const json row2 = json::parse(two.out).at("scenes").at(0).at("rows").at(1);
  EXPECT_TRUE(row2.at("seconds").is_null());
  EXPECT_DOUBLE_EQ(row2.at("cpu_seconds").get<double>(), 290.0);
  EXPECT_NE(row2.at("note").get<std::string>().find("no wall time: measured on 1 thread(s), not 2"),
            std::string::npos)
      << row2.at("note");
  // Whatever the files' order: a later skipped row, or a scaled one on another thread count, does
  // not replace a scaled row timed on the pool's threads.
  json later = j;
  later["threads"] = 2;
  later["scenes"][0]["rows"][0]["evaluations"] = json::array();  // its seeds are the first file's
  later["scenes"][0]["rows"][0]["status"] = "skipped";
  later["scenes"][0]["rows"][1]["seconds"] = 7.0;
  const std::filesystem::path q = dir.path() / "later.json";
  for (const char* status : {"skipped", "scaled"}) {
    later["scenes"][0]["rows"][1]["status"] = status;
    std::ofstream(q) << later.dump();
    const auto both = testing::run_cli(fmt::format("bench --pool {} {} --json", p.string(), q.string()));
    ASSERT_EQ(both.code, 0) << both.err;
    const json kept = json::parse(both.out).at("scenes").at(0).at("rows").at(1);
    EXPECT_EQ(kept.at("status"), "scaled") << status;
    EXPECT_DOUBLE_EQ(kept.at("seconds").get<double>(), 300.0) << status;
  }
}

// The stop tests' options: the shipped scenes' references, two threads, the stop flag.
std::string shipped_scenes() {
  return (std::filesystem::path(PDAMP_SOURCE_DIR) / "bench" / "scenes").string();
}
bench::Options stop_options(std::atomic<bool>& stop, int seeds) {
  bench::Options o;
  o.seeds = seeds;
  o.threads = 2;
  o.reference_dir = (std::filesystem::path(PDAMP_SOURCE_DIR) / "bench" / "reference").string();
  o.log.stop = &stop;
  return o;
}

// A stop keeps the seeds that finished: the stop flag set (as SIGINT sets it) once seed 2 of
// three has been reported, the bench returns seeds 1 and 2 summarised, marks the scene stopped,
// and starts no later scene; the seeds are those of an uninterrupted run.
TEST(BenchStop, AStoppedBenchReturnsTheSeedsThatFinished) {
  const std::string dir = shipped_scenes();
  const std::vector<bench::Scene> scenes = {bench::load_scene("single-nograv", dir),
                                            bench::load_scene("baseline-16", dir)};
  const std::vector<const bench::Solver*> list = {bench::find_solver("default")};
  std::atomic<bool> stop{false};
  bench::Options o = stop_options(stop, 3);
  o.log.line = [&](const std::string& m) {
    if (m.find("seed 2:") != std::string::npos) stop = true;
  };
  const std::vector<bench::SceneResult> r = bench::run_bench(scenes, list, o);
  ASSERT_EQ(r.size(), 1u);
  EXPECT_TRUE(r[0].stopped);
  ASSERT_EQ(r[0].rows.size(), 1u);
  const bench::Row& row = r[0].rows[0];
  EXPECT_EQ(row.status, "ok");
  ASSERT_EQ(row.evals.size(), 2u);
  EXPECT_EQ(row.ratio.n, 2);

  bench::Options whole = o;
  whole.seeds = 2;
  whole.log = {};
  const std::vector<bench::SceneResult> w = bench::run_bench({scenes[0]}, list, whole);
  ASSERT_EQ(w.size(), 1u);
  EXPECT_FALSE(w[0].stopped);
  for (size_t k = 0; k < 2; ++k) EXPECT_EQ(row.evals[k].ratio, w[0].rows[0].evals[k].ratio) << k;
  EXPECT_DOUBLE_EQ(row.ratio.mean, w[0].rows[0].ratio.mean);
}

// A stop that lands inside an evaluation abandons it: the stop flag set 0.2 s after seed 1 of
// baseline-16 was reported, while seed 2 (about 2 s of runs) is running, the bench returns seed 1
// alone, as an uninterrupted one-seed run gives it, and nothing of seed 2.
TEST(BenchStop, AStopInsideAnEvaluationDropsThatEvaluationAndKeepsTheOnesBefore) {
  const std::string dir = shipped_scenes();
  const std::vector<bench::Scene> scenes = {bench::load_scene("baseline-16", dir)};
  const std::vector<const bench::Solver*> list = {bench::find_solver("default")};
  std::atomic<bool> stop{false};
  std::atomic<bool> seed2_reported{false};
  std::jthread timer;
  bench::Options o = stop_options(stop, 3);
  o.log.line = [&](const std::string& m) {
    if (m.find("seed 2:") != std::string::npos) seed2_reported = true;
    if (m.find("seed 1:") != std::string::npos)
      timer = std::jthread([&] {
        std::this_thread::sleep_for(std::chrono::milliseconds(200));
        stop = true;
      });
  };
  const std::vector<bench::SceneResult> r = bench::run_bench(scenes, list, o);
  timer = {};  // joins
  ASSERT_FALSE(seed2_reported) << "seed 2 was reported: the stop inside it was not honoured (or it "
                                  "finished within 0.2 s, before the stop)";
  ASSERT_EQ(r.size(), 1u);
  EXPECT_TRUE(r[0].stopped);
  ASSERT_EQ(r[0].rows.size(), 1u);
  const bench::Row& row = r[0].rows[0];
  EXPECT_EQ(row.status, "ok");
  ASSERT_EQ(row.evals.size(), 1u);
  EXPECT_EQ(row.ratio.n, 1);
  EXPECT_NE(row.note.find("stopped after 1 of 3 seeds"), std::string::npos) << row.note;

  bench::Options whole = o;
  whole.seeds = 1;
  whole.log = {};
  const std::vector<bench::SceneResult> w = bench::run_bench(scenes, list, whole);
  ASSERT_EQ(w.size(), 1u);
  EXPECT_FALSE(w[0].stopped);
  EXPECT_EQ(row.evals[0].ratio, w[0].rows[0].evals[0].ratio);
  EXPECT_EQ(row.evals[0].sigma_res, w[0].rows[0].evals[0].sigma_res);
}

// A stop before a scaled configuration's measurement leaves it without a rate: it is reported
// skipped, with why, rather than scaled from nothing; the full configuration beside it, which has
// no seed either, is skipped the same way.
TEST(BenchStop, AStopInTheScaledStageLeavesNoScaledRowWithoutARate) {
  const std::string dir = shipped_scenes();
  const std::vector<bench::Scene> scenes = {bench::load_scene("baseline-16", dir)};
  const std::vector<const bench::Solver*> list = {bench::find_solver("paper"), bench::find_solver("default")};
  std::atomic<bool> stop{false};
  bench::Options o = stop_options(stop, 2);
  o.max_seconds = 1;  // the paper's way (fixed work, minutes) is scaled
  stop = true;        // as a SIGINT during the set-up
  const std::vector<bench::SceneResult> r = bench::run_bench(scenes, list, o);
  ASSERT_EQ(r.size(), 1u);
  EXPECT_TRUE(r[0].stopped);
  ASSERT_EQ(r[0].rows.size(), 2u);
  for (const bench::Row& row : r[0].rows) {
    EXPECT_EQ(row.status, "skipped") << row.solver;
    EXPECT_TRUE(row.evals.empty()) << row.solver;
    EXPECT_FALSE(row.rate > 0) << row.solver;
  }
  // Which is which: the paper's way was to be scaled, and says it stopped there.
  EXPECT_NE(r[0].rows[0].note.find("stopped before its scaled measurement finished"), std::string::npos)
      << r[0].rows[0].note;
  EXPECT_NE(r[0].rows[1].note.find("stopped before its first seed finished"), std::string::npos)
      << r[0].rows[1].note;
}

// The table says where the rows read R and whether the reference's top is bracketed: a top at the
// highest frequency measured may have a higher maximum beyond it.
TEST(BenchTable, SaysWhereRowsReadRAndWhenTheReferencesTopIsAtTheEdgeOfItsPoints) {
  bench::SceneResult s;
  s.scene.name = "edge";
  s.have_reference = true;
  const auto point = [](double f, double sigma) {
    bench::ReferencePoint p;
    p.frequency = f;
    p.sigma_x = sigma;
    p.sigma_x_stderr = 0.01 * sigma;
    p.seeds = 10;
    return p;
  };
  s.reference.points = {point(9.7, 1.0), point(9.8, 1.1)};
  s.reference.resonance_frequency = 9.8;
  bench::Row row;
  row.solver = "default";
  for (double f : {9.70, 9.74}) {
    bench::Evaluation e;
    e.peak_frequency = f;
    row.evals.push_back(e);
  }
  row.peak_frequency.n = 2;
  row.peak_frequency.mean = 9.72;
  row.peak_frequency.stderr_ = 0.02;
  row.peak_frequency_sd = 0.02 * std::sqrt(2.0);
  s.rows = {row};
  s.reference.points[1].seeds = 14;
  s.reference.seeds = 10;  // the fewest, as a reference file gives it
  const std::string edge = bench::table({s}, bench::Options{});
  EXPECT_NE(edge.find("10-14 seeds x"), std::string::npos) << edge;
  EXPECT_NE(edge.find("the top, 9.8 Hz, is the highest frequency measured"), std::string::npos) << edge;
  EXPECT_NE(edge.find("default: R read at 9.7200 +- 0.0200 Hz over the seeds (sd 0.0283 Hz); the reference's "
                      "top is at 9.8 Hz"),
            std::string::npos)
      << edge;
  s.reference.points.push_back(point(9.85, 1.05));  // now bracketed
  const std::string inside = bench::table({s}, bench::Options{});
  EXPECT_EQ(inside.find("is the highest frequency measured"), std::string::npos) << inside;
  s.reference.points = {point(9.8, 1.1), point(9.85, 1.0)};
  EXPECT_NE(bench::table({s}, bench::Options{}).find("is the lowest frequency measured"), std::string::npos);
}

}  // namespace
TEST(BenchReference, TheStepCheckSaysWhetherItSawTheChangeShrink) {
  // The check tells the step's error from chaos only where the change on halving shrinks as the
  // step falls. One ball at 11.4 Hz: it does over the first period (as in
  // bench/reference/single-nograv.json), and the text says so.
  const std::string plan =
      "--scene single-nograv --ref-frequencies 11.4 --ref-seeds 2 --ref-periods 20 --ref-transient 10 "
      "--ref-no-half-step --threads 2";
  const std::string shrinks = "shrinks as the step falls for every start";
  testing::ScratchDir four("bench_reference_step_four"), two("bench_reference_step_two");
  ASSERT_EQ(testing::run_cli(fmt::format("bench --make-reference {} --ref-integrator rk4 --reference-dir {}",
                                         plan, four.path().string()))
                .code,
            0);
  const json a = json::parse(testing::slurp_file(four.path() / "single-nograv.json"));
  const json& rows = a.at("convergence").at("rows");
  for (int i = 0; i + 2 < 4; ++i) {  // the rule the text claims (the default 4 resolutions), first start
    const double c0 = rows[i].at("change_on_halving_the_step").get<double>(),
                 c1 = rows[i + 1].at("change_on_halving_the_step").get<double>();
    EXPECT_TRUE(c1 <= 0.75 * c0 || c1 < 1e-5) << c0 << " -> " << c1;
  }
  EXPECT_NE(a.at("convergence").at("how").get<std::string>().find(shrinks), std::string::npos);
  EXPECT_EQ(a.at("steps_per_contact").get<double>(), 50);
  // Two resolutions measure a change but cannot show it shrink (the beds' references were made
  // so; a bed parts within a tenth of a period, and its change is then chaos at any step). The
  // choice is the same rule, the coarsest whose halving changes sigma_x by < 0.1 %, and the text
  // says the check did not establish it and that the half-step measurement, the test, was skipped.
  ASSERT_EQ(
      testing::run_cli(fmt::format("bench --make-reference {} --ref-resolutions 50 100 --ref-integrator rk4 "
                                   "--reference-dir {}",
                                   plan, two.path().string()))
          .code,
      0);
  const json b = json::parse(testing::slurp_file(two.path() / "single-nograv.json"));
  const std::string how = b.at("convergence").at("how").get<std::string>();
  EXPECT_EQ(how.find(shrinks), std::string::npos) << how;
  EXPECT_NE(how.find("with two resolutions the check cannot see the change shrink"), std::string::npos)
      << how;
  EXPECT_NE(
      how.find("does not establish the step's convergence (the half-step measurement, which is the test, "
               "was skipped)"),
      std::string::npos)
      << how;
  EXPECT_LT(b.at("convergence").at("rows")[0].at("change_on_halving_the_step").get<double>(), 1e-3);
  EXPECT_EQ(b.at("steps_per_contact").get<double>(), 50);
}

}  // namespace pdamp
