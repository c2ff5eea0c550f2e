// `pdamp bench --make-reference --ref-frequencies`: a reference measured at given frequencies.
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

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

}  // namespace
}  // namespace pdamp
