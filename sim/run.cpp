#include "sim/run.h"

#include <fmt/format.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <thread>

#include "sim/free_flight.h"
#include "sim/integrate.h"
#include "sim/response.h"
#include "sim/stats.h"

namespace pdamp {

double EnergyLedger::closing_error() const {
  const double residual = base_work - structure_damping - contact_damping - friction - stored_change;
  const double scale =
      std::max({std::fabs(base_work), structure_damping + contact_damping + friction, 1e-300});
  return std::fabs(residual) / scale;
}

std::uint64_t replicate_seed(std::uint64_t base, int replicate) {
  // splitmix64 of (base, replicate): well-mixed, stable across platforms.
  std::uint64_t z = base + 0x9E3779B97F4A7C15ULL * static_cast<std::uint64_t>(replicate + 1);
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
  return z ^ (z >> 31);
}

namespace {

// Relative standard error of the r.m.s. from batch means of x^2 over the first nb batches.
double relative_stderr(const double* sum_x2, const std::int64_t* count, int nb) {
  double mean = 0, total = 0;
  std::int64_t n = 0;
  for (int b = 0; b < nb; ++b) {
    mean += sum_x2[b] / count[b];
    total += sum_x2[b];
    n += count[b];
  }
  mean /= nb;
  double var = 0;
  for (int b = 0; b < nb; ++b) var += (sum_x2[b] / count[b] - mean) * (sum_x2[b] / count[b] - mean);
  var /= (nb - 1);
  const double msq = total / n;
  if (!(msq > 0)) return 0;
  // se(sigma) / sigma = se(msq) / (2 msq).
  return std::sqrt(var / nb) / (2 * msq);
}

// Base steps from s to the next step a watcher looks at (a flight or a coarse step ends there
// or before); `limit` when none looks sooner.
std::int64_t steps_to_watched(const RunControl& control, const State& s, std::int64_t limit) {
  for (const Watcher& w : control.watchers)
    if (w.every > 0) limit = std::min(limit, w.every - s.step % w.every);
  return limit;
}

// A change of the mean square across the window below this (0.1 % in sigma_x, a tenth of the
// 1 % the tool resolves R to) is no trend worth moving the window for: the integrator's own
// orbit differs from the closed form's by about that much and drifts to it at the structure's rate.
constexpr double kSettleDrift = 2e-3;

// Whether batch mean squares y[0..n) show a linear trend: a least-squares slope beyond 3 of its
// standard errors that changes the mean square by more than kSettleDrift across the window.
// Fewer than 4 batches cannot tell: no trend.
bool trending(const double* sum_x2, const std::int64_t* count, int n) {
  if (n < 4) return false;
  double tm = 0, ym = 0;
  for (int i = 0; i < n; ++i) tm += i, ym += sum_x2[i] / count[i];
  tm /= n, ym /= n;
  double sxx = 0, sxy = 0;
  for (int i = 0; i < n; ++i) sxx += (i - tm) * (i - tm), sxy += (i - tm) * (sum_x2[i] / count[i] - ym);
  const double slope = sxy / sxx;
  double sse = 0;
  for (int i = 0; i < n; ++i) {
    const double e = sum_x2[i] / count[i] - ym - slope * (i - tm);
    sse += e * e;
  }
  const double se = std::sqrt(sse / (n - 2) / sxx);
  return std::fabs(slope) > 3 * se && std::fabs(slope) * n > kSettleDrift * std::fabs(ym);
}

// The measurement: whole excitation periods after the transient, cut into batches. With an
// accuracy target the batches have a fixed length and the window ends at the first batch
// boundary where the batch-means standard error of sigma_x is small enough. A window whose batch
// means still trend has not settled: while the settling budget allows, its first half becomes
// transient and as many steps are added at its end (move()).
struct Window {
  bool early = false;
  int batches = 0, b = 0, used = 0;
  std::int64_t start = 0, end = 0;  // the window's first and one-past-last base step
  std::int64_t last_end = 0;        // the latest end the settling budget allows
  std::vector<double> sum_x2;
  std::vector<std::int64_t> count;
  std::vector<std::int64_t> batch_end;  // steps from the window's start to each batch's end
  std::vector<double> momentum;         // integral |fbase| dt per batch
  std::vector<ImpactTally> tally_at;    // the run's tally where each batch began
  bool settle = false;                  // the settling check is on (a budget above 0)
  bool settled = true;
  std::int64_t moved = 0;  // steps the window moved to settle

