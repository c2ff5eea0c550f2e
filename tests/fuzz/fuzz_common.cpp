#include "tests/fuzz/fuzz_common.h"

#include "exec/limits.h"
#include "sim/model.h"

namespace pdamp::fuzz {

void check_validated(const Design& d) {
  for (double x :
       {d.structure.mass, d.structure.natural_frequency, d.structure.damping_ratio, d.excitation.amplitude,
        d.excitation.band_lo, d.excitation.band_hi, d.container.length, d.container.width, d.container.height,
        d.particles.diameter, d.particles.density, d.gravity, d.simulation.periods})
    check_finite(x, "design field");
  if (!(d.excitation.band_lo > 0 && d.excitation.band_lo < d.excitation.band_hi))
    finding("band not positive and ordered");
  const std::vector<double> freqs = band_frequencies(d, d.simulation.points);
  const RunEstimate e = estimate_run(d, freqs, 1);
  for (double x : {e.particles, e.runs, e.steps, e.particle_steps, e.bytes, e.bytes_per_run, e.grid_cells})
    if (std::isnan(x) || x < 0) finding("estimate not a number >= 0");
  cli::Common c;
  c.design_path = d.source;
  cli::check_limits(c, d, freqs);  // UsageError past a limit: a refusal
  for (double f : {d.excitation.band_lo, d.excitation.band_hi}) {
    const Model m = cli::naming_design(d, [&] { return compile_model(d, f); });
    check_finite(m.dt, "dt");
    if (!(m.dt > 0)) finding("dt <= 0");
    if (m.steps_per_period < 1 || m.total_steps < m.transient_steps || m.transient_steps < 0)
      finding("step counts out of order");
    for (double x : {m.k, m.c, m.zeta_wall, m.zeta_part, m.contact_duration, m.sin_wdt, m.cos_wdt})
      check_finite(x, "model");
    for (int i = 0; i < m.n; ++i)
      for (double x : {m.mass[i], m.inv_mass[i], m.inv_inertia[i], m.wall_damping[i]})
        check_finite(x, "particle constant");
  }
}

}  // namespace pdamp::fuzz
