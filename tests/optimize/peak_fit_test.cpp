// The band maximum read by a parabola through the top samples (optimize/peak_fit.h).
#include "optimize/peak_fit.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <vector>

#include "optimize/search_spec.h"
#include "sim/design.h"

namespace pdamp::opt {
namespace {

// A flat top like fig9-200's (its reference falls by 8 % from 9.77 to 9.60 Hz and by 6 % to
// 9.90 Hz): 1 - 3 (f - 9.77)^2, sampled where a peak search would put its samples.
double curve(double f) {
  return 1 - 3 * (f - 9.77) * (f - 9.77);
}
const std::vector<double> kFreq = {9.60, 9.65, 9.70, 9.75, 9.80, 9.85, 9.90};

TEST(PeakFit, RecoversAnExactParabolasVertex) {
  std::vector<PeakPoint> pts;
  for (double f : kFreq) pts.push_back({f, curve(f), 0.01});
  const PeakFit fit = fit_peak(pts, 0.1);
  ASSERT_TRUE(fit.used);
  EXPECT_EQ(fit.points, 5);  // 9.70-9.85 around the largest sample, 9.75... and 9.80's neighbours
  EXPECT_NEAR(fit.value, 1.0, 1e-12);
  EXPECT_NEAR(fit.frequency, 9.77, 1e-9);
  EXPECT_NEAR(fit.chi2_dof, 0, 1e-12);
}

TEST(PeakFit, AnUnbracketedTopIsLeftToTheLargestSample) {
  std::vector<PeakPoint> pts = {{9.6, 0.5, 0.01}, {9.7, 0.7, 0.01}, {9.8, 0.9, 0.01}};
  const PeakFit fit = fit_peak(pts, 0.2);
  EXPECT_FALSE(fit.used);
  EXPECT_EQ(fit.value, 0.9);
  EXPECT_EQ(fit.frequency, 9.8);
  // A neighbour farther than the half width does not count either.
  pts.push_back({10.2, 0.4, 0.01});
  EXPECT_FALSE(fit_peak(pts, 0.2).used);
  EXPECT_TRUE(fit_peak(pts, 0.5).used);
}

TEST(PeakFit, RemovesMostOfTheLargestSamplesUpwardBiasOnANoisyFlatTop) {
  // 3 % noise (the seed spread of fig9-200 over a 40-period window) on that top, where four
  // samples lie within 2 % of the maximum. Over 4000 draws the largest sample's mean bias is
  // 2.3 %; the fit's (five points, centred on the largest sample, so some of the selection
  // remains: measured 1.0 %) must be under half of it, and its stated error (the fit's, scaled
  // by its residuals) must be the scatter of the fitted values to within 30 %.
  std::mt19937_64 rng(5);
  std::normal_distribution<double> noise(0, 0.03);
  const int trials = 4000;
  double bias_max = 0, bias_fit = 0, sum = 0, sum2 = 0, se_sum = 0;
  int used = 0;
  for (int t = 0; t < trials; ++t) {
    std::vector<PeakPoint> pts;
    // The stated errors understate the scatter tenfold, as a dense bed's batch means do.
    for (double f : kFreq) pts.push_back({f, curve(f) * (1 + noise(rng)), 0.003});
    double top = 0;
    for (const PeakPoint& p : pts) top = std::max(top, p.value);
    bias_max += top - 1;
    const PeakFit fit = fit_peak(pts, 0.1);
    if (!fit.used) continue;
    ++used;
    bias_fit += fit.value - 1;
    sum += fit.value;
    sum2 += fit.value * fit.value;
    se_sum += fit.se;
  }
  bias_max /= trials;
  bias_fit /= used;
  EXPECT_GT(used, trials * 9 / 10);
  EXPECT_GT(bias_max, 0.02);
  EXPECT_LT(std::fabs(bias_fit), bias_max / 2) << "max " << bias_max << " fit " << bias_fit;
  const double sd = std::sqrt(sum2 / used - (sum / used) * (sum / used));
  EXPECT_NEAR(se_sum / used / sd, 1, 0.3);
}

TEST(PeakFit, InterpolatesASharpResonanceBetweenItsSamples) {
  // A lightly damped resonance (|H| of zeta = 0.008 at 11.4 Hz, the baseline's effective damping
  // at R = 0.5) sampled as a refined peak search leaves it: 0.023 Hz apart, the top between two
  // samples. The parabola must come closer to the true maximum than the largest sample.
  const double fn = 11.4, z = 0.008;
  auto h = [&](double f) {
    const double r = f / fn;
    return 1 / std::sqrt((1 - r * r) * (1 - r * r) + 4 * z * z * r * r);
  };
  const double peak_f = fn * std::sqrt(1 - 2 * z * z), top = h(peak_f);
  std::vector<PeakPoint> pts;
  double largest = 0;
  for (double f = peak_f - 0.0571; f < peak_f + 0.06; f += 0.0229) {
    pts.push_back({f, h(f), 1e-3 * top});
    largest = std::max(largest, h(f));
  }
  const PeakFit fit = fit_peak(pts, 0.01 * fn);
  ASSERT_TRUE(fit.used);
  EXPECT_LT(std::fabs(fit.value - top), top - largest);
  EXPECT_NEAR(fit.frequency, peak_f, 0.0229 / 2);
}

TEST(PeakFit, TheSearchSettingIsValidatedByName) {
  const nlohmann::json base = nlohmann::json::parse(R"({
    "structure": {"mass": 1, "natural_frequency": 10, "damping_ratio": 0.01},
    "excitation": {"amplitude": 1e-4},
    "container": {"length": 0.02, "width": 0.02, "height": 0.02},
    "particles": {"count": 1, "diameter": 0.005, "density": 7800},
    "contact": {"restitution": 0.75, "wall_stiffness": 1e5, "particle_stiffness": 1e5},
    "search": {"mass_ratio": 0.01, "length": [0.01, 0.03], "counts": [1], "peak": {"estimate": "fit"}}})");
  EXPECT_EQ(read_search_spec(design_from_json(base, "<t>")).peak.estimate, PeakEstimate::fit);
  nlohmann::json bad = base;
  bad["search"]["peak"]["estimate"] = "mean";
  try {
    read_search_spec(design_from_json(bad, "<t>"));
    FAIL() << "accepted estimate = mean";
  } catch (const DesignError& e) {
    EXPECT_NE(std::string(e.what()).find("search.peak.estimate"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace pdamp::opt