  explicit Window(const Model& m) : start(m.transient_steps), end(m.total_steps) {
    last_end = m.total_steps + m.settle_steps;
    settle = m.settle_steps > 0;
    const std::int64_t window = m.total_steps - m.transient_steps;
    const std::int64_t periods = std::max<std::int64_t>(1, window / m.steps_per_period);
    early = m.target_stderr > 0;
    batches = early ? static_cast<int>(std::max<std::int64_t>(1, window / m.batch_steps))
                    : static_cast<int>(std::min<std::int64_t>(m.batches, periods));
    used = batches;
    sum_x2.assign(batches, 0.0);
    count.assign(batches, 0);
    momentum.assign(batches, 0.0);
    tally_at.assign(batches, ImpactTally{});
    batch_end.resize(batches);
    for (int i = 0; i < batches; ++i)
      batch_end[i] = i + 1 == batches ? window
                     : early          ? (i + 1) * m.batch_steps
                                      : (i + 1) * periods / batches * m.steps_per_period;
  }

  // (x, fbase at base step k; the run's tally) => batch sums; true when the window ends here:
  // the accuracy target is met on a settled window.
  bool sample(const Model& m, std::int64_t k, double x, double fbase, const ImpactTally& tally) {
    sum_x2[b] += x * x;
    ++count[b];
    momentum[b] += std::fabs(fbase) * m.dt;
    if (k + 1 - start != batch_end[b]) return false;
    if (early && b + 1 >= m.min_batches && b + 1 < batches &&
        relative_stderr(sum_x2.data(), count.data(), b + 1) <= m.target_stderr &&
        !(settle && trending(sum_x2.data(), count.data(), b + 1))) {
      used = b + 1;
      return true;
    }
    if (b + 1 < batches) {
      ++b;
      tally_at[b] = tally;
    } else if (settle && trending(sum_x2.data(), count.data(), batches)) {
      move(tally);
    }
    return false;
  }

  // The window has not settled: its first half (as much of it as the budget allows, whole
  // batches) becomes transient and the window goes on by as many steps, batches of the same
  // lengths; where the budget allows not even one batch, it ends unsettled.
  void move(const ImpactTally& tally) {
    int h = batches / 2;
    while (h >= 1 && end + batch_end[h - 1] > last_end) --h;
    if (h < 1) {
      settled = false;
      return;
    }
    const std::int64_t shift = batch_end[h - 1];
    std::vector<std::int64_t> len(batches);
    for (int i = 0; i < batches; ++i) len[i] = batch_end[i] - (i ? batch_end[i - 1] : 0);
    std::rotate(len.begin(), len.begin() + h, len.end());
    for (int i = 0; i < batches; ++i) batch_end[i] = len[i] + (i ? batch_end[i - 1] : 0);
    std::rotate(sum_x2.begin(), sum_x2.begin() + h, sum_x2.end());
    std::rotate(count.begin(), count.begin() + h, count.end());
    std::rotate(momentum.begin(), momentum.begin() + h, momentum.end());
    std::rotate(tally_at.begin(), tally_at.begin() + h, tally_at.end());
    std::fill(sum_x2.end() - h, sum_x2.end(), 0.0);
    std::fill(count.end() - h, count.end(), 0);
    std::fill(momentum.end() - h, momentum.end(), 0.0);
    b = batches - h;
    tally_at[b] = tally;
    start += shift;
    end += shift;
    moved += shift;
  }

