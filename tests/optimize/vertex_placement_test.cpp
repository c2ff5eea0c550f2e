// Where a large bed's vertex lands on a flat, noisy top (PeakSpec::vertex_screen), measured on a
// synthetic response so that thousands of evaluations cost a second: a Runner that answers every
// run with fig9-200's shape and seed spread instead of simulating it.
//
// The shape is a resonance top, sigma(f) = top / sqrt(1 + ((f - f0) / g)^2), with f0 = 9.781 Hz
// and g = 0.436 Hz: fig9-200's reference (bench/reference/fig9-200.json) has its weighted
// parabola's top at 9.781 Hz and falls 0.65 % at 0.05 Hz from it, 1.65 % at 9.70 Hz (the
// reference: 1.65 %) and 3.6 % at 9.90 Hz (4.2 %). Each run reads it times (1 + 0.034 z), z a
// standard normal drawn from the run's seed and frequency: 3.4 % is a 40-period window's spread
// over seeds there (12 seeds at 9.70 and 9.85 Hz, docs/benchmarks.md), and a seed is independent across
// frequencies (measured correlation -0.09). The batch-means error a run reports is 0.5 %, as a
// real run's is: far below the spread over seeds, which is what makes one run a poor flank.
#include <gtest/gtest.h>

#include <bit>
#include <cmath>
#include <random>

#include "exec/runner.h"
#include "optimize/objective.h"
#include "sim/design.h"
#include "sim/response.h"

namespace pdamp::opt {
namespace {

constexpr double kTopFrequency = 9.781, kWidth = 0.436, kSpread = 0.034;

double shape(double f, double top_frequency = kTopFrequency) {
  return 1 / std::sqrt(1 + std::pow((f - top_frequency) / kWidth, 2));
}

class FlatTop final : public Runner {
 public:
  explicit FlatTop(double top, double top_frequency = kTopFrequency) : top_(top), f0_(top_frequency) {}
  std::vector<RunResult> run(const std::vector<RunTask>& tasks, const std::atomic<bool>*,
                             const std::function<void(size_t, const RunResult&)>& done) override {
    std::vector<RunResult> out;
    for (size_t i = 0; i < tasks.size(); ++i) {
      const RunTask& t = tasks[i];
      std::mt19937_64 rng(t.seed() ^ std::bit_cast<std::uint64_t>(t.frequency));
      RunResult r;
      r.frequency = t.frequency;
      r.seed = t.seed();
      r.sigma_x = top_ * shape(t.frequency, f0_) * (1 + kSpread * std::normal_distribution<double>()(rng));
      r.sigma_x_stderr = 0.005 * r.sigma_x;
      r.window_periods = t.design->simulation.periods - t.design->simulation.transient_periods;
      r.dt = 1e-6;
      r.steps = 1;
      if (done) done(i, r);
      out.push_back(std::move(r));
    }
    return out;
  }
  int slots() const override { return 1; }

