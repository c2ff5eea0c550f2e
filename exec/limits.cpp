#include "exec/limits.h"

#include <fmt/format.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <fstream>
#include <numbers>

#include "sim/response.h"
#include "sim/run.h"

namespace pdamp {
namespace {

// Bytes per particle, from the vectors the simulator sizes per particle (sim/model.h,
// sim/state.h, sim/integrate.h, sim/forces.h). Vec3 is three doubles (24 bytes).
// radius, mass, inv_mass, inv_inertia, wall_damping; inv_mass and inv_inertia per component; unit
constexpr double model_bytes = 5 * 8 + 6 * 8 + 4;
// p, vel, spin, force, torque; wall_active; partners before/now (16 ints each); n_before/now.
constexpr double state_bytes = 5 * 24 + 1 + 2 * 16 * 4 + 2;
constexpr double wall_episode_bytes = 16;  // per wall slot (6 for a box, 3 for a cylinder)
constexpr double verlet_bytes = 2 * 24;    // predicted velocities and spins
constexpr double rk4_bytes = 8 * 24;       // RK4 stages
// Neighbour list: positions at the last build, cell of each particle, sorted items, a group
// per particle (owner and end), and about nine candidate pairs per particle in a dense bed
// (8 bytes each, and 4 for the step's due list), doubled for vector growth.
constexpr double list_bytes = 24 + 4 + 4 + 2 * 4 + 2 * 9 * (8 + 4);
constexpr double cell_bytes = 2 * 4;          // start and cursor, per grid cell
constexpr double run_overhead_bytes = 256e3;  // results, batches, the thread's own allocations
constexpr double model_overhead_bytes = 1e3;

// The simulator counts steps and grid cells in std::int64_t and int.
constexpr double max_steps = 4.0e18;
constexpr double max_cells = 2.0e9;

std::string human_bytes(double b) {
  if (b >= 1024.0 * 1024 * 1024) return fmt::format("{:.1f} GiB", b / (1024.0 * 1024 * 1024));
  if (b >= 1024.0 * 1024) return fmt::format("{:.1f} MiB", b / (1024.0 * 1024));
  return fmt::format("{:.0f} KiB", b / 1024.0);
}

// The cgroup (v2, then v1) memory limit, or 0 when there is none.
double cgroup_limit() {
  for (const char* path : {"/sys/fs/cgroup/memory.max", "/sys/fs/cgroup/memory/memory.limit_in_bytes"}) {
    std::ifstream in(path);
    std::string s;
    if (!(in >> s) || s == "max") continue;
    try {
      const double v = std::stod(s);
      if (v > 0 && v < 1e18) return v;  // v1 reports "no limit" as a huge number
    } catch (const std::exception&) {
    }
  }
  return 0;
}

double steps_per_period(double f, double dt) {
  return std::max(1.0, std::ceil(1 / (f * dt) - 1e-9));
}

}  // namespace

double machine_memory_bytes() {
  const long pages = sysconf(_SC_PHYS_PAGES), page = sysconf(_SC_PAGESIZE);
  double mem = pages > 0 && page > 0 ? static_cast<double>(pages) * static_cast<double>(page) : 0;
  const double cg = cgroup_limit();
  if (cg > 0 && (mem == 0 || cg < mem)) mem = cg;
  return mem;
}

RunEstimate estimate_run(const Design& d, const std::vector<double>& frequencies, int threads) {
  RunEstimate e;
  const double per_unit = d.particles.count, units = d.container.units;
  const double n = per_unit * units;
  e.particles = n;
  const double reps = d.simulation.replicates;
  e.runs = static_cast<double>(frequencies.size()) * reps;

  const double dt = base_time_step(d);
  for (double f : frequencies) {
    const double steps = std::round(d.simulation.periods * steps_per_period(f, dt));
    e.steps += reps * steps;
    e.particle_steps += reps * steps * std::max(n, 1.0);
  }

  // The neighbour grid (sim/forces.cpp build_list): cells of 2.2 r over each cavity, used
  // beyond 64 particles per cavity; compile_model sizes it beyond 4.
  const double r = 0.5 * d.particles.diameter;
  const bool cyl = d.container.shape == ContainerShape::cylinder;
  if (per_unit > 4) {
    const double h = 2.2 * r;
    double cells = units;
    for (double ext :
         {d.container.length, cyl ? d.container.length : d.container.width, d.container.height}) {
      const double along = std::max(1.0, std::floor(ext / h));
      e.grid_axis = std::max(e.grid_axis, along);
      cells *= along;
    }
    if (per_unit > 64) e.grid_cells = cells;
  }

  double per_particle = model_bytes + state_bytes + wall_episode_bytes * (cyl ? 3 : 6);
  per_particle += d.simulation.integrator == Integrator::rk4 ? rk4_bytes : verlet_bytes;
  if (per_unit > 64) per_particle += list_bytes;
  // Initial placement: the placed positions and, for a full cavity, every site of a cubic lattice.
  const double pitch = 2.04 * r;
  double sites = units;
  for (double ext : {d.container.length, cyl ? d.container.length : d.container.width, d.container.height})
    sites *= std::max(1.0, std::floor(ext / pitch) + 1);
  const double placement_bytes = n > 0 ? 24 * (n + std::min(sites, 1e18)) : 0;
  e.bytes_per_run = n * per_particle + (per_unit > 64 ? e.grid_cells * cell_bytes : 0) + placement_bytes +
                    run_overhead_bytes;
  const double workers = threads > 0 ? threads : default_threads();
  e.concurrent = std::min(workers, std::max(e.runs, 1.0));
  e.bytes = static_cast<double>(frequencies.size()) * (n * model_bytes + model_overhead_bytes) +
            e.concurrent * e.bytes_per_run;

  // Random sequential addition (sim/state.cpp place_cavity): each try is tested against every
  // particle placed so far. Well below its jamming fraction (about 0.38 for spheres; the
  // placement keeps centres 2.04 r apart, 1.06 times the volume) it succeeds in a few tries per
  // particle, about c^2 tests; near or past it, it uses all its 2000 c + 10^4 tries before
  // falling back to a lattice.
  const double phi = filling_ratio(d) * 1.02 * 1.02 * 1.02;
  e.placement_work = units * per_unit * (phi < 0.3 ? per_unit : 2000 * per_unit + 1e4);
  return e;
}

std::string describe(const RunEstimate& e) {
  const double steps_per_run = e.runs > 0 ? e.steps / e.runs : 0;
  return fmt::format(
      "{:.3g} particle-steps ({:g} run{} x {:.3g} steps x {:g} particle{}), {} of memory ({:g} run{} at "
      "once)",
      e.particle_steps, e.runs, e.runs == 1 ? "" : "s", steps_per_run, e.particles,
      e.particles == 1 ? "" : "s", human_bytes(e.bytes), e.concurrent, e.concurrent == 1 ? "" : "s");
}

void check_resources(const RunEstimate& e, const ResourceLimits& limits, bool force) {
  const double steps_per_run = e.runs > 0 ? e.steps / e.runs : 0;
  // Not representable: no --force helps.
  if (!(steps_per_run < max_steps))
    throw ResourceError(
        fmt::format("cannot be run: {:.3g} time steps per run is beyond the simulator's step counter "
                    "({:.1g}); estimate: {}",
                    steps_per_run, max_steps, describe(e)));
  if (!(e.grid_axis < max_cells))
    throw ResourceError(
        fmt::format("cannot be run: the neighbour grid would need {:.3g} cells along one side of the "
                    "container, beyond the simulator's cell index ({:.1g}): the particles are tiny "
                    "for the container",
                    e.grid_axis, max_cells));
  if (!(e.grid_cells < max_cells))
    throw ResourceError(
        fmt::format("cannot be run: the neighbour grid would need {:.3g} cells, beyond the simulator's "
                    "cell index ({:.1g}): the particles are tiny for the container",
                    e.grid_cells, max_cells));
  if (force) return;
  auto refuse = [&](const std::string& what) {
    throw ResourceError(
        fmt::format("too large to run: {}; estimate: {}; give --force to run it anyway", what, describe(e)));
  };
  if (e.particles > limits.max_particles)
    refuse(fmt::format("{:.3g} particles is more than {:.3g}", e.particles, limits.max_particles));
  const double mem = limits.max_bytes > 0 ? limits.max_bytes : machine_memory_bytes();
  if (mem > 0 && e.bytes > mem)
    refuse(fmt::format("{} is more than the {} of memory", human_bytes(e.bytes), human_bytes(mem)));
  if (e.placement_work > limits.max_placement_work)
    refuse(fmt::format("placing {:g} particles at random may take {:.3g} pair tests, more than {:.3g}",
                       e.particles, e.placement_work, limits.max_placement_work));
}

double measure_rate(const Design& d, double frequency_hz, double seconds) {
  using clock = std::chrono::steady_clock;
  const Model m = compile_model(d, frequency_hz);
  std::atomic<bool> stop{false};
  // Timed from the first watched step, so the placement of many particles (before it, and not
  // stoppable) does not count as stepping. Steps inside a free flight are not seen by a
  // watcher: the rate errs low, the estimate long.
  struct Mark {
    std::int64_t step = -1;
    clock::time_point at;
  } first, last;
  RunControl control;
  control.stop = &stop;
  control.watchers.push_back({64, [&](const Model&, const State& s) {
                                last = {s.step, clock::now()};
                                if (first.step < 0) first = last;
                                if (std::chrono::duration<double>(last.at - first.at).count() > seconds)
                                  stop.store(true);
                              }});
  const clock::time_point t0 = clock::now();
  std::int64_t steps = 0;
  {
    Deadline backstop(10 * seconds + 1, stop);  // a run no watcher sees (no particles, a long flight)
    try {
      steps = run_one(m, replicate_seed(d.simulation.seed, 0), control).steps;
    } catch (const StopRequested&) {
    }
  }
  const double per_step = std::max(m.n, 1);
  if (first.step >= 0 && last.step > first.step)
    return static_cast<double>(last.step - first.step) * per_step /
           std::max(std::chrono::duration<double>(last.at - first.at).count(), 1e-9);
  const double wall = std::chrono::duration<double>(clock::now() - t0).count();
  return static_cast<double>(std::max<std::int64_t>(steps, 1)) * per_step / std::max(wall, 1e-9);
}

double estimated_seconds(const RunEstimate& e, double rate) {
  return e.particle_steps / (rate * std::max(e.concurrent, 1.0));
}

std::string human_seconds(double s) {
  if (s >= 2 * 86400) return fmt::format("{:.1f} days", s / 86400);
  if (s >= 2 * 3600) return fmt::format("{:.1f} h", s / 3600);
  if (s >= 120) return fmt::format("{:.0f} min", s / 60);
  return fmt::format("{:.0f} s", s);
}

void check_time(const RunEstimate& e, double rate, const ResourceLimits& limits, bool force) {
  const double t = estimated_seconds(e, rate);
  if (force || !(t > limits.max_seconds)) return;
  throw ResourceError(fmt::format(
      "too long to run: about {} on {:g} thread{} at {:.3g} particle-steps per thread-second (measured on "
      "this design), more than the {} limit; estimate: {}; give --force to run it anyway",
      human_seconds(t), std::max(e.concurrent, 1.0), e.concurrent > 1 ? "s" : "", rate,
      human_seconds(limits.max_seconds), describe(e)));
}

void check_meaningful(const Design& d, const std::vector<double>& frequencies) {
  const double dt = base_time_step(d);
  for (double f : frequencies) {
    const double per_period = steps_per_period(f, dt);
    const double window = std::round(d.simulation.periods * per_period) -
                          std::round(d.simulation.transient_periods * per_period);
    if (!(window >= 1))
      throw DesignError(
          fmt::format(
              "{}: simulation.periods: {} periods after {} transient ones leave no time step to measure at "
              "{:.6g} Hz (a step is {:.3g} s); sigma_x would read 0",
              d.source, d.simulation.periods, d.simulation.transient_periods, f, dt),
          "simulation.periods");
  }
  const BandPeak peak =
      sigma_x0_band_max(d.excitation.band_lo, d.excitation.band_hi, d.structure.natural_frequency,
                        d.structure.damping_ratio, d.excitation.amplitude);
  bool finite = std::isfinite(peak.sigma);
  for (double f : frequencies)
    finite = finite && std::isfinite(sigma_x0(f, d.structure.natural_frequency, d.structure.damping_ratio,
                                              d.excitation.amplitude));
  if (!finite)
    throw DesignError(
        fmt::format("{}: structure.damping_ratio: the bare response sigma_x0 is not finite in the band "
                    "[{:.6g}, {:.6g}] Hz with damping ratio {} (structure.fixed holds the container, "
                    "not the closed form R is measured against)",
                    d.source, d.excitation.band_lo, d.excitation.band_hi, d.structure.damping_ratio),
        "structure.damping_ratio");
}

Deadline::Deadline(double seconds, std::atomic<bool>& flag) : seconds_(seconds) {
  if (!(seconds > 0)) return;
  thread_ = std::thread([this, &flag, seconds] {
    std::unique_lock<std::mutex> lock(mu_);
    const auto until =
        std::chrono::steady_clock::now() + std::chrono::duration_cast<std::chrono::steady_clock::duration>(
                                               std::chrono::duration<double>(std::min(seconds, 1e9)));
    if (!cv_.wait_until(lock, until, [this] { return cancel_; })) {
      reached_.store(true);
      flag.store(true);
    }
  });
}

Deadline::~Deadline() {
  if (!thread_.joinable()) return;
  {
    std::lock_guard<std::mutex> lock(mu_);
    cancel_ = true;
  }
  cv_.notify_all();
  thread_.join();
}

}  // namespace pdamp