  // Base steps from k to the end of the transient or of the current batch, whichever is next.
  std::int64_t to_boundary(std::int64_t k) const {
    return k < start ? start - k : batch_end[b] - (k - start);
  }
};

// The stepping policy: free flight where no particle can touch anything (sim/free_flight.h),
// coarse steps of K base steps where contacts rest (SimulationSpec::rest_steps), else one base
// step of the chosen integrator.
//
// Coarse steps: once no contact has begun or ended for m.rest_after base steps, the system
// takes one step of K base steps; one in which a contact began or ended is taken back and
// redone at the base step, so every impact's onset and end, and every episode the tally
// counts, are resolved as at the fixed step. A contact shorter than a coarse step (a graze)
// can pass unseen. x is sampled at every base step, linearly between the long step's ends,
// so the batches and the early stop are untouched.
struct Stepper {
  Scratch scratch;
  Tracker track;
  Powers last;
  bool leapfrog = false;
  // While flight.steps > flown the particles are where the flight began and only the
  // structure steps; land() brings them up to date.
  FreeFlight flight;
  std::int64_t flown = 0;
  int backoff = 0, next_plan = 0;  // after a plan that found no flight, wait before the next
  Model coarse;
  StepSnapshot undo;
  ImpactTally saved_tally;
  std::int64_t changed_at = 0, fine_until = 0;
  int pairs_before = 0;       // pair contacts at the last step
  double x0 = 0, fbase0 = 0;  // where the last coarse step began, for the samples within it

  // (Model, State) => buffers sized, forces of the start evaluated, the tracker on r's tally.
  // begin() then opens the integrator's step (after the ledger's start is read).
  Stepper(const Model& m, State& s, RunResult& r) {
    prepare(m, s, scratch);
    track.wall = s.wall.data();
    track.state = &s;
    track.tally = &r.impacts;
    track.dt = m.dt;
    leapfrog = m.integrator == Integrator::verlet;
    if (m.rest_steps > 1) {
      coarse = m;
      coarse.dt = m.rest_steps * m.dt;
    }
  }

  // (State at its forces) => velocities half a step back, for the leapfrog.
  void begin(const Model& m, State& s) {
    if (leapfrog) leapfrog_begin(m, s);
  }

  // (Model, State at base step k) => State advanced; returns the base steps taken (K for a
  // coarse step, else 1). `room`: base steps a coarse step from k may cover.
  int advance(const Model& m, State& s, const RunControl& control, std::int64_t k, std::int64_t end,
              std::int64_t room, RunResult& r) {
    if (flight.steps > 0) {
      structure_step(m, s, last);
      if (++flown == flight.steps || flight.over(m, s, flown)) land(m, s, r);
      return 1;
    }
    const int K = m.rest_steps;
    int taken = 1;
    const std::int64_t events = track.events;
    track.pairs = track.pairs_kept = 0;
    if (K > 1 && k >= fine_until && k - changed_at >= m.rest_after && room >= K) {
      save_step(m, s, undo);
      saved_tally = r.impacts;
      x0 = s.x;
      fbase0 = s.fbase;
      track.dt = coarse.dt;
      coarse_step(m, coarse, s, scratch, &track, last);
      track.dt = m.dt;
      if (track.events != events || track.pairs_kept != pairs_before) {
        restore_step(m, undo, s);  // a contact began or ended: redo these K steps at the base step
        r.impacts = saved_tally;
        track.events = events;
        track.pairs = track.pairs_kept = 0;
        fine_until = k + K;
        ++r.coarse_rejected;
      } else {
        taken = K;
        r.coarse_steps += K;
      }
    }
    if (taken == 1) {
      if (leapfrog)
        leapfrog_step(m, s, scratch, &track, last, k == 0);
      else
        step(m, s, scratch, &track, last);
      if (track.events != events || track.pairs_kept != pairs_before) changed_at = k + 1;
    }
    pairs_before = track.pairs;
    if (m.pairs != PairSearch::none) {
      std::swap(s.partners_now, s.partners_before);
      std::swap(s.n_now, s.n_before);
      std::fill(s.n_now.begin(), s.n_now.end(), 0);
    }
    if (m.free_flight && s.contacts == 0 && --next_plan <= 0) {
      // A flight must end where a watcher looks at the particles.
      flight = plan_free_flight(m, s, scratch.grid, steps_to_watched(control, s, end - k - taken));
      // Backing off 1, 2, 4, ... 32 steps after plans that fail keeps a scene that seldom
      // flies (a bed on its floor between impacts) from paying for a plan at every step.
      backoff = flight.steps > 0 ? 0 : std::min(32, std::max(1, 2 * backoff));
      next_plan = backoff;
    }
    return taken;
  }

