// Scratch: does a run started from a neighbouring frequency's end state need less transient?
#include <cstdio>
#include <cmath>
#include <vector>
#include "sim/design.h"
#include "sim/integrate.h"
#include "sim/model.h"
#include "sim/run.h"
using namespace pdamp;
int main(int argc, char** argv) {
  const double f1 = atof(argv[1]), f2 = atof(argv[2]);
  const int seeds = atoi(argv[3]);
  Design d = load_design("bench/baseline-16.json");
  d.simulation.integrator = Integrator::verlet;
  auto model = [&](double f, double T, double W) {
    Design e = d; e.simulation.transient_periods = T; e.simulation.periods = T + W; return compile_model(e, f); };
  const std::vector<double> Ts = {0, 5, 10, 20, 30};
  std::vector<double> sum(Ts.size() + 1, 0), sum2(Ts.size() + 1, 0);
  for (int sd = 1; sd <= seeds; ++sd) {
    const std::uint64_t seed = replicate_seed(1000 + sd, 0);
    Model m1 = model(f1, 50, 40);
    State end;
    RunControl c;
    c.watchers.push_back({m1.total_steps, [&](const Model& m, const State& s) { end = s; leapfrog_end(m, end); }});
    run_one(m1, seed, c);
    std::vector<double> row;
    for (size_t i = 0; i < Ts.size(); ++i) {
      Model m2 = model(f2, Ts[i], 40);
      State s = end;
      s.t = end.t * f1 / f2;  // the excitation's phase carries over
      s.step = 0;
      RunResult r = run_from(m2, s, seed);
      row.push_back(r.sigma_x);
    }
    row.push_back(run_one(model(f2, 50, 40), seed).sigma_x);
    for (size_t i = 0; i < row.size(); ++i) sum[i] += row[i], sum2[i] += row[i] * row[i];
    printf("seed %d:", sd); for (double v : row) printf(" %.5f", v * 1e3); printf("\n"); fflush(stdout);
  }
  const double ref = 2.3864e-3;
  for (size_t i = 0; i <= Ts.size(); ++i) {
    const double mean = sum[i] / seeds, var = (sum2[i] - seeds * mean * mean) / (seeds - 1);
    printf("%s %4.0f: sigma %.5f mm +- %.5f  vs ref %+.2f %% +- %.2f\n", i < Ts.size() ? "warm" : "rest",
           i < Ts.size() ? Ts[i] : 50.0, mean * 1e3, 1e3 * std::sqrt(var / seeds), 100 * (mean / ref - 1),
           100 * std::sqrt(var / seeds) / ref);
  }
}