 private:
  double top_, f0_;
};

// One evaluation of a design on the fake runner, on its own seed: where R was read (the vertex,
// else the largest sample) and what it cost.
struct Reading {
  double at = 0, ratio = 0;
  int runs = 0;
  bool vertex = false, grid = false;
};
Reading read_on(Runner& runner, Design d, std::uint64_t seed, int vertex_screen = PeakSpec{}.vertex_screen) {
  d.simulation.seed = seed;
  ObjectiveOptions o;
  o.peak.method = PeakMethod::bracket;  // the bracket method's vertex
  o.runner = &runner;
  o.peak.vertex_screen = vertex_screen;
  Objective obj(d, o);
  const Evaluation& e = obj.evaluate({d.container.length, d.particles.count, d.particles.diameter,
                                      d.particles.density, d.excitation.amplitude});
  return {e.vertex > 0 ? e.vertex : e.peak_frequency, e.ratio, e.runs, e.vertex > 0, e.grid_fallback};
}

struct Placement {
  double loss = 0;                       // mean of 1 - shape(vertex): what the vertex's placement costs R
  double loss_max = 0;                   // the worst evaluation's
  double ratio_error = 0, ratio_se = 0;  // R over the true top, less 1: mean and its standard error
  double runs = 0;                       // mean runs per evaluation
  int unread = 0;                        // evaluations that read no vertex
};

Placement place(int vertex_screen, int trials) {
  const Design d = load_design(std::string(PDAMP_SOURCE_DIR) + "/bench/scenes/fig9-200.json");
  const BandPeak bare =
      sigma_x0_band_max(d.excitation.band_lo, d.excitation.band_hi, d.structure.natural_frequency,
                        d.structure.damping_ratio, d.excitation.amplitude);
  const double top = 0.0892 * bare.sigma;  // fig9-200's R, though only the shape matters
  FlatTop runner(top);
  Placement out;
  double sum = 0, sum2 = 0;
  for (int t = 0; t < trials; ++t) {
    const Reading r = read_on(runner, d, 1000 + static_cast<std::uint64_t>(t), vertex_screen);
    if (!r.vertex) ++out.unread;  // R is the largest sample: its frequency is where it was read
    const double loss = 1 - shape(r.at);
    out.loss += loss / trials;
    out.loss_max = std::max(out.loss_max, loss);
    const double err = r.ratio / (top / bare.sigma) - 1;
    sum += err, sum2 += err * err;
    out.runs += static_cast<double>(r.runs) / trials;
  }
  out.ratio_error = sum / trials;
  out.ratio_se = std::sqrt((sum2 / trials - out.ratio_error * out.ratio_error) / (trials - 1));
  return out;
}

// The default's vertex_screen (6) places the vertex within 0.3 % of the top on average (0.20 %
// over these 1000 evaluations; 4 seeds: 0.27 %, 12: 0.10 %, for 24, 31 and 52 runs, most of them
// screening runs); one seed a flank (vertex_screen 1, the top three as found) costs 1.4 %. On
// fig9-200 itself the one-seed placement read the vertex at 9.736 +- 0.008 Hz, sd 0.051 Hz,
// over 45 evaluations. R, read at the vertex with fresh seeds, is off by that loss and no more:
// its mean error is the loss within three standard errors.
TEST(VertexPlacement, ALargeBedsFlatTopIsPlacedFromAStepEitherSideWithSeveralSeeds) {
  const int trials = 1000;
  const Placement on = place(PeakSpec{}.vertex_screen, trials);
  const Placement off = place(1, trials);
  for (const auto& [n, q] : {std::pair(PeakSpec{}.vertex_screen, on), std::pair(1, off)})
    std::printf(
        "  vertex_screen %d: loss %.3f %% (worst %.2f %%), R error %+.3f %% +- %.3f %%, %.1f runs, "
        "%d of %d read no vertex\n",
        n, 100 * q.loss, 100 * q.loss_max, 100 * q.ratio_error, 100 * q.ratio_se, q.runs, q.unread, trials);
  EXPECT_LT(on.loss, 0.003);
  EXPECT_GT(off.loss, 3 * on.loss);
  EXPECT_LE(on.unread, trials / 100);
  EXPECT_NEAR(on.ratio_error, -on.loss, 3 * on.ratio_se);
  EXPECT_NEAR(off.ratio_error, -off.loss, 3 * off.ratio_se);
}

// A top within a step of the band's edge: the placement's three would leave the band, and it
// falls back to the top three as found (or R is the largest sample at the edge). Every
// evaluation ends inside the band, reading R within 3 % of the top's shape, at either edge.
TEST(VertexPlacement, ATopWithinAStepOfTheBandsEdgeIsPlacedFromTheSamplesInside) {
  const Design d = load_design(std::string(PDAMP_SOURCE_DIR) + "/bench/scenes/fig9-200.json");
  for (double f0 : {8.02, 8.06, 11.94, 11.98}) {
    FlatTop runner(1e-3, f0);
    for (int t = 0; t < 10; ++t) {
      const double at = read_on(runner, d, 2000 + static_cast<std::uint64_t>(t)).at;
      EXPECT_GE(at, d.excitation.band_lo);
      EXPECT_LE(at, d.excitation.band_hi);
      EXPECT_GT(shape(at, f0), 0.97) << f0 << " Hz, read at " << at;
    }
  }
}

// A top 0.12-0.2 Hz inside the band's edge, beyond the first step but within the bracket's
// doubling: from the hint at 10 Hz the bracket steps 0.2, 0.4, 0.8 Hz and then lands on the
// edge, which is then the largest sample although the top lies between it and its neighbour
// 0.5-0.7 Hz in. A search that stopped there would read R at the edge every time, where the
// shape's mean is 0.909-0.964 (R -3.3 % to -9.1 %, 200 evaluations each). The search halves
// the gap between the edge and its neighbour until it is within a step: the shape where R is
// read averages 0.982-0.990, R -0.6 % to -1.8 % (the rest is a seed's noise on a one-seed
// screening run, which can still leave the edge on top), for about 30 runs against the edge's
// 18. 13-22 % of them end on the grid: the halving packs one-seed samples onto the flat top,
// and their noise can read as a second peak (the cost of 9 runs, no bias).
TEST(VertexPlacement, ATopJustInsideTheBandsEdgeIsNotReadAtTheEdge) {
  const Design d = load_design(std::string(PDAMP_SOURCE_DIR) + "/bench/scenes/fig9-200.json");
  const BandPeak bare =
      sigma_x0_band_max(d.excitation.band_lo, d.excitation.band_hi, d.structure.natural_frequency,
                        d.structure.damping_ratio, d.excitation.amplitude);
  const double top = 1e-3;
  for (double f0 : {8.12, 8.2, 11.8, 11.88}) {
    FlatTop runner(top, f0);
    const int trials = 200;
    double shape_mean = 0, error_mean = 0, runs = 0;
    int grid = 0;
    for (int t = 0; t < trials; ++t) {
      const Reading r = read_on(runner, d, 3000 + static_cast<std::uint64_t>(t));
      shape_mean += shape(r.at, f0) / trials;
      error_mean += (r.ratio * bare.sigma / top - 1) / trials;
      runs += static_cast<double>(r.runs) / trials;
      grid += r.grid;
    }
    std::printf(
        "  top at %.2f Hz: shape where R is read %.4f, R error %+.2f %%, %.1f runs, %d of %d on the grid\n",
        f0, shape_mean, 100 * error_mean, runs, grid, trials);
    EXPECT_GT(shape_mean, 0.975) << f0 << " Hz";
    EXPECT_LT(std::fabs(error_mean), 0.025) << f0 << " Hz";
  }
}

}  // namespace
}  // namespace pdamp::opt