  // (State in flight) => the particles brought up to the structure's step.
  void land(const Model& m, State& s, RunResult& r) {
    if (flown > 0) fly_particles(m, s, flown);
    r.flown_steps += flown;
    flight.steps = flown = 0;
  }

  // (State) => the particles up to date and, for the leapfrog, velocities at the step.
  void finish(const Model& m, State& s, RunResult& r) {
    land(m, s, r);
    if (leapfrog) leapfrog_end(m, s);
  }
};

// Progress, the stop flag and the particles' finiteness, about every 1 % of the run's steps.
struct Monitor {
  // Progress every 1 % of the run; the stop flag and finiteness every 1024 steps at most, so that
  // a stop takes effect within milliseconds however long the run (a check is one atomic load
  // and a pass over the particles: noise beside 1024 steps).
  static constexpr std::int64_t kCheckEvery = 1024;
  std::int64_t progress_every = 1, next_progress = 0, every = 1, countdown = 0;
  explicit Monitor(const Model& m)
      : progress_every(std::max<std::int64_t>(1, m.total_steps / 100)),
        every(std::min(progress_every, kCheckEvery)) {}

  void tick(const Model& m, const State& s, const RunControl& control, std::int64_t k) {
    if (--countdown > 0) return;
    countdown = every;
    if (control.progress && k >= next_progress) {
      next_progress = k + progress_every;
      control.progress(std::min(1.0, static_cast<double>(k) / static_cast<double>(m.total_steps)));
    }
    if (control.stop && control.stop->load(std::memory_order_relaxed))
      throw StopRequested("stopped before the run finished");
    for (int i = 0; i < m.n; ++i)
      if (!std::isfinite(s.p[i].x()) || !std::isfinite(s.vel[i].x()) || !std::isfinite(s.p[i].z()))
        throw SimulationError(fmt::format("particle {} became non-finite at t = {:.6g} s", i, s.t));
  }
};

// (Window, final State, ledger at the start) => sigma_x, its batch error, EME, the energy ledger.
void reduce(const Model& m, const State& s, Window& w, double e0, const EnergyFlows& f0, std::int64_t k,
            RunResult& r) {
  const int nb = w.used;
  w.sum_x2.resize(nb);
  w.count.resize(nb);
  r.steps = k;
  r.window_periods = static_cast<double>(k - w.start) / static_cast<double>(m.steps_per_period);
  r.settled = w.settled;
  r.settle_periods = static_cast<double>(w.moved) / static_cast<double>(m.steps_per_period);
  r.excitation_momentum = 0;
  for (int b = 0; b < nb; ++b) r.excitation_momentum += w.momentum[b];
  r.impacts -= w.tally_at[0];  // the impacts of the window, not of a moved-past start

  // Close episodes still open at the end: their impulse so far counts.
  for (const WallEpisode& ep : s.wall)
    if (ep.active) {
      if (ep.kind == 1) r.impacts.j_useful += std::fabs(ep.impulse_x);
      if (ep.kind == -1) r.impacts.j_harmful += std::fabs(ep.impulse_x);
    }

  double total = 0;
  std::int64_t n_total = 0;
  r.batch_sigma.resize(nb);
  for (int b = 0; b < nb; ++b) {
    total += w.sum_x2[b];
    n_total += w.count[b];
    r.batch_sigma[b] = w.count[b] ? std::sqrt(w.sum_x2[b] / w.count[b]) : 0;
  }
  const double msq = n_total ? total / n_total : 0;
  r.sigma_x = std::sqrt(msq);
  // Standard error of the mean square from batch means, carried to the r.m.s.
  if (nb >= 2 && r.sigma_x > 0)
    r.sigma_x_stderr = relative_stderr(w.sum_x2.data(), w.count.data(), nb) * r.sigma_x;
  r.eme = r.excitation_momentum > 0 ? (r.impacts.j_useful - r.impacts.j_harmful) / r.excitation_momentum : 0;
  r.energy.base_work = s.flows.base_work - f0.base_work;
  r.energy.structure_damping = s.flows.structure_damping - f0.structure_damping;
  r.energy.contact_damping = s.flows.contact_damping - f0.contact_damping;
  r.energy.friction = s.flows.friction - f0.friction;
  r.energy.stored_change = stored_energy(m, s) - e0;
  r.max_overlap = max_overlap_ratio(m, s);
}

}  // namespace

RunResult run_one(const Model& m, std::uint64_t seed, const RunControl& control) {
  return run_from(m, initial_state(m, seed), seed, control);
}

RunResult run_from(const Model& m, State s, std::uint64_t seed, const RunControl& control) {
  const auto t_start = std::chrono::steady_clock::now();
  RunResult r;
  r.frequency = m.frequency;
  r.seed = seed;
  r.dt = m.dt;
  if (s.force.size() != static_cast<size_t>(m.n)) {
    s.force.assign(m.n, Vec3::Zero());
    s.torque.assign(m.n, Vec3::Zero());
  }
  if (s.wall.size() != static_cast<size_t>(m.n) * wall_slots(m)) {
    s.wall.assign(m.n * wall_slots(m), WallEpisode{});
    s.wall_active.assign(m.n, 0);
  }
  Stepper stepper(m, s, r);
  const double e0 = stored_energy(m, s);
  const EnergyFlows f0 = s.flows;
  Window window(m);
  Monitor monitor(m);
  stepper.begin(m, s);

  std::int64_t k = 0;
  bool stopped = false;
  while (k < window.end && !stopped) {
    stepper.track.in_window = k >= m.transient_steps;
    // Only coarse steps read how far the next boundary or watched step is.
    const std::int64_t room =
        m.rest_steps > 1 ? steps_to_watched(control, s, std::min(window.end - k, window.to_boundary(k))) : 0;
    const int taken = stepper.advance(m, s, control, k, window.end, room, r);  // (Model, State) => State
    if (!std::isfinite(s.x) || !std::isfinite(s.v))
      throw SimulationError(fmt::format(
          "the structure's motion became non-finite at t = {:.6g} s (f = {} Hz)", s.t, m.frequency));
    for (int j = 0; j < taken && !stopped; ++j, ++k) {
      if (k >= window.start) {
        const double w = static_cast<double>(j + 1) / taken;  // within a coarse step: linear
        const double x = taken == 1 ? s.x : stepper.x0 + w * (s.x - stepper.x0);
        const double fbase = taken == 1 ? s.fbase : stepper.fbase0 + w * (s.fbase - stepper.fbase0);
        if (window.sample(m, k, x, fbase, r.impacts)) {
          stopped = true;
          continue;
        }
      }
      if (j + 1 == taken &&
          stepper.flown == 0)  // the particles are up to date: a flight ends at every watched step
        for (const Watcher& w : control.watchers)
          if (w.every > 0 && s.step % w.every == 0) w.on_step(m, s);
      monitor.tick(m, s, control, k);
    }
  }
  stepper.finish(m, s, r);
  reduce(m, s, window, e0, f0, k, r);
  if (!std::isfinite(r.sigma_x) || !std::isfinite(r.eme) || !std::isfinite(r.energy.base_work))
    throw SimulationError(fmt::format("non-finite result at f = {} Hz", m.frequency));
  if (r.max_overlap > 0.5)
    throw SimulationError(
        fmt::format("a particle left the container or sank into another (overlap {:.2f} of its "
                    "radius) at f = {} Hz: the contacts are too soft for the motion, or the time step "
                    "too large for them",
                    r.max_overlap, m.frequency));
  r.wall_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t_start).count();
  return r;
}

