// Fuzz target: a design, read and validated as `pdamp simulate` reads it, then simulated at
// the bare structure's band peak (simulate's default frequency) when the run is short: at
// most 100 particles, 2 replicates and 5e4 particle-steps (inputs beyond that budget stop after
// validation, so the fuzzer spends its time in runs, not in waiting). The outputs the CLI
// prints must all be finite; a SimulationError other than the overlap guard is a finding
// (validation let a design through that cannot run).
#include "exec/limits.h"
#include "sim/model.h"
#include "sim/response.h"
#include "tests/fuzz/fuzz_common.h"

namespace {

using namespace pdamp;

void simulate(const Design& d) {
  fuzz::check_validated(d);
  const BandPeak peak =
      sigma_x0_band_max(d.excitation.band_lo, d.excitation.band_hi, d.structure.natural_frequency,
                        d.structure.damping_ratio, d.excitation.amplitude);
  fuzz::check_finite(peak.frequency, "band peak frequency");
  fuzz::check_finite(peak.sigma, "band peak sigma_x0");
  const double f = std::min(std::max(peak.frequency, d.excitation.band_lo), d.excitation.band_hi);
  const RunEstimate e = estimate_run(d, {f}, 1);
  if (e.particles > 100 || d.simulation.replicates > 2 || e.particle_steps > 5e4) return;
  ParallelOptions po;
  po.threads = 1;
  const FrequencyResult fr = cli::naming_design(d, [&] { return run_frequencies(d, {f}, po)[0]; });
  for (double x : {fr.sigma_x, fr.sigma_x_stderr, fr.sigma_x0, fr.eme, fr.energy_balance_error,
                   fr.max_overlap, fr.impacts.j_useful, fr.impacts.j_harmful})
    fuzz::check_finite(x, "result");
  if (fr.sigma_x0 > 0) fuzz::check_finite(fr.sigma_x / fr.sigma_x0, "ratio");
  for (const RunResult& r : fr.replicates) {
    for (double x : {r.energy.base_work, r.energy.structure_damping, r.energy.contact_damping,
                     r.energy.friction, r.energy.stored_change, r.energy.closing_error(), r.window_periods})
      fuzz::check_finite(x, "replicate result");
    // A run that measured nothing reports sigma_x = 0, which reads as a perfect damper.
    if (r.steps <= 0 || !(r.window_periods > 0)) fuzz::finding("a run with an empty measurement window");
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, size_t size) {
  static fuzz::MemFile file;
  cli::Common c;
  c.design_path = file.write(data, size);
  fuzz::expect_clean([&] { simulate(cli::load(c)); });
  return 0;
}