std::vector<double> band_frequencies(const Design& d, int points) {
  std::vector<double> f(points);
  const double lo = d.excitation.band_lo, hi = d.excitation.band_hi;
  for (int i = 0; i < points; ++i) f[i] = points == 1 ? 0.5 * (lo + hi) : lo + (hi - lo) * i / (points - 1);
  return f;
}

FrequencyResult frequency_result(const Design& d, double frequency, std::vector<RunResult> replicates) {
  const int reps = static_cast<int>(replicates.size());
  FrequencyResult fr;
  fr.frequency = frequency;
  fr.sigma_x0 = sigma_x0(fr.frequency, d.structure.natural_frequency, d.structure.damping_ratio,
                         d.excitation.amplitude);
  for (RunResult& r : replicates) {
    fr.eme += r.eme / reps;
    fr.impacts += r.impacts;
    fr.energy_balance_error = std::max(fr.energy_balance_error, r.energy.closing_error());
    fr.max_overlap = std::max(fr.max_overlap, r.max_overlap);
    fr.unsettled += r.settled ? 0 : 1;
    fr.replicates.push_back(std::move(r));
  }
  set_sigma_from_replicates(fr);
  return fr;
}

void set_sigma_from_replicates(FrequencyResult& fr) {
  const size_t n = fr.replicates.size();
  const SampleMean seeds = sample_mean(fr.replicates.data(), n, [](const RunResult& r) { return r.sigma_x; });
  double sum_batch_se = 0;
  for (const RunResult& r : fr.replicates) sum_batch_se += r.sigma_x_stderr;
  fr.sigma_x = seeds.mean;
  // Between-seed standard error; never below the within-run (batch) error of the mean.
  const double se_batch = sum_batch_se / static_cast<double>(n) / std::sqrt(static_cast<double>(n));
  fr.sigma_x_stderr = std::max(seeds.stderr_, se_batch);
}

std::vector<FrequencyResult> run_frequencies(const Design& d, const std::vector<double>& frequencies,
                                             const ParallelOptions& opt) {
  const int reps = d.simulation.replicates;
  const int tasks = static_cast<int>(frequencies.size()) * reps;
  std::vector<Model> models;
  models.reserve(frequencies.size());
  for (double f : frequencies) models.push_back(compile_model(d, f));  // may throw before any work
  std::vector<RunResult> results(tasks);
  std::atomic<int> done{0};
  const std::exception_ptr error = parallel_for(
      static_cast<size_t>(tasks), opt.threads,
      [&](size_t t) {
        const int fi = static_cast<int>(t) / reps, ri = static_cast<int>(t) % reps;
        RunControl ctl = (t == 0 && opt.first) ? *opt.first : RunControl{};
        ctl.stop = opt.stop;
        results[t] = run_one(models[fi], replicate_seed(d.simulation.seed, ri), ctl);
        if (opt.progress) opt.progress(done.fetch_add(1) + 1, tasks);  // runs finished, not abandoned
      },
      opt.stop);
  if (error) std::rethrow_exception(error);
  if (opt.stop && opt.stop->load()) throw StopRequested("stopped before the sweep finished");

  std::vector<FrequencyResult> out;
  out.reserve(frequencies.size());
  for (size_t fi = 0; fi < frequencies.size(); ++fi)
    out.push_back(frequency_result(
        d, frequencies[fi],
        std::vector<RunResult>(results.begin() + static_cast<std::ptrdiff_t>(fi * reps),
                               results.begin() + static_cast<std::ptrdiff_t>((fi + 1) * reps))));
  return out;
}

SweepResult summarize(const Design& d, std::vector<FrequencyResult> points) {
  SweepResult s;
  const BandPeak peak =
      sigma_x0_band_max(d.excitation.band_lo, d.excitation.band_hi, d.structure.natural_frequency,
                        d.structure.damping_ratio, d.excitation.amplitude);
  s.sigma_x0_max = peak.sigma;
  s.sigma_x0_peak_frequency = peak.frequency;
  s.points = std::move(points);
  double best = -1;
  for (const FrequencyResult& p : s.points) {
    s.wall_seconds += 0;
    if (p.sigma_x > best) {
      best = p.sigma_x;
      s.peak_frequency = p.frequency;
      s.ratio_stderr = s.sigma_x0_max > 0 ? p.sigma_x_stderr / s.sigma_x0_max : 0;
    }
  }
  s.ratio = s.sigma_x0_max > 0 ? best / s.sigma_x0_max : 0;
  return s;
}

SweepResult sweep(const Design& d, int points, const ParallelOptions& opt) {
  const auto t0 = std::chrono::steady_clock::now();
  SweepResult s = summarize(d, run_frequencies(d, band_frequencies(d, points), opt));
  s.wall_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return s;
}

}  // namespace pdamp
