#include "bench/reference.h"

#include <fmt/format.h>
#include <time.h>

#include <algorithm>
#include <cmath>
#include <ctime>
#include <filesystem>
#include <limits>
#include <numbers>
#include <stdexcept>

#include "bench/common.h"
#include "sim/model.h"
#include "sim/parallel.h"
#include "sim/response.h"
#include "sim/stats.h"

namespace pdamp::bench {

namespace fs = std::filesystem;
using nlohmann::json;
using namespace detail;

// ---------------------------------------------------------------------------------------------
// Means over seeds, and errors against a reference.

Stat stat_of(const std::vector<double>& x) {
  std::vector<double> v;
  for (double a : x)
    if (std::isfinite(a)) v.push_back(a);
  Stat s;
  s.n = static_cast<int>(v.size());
  if (s.n == 0) return s;
  const SampleMean m = sample_mean(v.data(), v.size());
  s.mean = m.mean;
  if (s.n >= 2) s.stderr_ = m.stderr_;  // one value has no spread: NaN, not sample_mean's 0
  return s;
}

ErrorStat error_of(const Stat& s, double ref, double ref_stderr, double target) {
  ErrorStat e;
  if (!std::isfinite(s.mean) || !std::isfinite(ref) || ref == 0) return e;
  e.error = s.mean / ref - 1;
  // One seed has no spread of its own: its floor is the reference's alone, which can be far
  // below the spread of one seed (2.2 % on fig9-200), so it would resolve verdicts the seed
  // cannot. Such a floor resolves neither way: one seed reads ok? or FAIL?.
  const double se = std::isfinite(s.stderr_) ? s.stderr_ : 0.0;
  e.floor = std::hypot(se, std::isfinite(ref_stderr) ? ref_stderr : 0.0) / std::fabs(ref);
  const double a = std::fabs(e.error);
  const bool one = s.n < 2;
  if (a + 2 * e.floor <= target && !one)
    e.verdict = "ok";
  else if (a - 2 * e.floor <= target)
    e.verdict = "ok?";
  else
    e.verdict = one ? "FAIL?" : "FAIL";
  return e;
}

// ---------------------------------------------------------------------------------------------
// The reference.

namespace {

std::string now_iso() {
  std::time_t t = std::time(nullptr);
  std::tm tm{};
  gmtime_r(&t, &tm);
  char buf[32];
  std::strftime(buf, sizeof buf, "%Y-%m-%dT%H:%M:%SZ", &tm);
  return buf;
}

json point_json(const ReferencePoint& p) {
  json j = {{"frequency_hz", p.frequency},
            {"sigma_x", p.sigma_x},
            {"sigma_x_stderr", p.sigma_x_stderr},
            {"seeds", p.seeds}};
  if (!p.values.empty()) j["sigma_x_of_the_last_seeds"] = p.values;
  return j;
}
ReferencePoint point_from(const json& j) {
  ReferencePoint p{j.at("frequency_hz").get<double>(),
                   j.at("sigma_x").get<double>(),
                   j.at("sigma_x_stderr").get<double>(),
                   j.at("seeds").get<int>(),
                   {}};
  if (j.contains("sigma_x_of_the_last_seeds"))
    p.values = j["sigma_x_of_the_last_seeds"].get<std::vector<double>>();
  if (p.values.size() > static_cast<size_t>(std::max(0, p.seeds)))
    throw std::runtime_error(
        fmt::format("point at {} Hz: {} values for {} seeds", p.frequency, p.values.size(), p.seeds));
  return p;
}

// Mean over replicates and the standard error over seeds (the batch error for one seed).
ReferencePoint point_of(const FrequencyResult& f) {
  ReferencePoint p;
  p.frequency = f.frequency;
  std::vector<double> s;
  for (const RunResult& r : f.replicates) s.push_back(r.sigma_x);
  const Stat st = stat_of(s);
  p.sigma_x = st.mean;
  p.sigma_x_stderr = st.n > 1 ? st.stderr_ : f.sigma_x_stderr;
  p.seeds = st.n;
  p.values = std::move(s);
  return p;
}

Design with_sim(const Scene& scene, const std::string& integrator, double spc, double periods,
                double transient, int replicates, std::uint64_t seed) {
  json j = scene.design.raw;
  j.erase("search");
  json& s = j["simulation"];
  if (!s.is_object()) s = json::object();
  s["integrator"] = integrator;
  if (spc > 0) s["steps_per_contact"] = spc;
  s["periods"] = periods;
  s["transient_periods"] = transient;
  s["replicates"] = replicates;
  s["seed"] = seed;
  return design_from_json(j, scene.design.source);
}

}  // namespace

json to_json(const Reference& r) {
  json conv = json::array();
  for (const ConvergenceRow& c : r.convergence)
    conv.push_back({{"integrator", c.integrator},
                    {"steps_per_contact", c.steps_per_contact},
                    {"dt", c.dt},
                    {"sigma_x", c.sigma_x},
                    {"change_on_halving_the_step", number_or_null(c.change)},
                    {"vs_finest_rk4", number_or_null(c.vs_finest)}});
  json loc = json::array(), pts = json::array();
  for (const ReferencePoint& p : r.locate) loc.push_back(point_json(p));
  for (const ReferencePoint& p : r.points) pts.push_back(point_json(p));
  json ext = json::array();
  for (const Reference::Extension& e : r.extensions) {
    json x = {{"created", e.created},
              {"seeds_per_point", e.seeds},
              {"run_seconds", e.run_seconds},
              {"command", e.command}};
    if (!e.frequencies.empty()) x["frequencies_hz"] = e.frequencies;
    ext.push_back(std::move(x));
  }
  return {{"scene", r.scene},
          {"scene_physics", r.scene_json},
          {"convergence",
           {{"frequency_hz", r.check_frequency},
            {"periods", r.check_periods},
            {"seeds", r.check_seeds},
            {"rows", conv},
            {"largest_change_over_seeds", number_or_null(r.check_spread)},
            {"how", r.how}}},
          {"integrator", r.integrator},
          {"steps_per_contact", r.steps_per_contact},
          {"locate",
           {{"periods", r.locate_periods},
            {"transient_periods", r.locate_transient},
            {"seeds", r.locate_seeds},
            {"points", loc}}},
          {"measure",
           {{"periods", r.periods},
            {"transient_periods", r.transient_periods},
            {"seeds", r.seeds},
            {"simulation", r.measure_settings},
            {"points", pts}}},
          {"sigma_x0_max", r.sigma_x0_max},
          {"ratio", r.ratio},
          {"ratio_stderr", r.ratio_stderr},
          {"resonance_frequency_hz", r.resonance_frequency},
          {"sigma_res", r.sigma_res},
          {"sigma_res_stderr", r.sigma_res_stderr},
          {"half_step",
           {{"sigma_x", number_or_null(r.half_step_sigma)},
            {"change", number_or_null(r.half_step_change)},
            {"noise_floor", number_or_null(r.half_step_floor)}}},
          {"cpu_seconds", r.cpu_seconds},
          {"command", r.command},
          {"created", r.created},
          {"extensions", ext}};
}

Reference reference_from_json(const json& j) {
  Reference r;
  r.scene = j.at("scene").get<std::string>();
  r.scene_json = j.at("scene_physics");
  const json& c = j.at("convergence");
  r.check_frequency = c.at("frequency_hz").get<double>();
  r.check_periods = c.at("periods").get<double>();
  r.check_seeds = c.at("seeds").get<std::vector<std::uint64_t>>();
  for (const json& row : c.at("rows"))
    r.convergence.push_back(
        {row.at("integrator").get<std::string>(), row.at("steps_per_contact").get<double>(),
         row.at("dt").get<double>(), row.at("sigma_x").get<double>(),
         number_or_nan(row, "change_on_halving_the_step"), number_or_nan(row, "vs_finest_rk4")});
  r.check_spread = number_or_nan(c, "largest_change_over_seeds");
  r.how = c.value("how", "");
  r.integrator = j.at("integrator").get<std::string>();
  r.steps_per_contact = j.at("steps_per_contact").get<double>();
  const json& l = j.at("locate");
  r.locate_periods = l.at("periods").get<double>();
  r.locate_transient = l.at("transient_periods").get<double>();
  r.locate_seeds = l.at("seeds").get<int>();
  for (const json& p : l.at("points")) r.locate.push_back(point_from(p));
  const json& m = j.at("measure");
  r.periods = m.at("periods").get<double>();
  r.transient_periods = m.at("transient_periods").get<double>();
  r.seeds = m.at("seeds").get<int>();
  for (const json& p : m.at("points")) r.points.push_back(point_from(p));
  r.measure_settings = m.value("simulation", json(nullptr));
  r.sigma_x0_max = j.at("sigma_x0_max").get<double>();
  r.ratio = j.at("ratio").get<double>();
  r.ratio_stderr = j.at("ratio_stderr").get<double>();
  r.resonance_frequency = j.at("resonance_frequency_hz").get<double>();
  r.sigma_res = j.at("sigma_res").get<double>();
  r.sigma_res_stderr = j.at("sigma_res_stderr").get<double>();
  if (j.contains("half_step")) {
    r.half_step_sigma = number_or_nan(j["half_step"], "sigma_x");
    r.half_step_change = number_or_nan(j["half_step"], "change");
    r.half_step_floor = number_or_nan(j["half_step"], "noise_floor");
  }
  r.cpu_seconds = j.value("cpu_seconds", 0.0);
  r.command = j.value("command", "");
  r.created = j.value("created", "");
  if (j.contains("extensions"))
    for (const json& e : j["extensions"])
      r.extensions.push_back({e.at("created").get<std::string>(), e.at("seeds_per_point").get<int>(),
                              e.at("run_seconds").get<double>(), e.value("command", ""),
                              e.value("frequencies_hz", std::vector<double>{})});
  return r;
}

bool load_reference(const std::string& dir, const Scene& scene, Reference& out, std::string& note) {
  const fs::path p = fs::path(dir) / (scene.name + ".json");
  std::error_code ec;
  if (!fs::is_regular_file(p, ec)) {
    note = fmt::format("no reference ({} missing: pdamp bench --make-reference --scene {})", p.string(),
                       scene.name);
    return false;
  }
  try {
    out = reference_from_json(json::parse(read_text(p)));
  } catch (const std::exception& e) {
    note = fmt::format("reference {} unreadable: {}", p.string(), e.what());
    return false;
  }
  if (out.scene_json != scene_fingerprint(scene.design)) {
    note = fmt::format("reference {} is for other physics than the scene (stale: remake it)", p.string());
    return false;
  }
  return true;
}

double top_selection_bias(const std::vector<ReferencePoint>& points) {
  double top = -std::numeric_limits<double>::infinity(), lo = std::numeric_limits<double>::infinity(),
         hi = -lo;
  int noisy = 0;
  for (const ReferencePoint& p : points) {
    top = std::max(top, p.sigma_x);
    if (!(std::isfinite(p.sigma_x_stderr) && p.sigma_x_stderr > 0)) continue;
    ++noisy;
    lo = std::min(lo, p.sigma_x - 9 * p.sigma_x_stderr);
    hi = std::max(hi, p.sigma_x + 9 * p.sigma_x_stderr);
  }
  if (points.size() < 2) return 0;
  if (noisy != static_cast<int>(points.size()) || !(top > 0)) return nan;
  // The distribution function of the maximum, prod_i Phi((x - m_i) / se_i), and
  // E[max] = lo + integral over [lo, hi] of (1 - F): F is 0 below lo and 1 above hi to 1e-19.
  const auto F = [&](double x) {
    double f = 1;
    for (const ReferencePoint& p : points)
      f *= 0.5 * std::erfc(-(x - p.sigma_x) / (p.sigma_x_stderr * std::numbers::sqrt2));
    return f;
  };
  // Simpson's rule over [lo, hi]: 20000 panels resolve a point whose standard error is 1/100 of
  // the widest's by 11 panels per standard error (references' errors differ by a few times).
  const int n = 20000;
  const double h = (hi - lo) / n;
  double sum = (1 - F(lo)) + (1 - F(hi));
  for (int k = 1; k < n; ++k) sum += (k % 2 ? 4 : 2) * (1 - F(lo + k * h));
  return (lo + sum * h / 3) / top - 1;
}

namespace {

bool lower_sigma(const ReferencePoint& a, const ReferencePoint& b) {
  return a.sigma_x < b.sigma_x;
}

// R_ref, the resonance and its sigma_x: the largest measured point's.
void read_top(Reference& r) {
  const ReferencePoint& top = *std::max_element(r.points.begin(), r.points.end(), lower_sigma);
  r.ratio = top.sigma_x / r.sigma_x0_max;
  r.ratio_stderr = top.sigma_x_stderr / r.sigma_x0_max;
  r.resonance_frequency = top.frequency;
  r.sigma_res = top.sigma_x;
  r.sigma_res_stderr = top.sigma_x_stderr;
}

// The making's seed family, not the bench's seeds: the coarse sweep and the probes run from
// ref_seed, the step check from replicates of ref_seed + 1, the measurement from replicates of
// ref_seed + 2 (reference_measure_seed, which extensions continue).
constexpr std::uint64_t ref_seed = 7777;
static_assert(ref_seed + 2 == reference_measure_seed);

// 1. Locate the band maximum roughly: a coarse sweep with the scene's Verlet. Given frequencies
//    (a top known from another reference) skip it: the step check then runs at their middle
//    one. Returns the frequency the step check runs at.
double locate(Reference& ref, const Scene& scene, const ReferencePlan& plan, const ParallelOptions& po,
              const ProgressSink& log) {
  const double lo = scene.design.excitation.band_lo, hi = scene.design.excitation.band_hi;
  for (double f : plan.frequencies)
    if (f < lo || f > hi)
      throw DesignError(
          fmt::format("--ref-frequencies: {} Hz is outside {}'s band [{}, {}] Hz", f, scene.name, lo, hi));
  ref.locate_periods = plan.locate_periods;
  ref.locate_transient = plan.locate_transient;
  if (!plan.frequencies.empty()) {
    ref.locate_seeds = 0;
    say(log, fmt::format("{}: no coarse sweep: measuring at the {} given frequencies", scene.name,
                         plan.frequencies.size()));
    return plan.frequencies[plan.frequencies.size() / 2];
  }
  ref.locate_seeds = plan.locate_seeds;
  const Design dl =
      with_sim(scene, "verlet", 0, plan.locate_periods, plan.locate_transient, plan.locate_seeds, ref_seed);
  for (const FrequencyResult& f : run_frequencies(dl, band_frequencies(dl, plan.locate_points), po))
    ref.locate.push_back(point_of(f));
  const double top = std::max_element(ref.locate.begin(), ref.locate.end(), lower_sigma)->frequency;
  say(log, fmt::format("{}: located: coarse maximum at {:.4g} Hz ({} points, {} periods, {} seed(s))",
                       scene.name, top, plan.locate_points, plan.locate_periods, plan.locate_seeds));
  return top;
}

// 2. Step convergence, RK4 and Verlet at rising resolutions from the same start, over the
//    longest horizon (from the start, no transient) on which the changes shrink as the step
//    falls: beyond it the trajectories part (chaos) and a change says nothing about the step.

// sigma_x over `horizon` periods at f_c from every check seed: RK4 at each resolution (`res`,
// ascending), Verlet at each but the finest.
struct Trial {
  double horizon = 0;
  std::vector<std::vector<double>> rk4, verlet;  // [seed][resolution]
  std::vector<double> dt;                        // RK4's, per resolution
};

Trial run_trial(const Scene& scene, const std::vector<double>& res, const std::vector<std::uint64_t>& seeds,
                double f_c, double horizon, int threads, const ProgressSink& log) {
  Trial t;
  t.horizon = horizon;
  t.rk4.assign(seeds.size(), {});
  t.verlet.assign(seeds.size(), {});
  // One model per (integrator, resolution); seeds share it.
  std::vector<std::pair<std::string, double>> cfg;
  for (double r : res) cfg.emplace_back("rk4", r);
  for (double r : res)
    if (r < res.back()) cfg.emplace_back("verlet", r);
  std::vector<Model> models;
  for (auto& [integ, r] : cfg) {
    Design dd = with_sim(scene, integ, r, std::max(horizon, 1e-3), 0, 1, ref_seed);
    models.push_back(compile_model(dd, f_c));
  }
  for (size_t c = 0; c < cfg.size(); ++c)
    if (cfg[c].first == "rk4") t.dt.push_back(models[c].dt);
  // Tasks: (config, seed), run in parallel. The lowest-index failure is rethrown; a stop that
  // kept tasks from starting ends the check as it ends a task under way.
  const size_t n_seeds = seeds.size();
  std::vector<double> out(cfg.size() * n_seeds, nan);
  const std::exception_ptr err = parallel_for(
      out.size(), threads,
      [&](size_t i) {
        RunControl ctl;
        ctl.stop = log.stop;
        out[i] = run_one(models[i / n_seeds], seeds[i % n_seeds], ctl).sigma_x;
      },
      log.stop);
  if (err) std::rethrow_exception(err);
  check_stop(log);
  for (size_t c = 0; c < cfg.size(); ++c)
    for (size_t s = 0; s < n_seeds; ++s)
      (cfg[c].first == "rk4" ? t.rk4 : t.verlet)[s].push_back(out[c * n_seeds + s]);
  return t;
}

// Changes on halving the step, resolution by resolution, of one seed's sigma_x.
std::vector<double> changes(const std::vector<double>& v) {
  std::vector<double> c;
  for (size_t i = 0; i + 1 < v.size(); ++i) c.push_back(std::fabs(v[i] / v[i + 1] - 1));
  return c;
}

// Converged: the changes shrink from each resolution to the next (by at least a quarter) for
// every seed.
bool converges(const Trial& t) {
  for (const auto& v : t.rk4) {
    const auto c = changes(v);
    for (size_t i = 0; i + 1 < c.size(); ++i)
      if (!(c[i + 1] <= 0.75 * c[i] || c[i + 1] < 1e-5)) return false;
  }
  return true;
}

// What the step check found: the trial it stands on, whether that establishes the step's
// convergence, the RK4 resolution chosen (an index into `res`) and whether a halving from it
// changed sigma_x by less than 0.1 % for every start.
struct StepCheck {
  Trial best;
  bool established = false;
  int chosen = 0;
  bool within = false;
};

// Sets ref.check_periods, check_spread and the convergence table.
StepCheck check_step(Reference& ref, const Scene& scene, const ReferencePlan& plan,
                     const std::vector<double>& res, double f_c, int threads, const ProgressSink& log) {
  std::vector<double> horizons;
  if (plan.check_periods > 0)
    horizons = {plan.check_periods};
  else
    horizons = {0.5, 1, 2, 4, 8, 16};
  StepCheck out;
  Trial& best = out.best;
  bool have = false, converged = false;
  for (double h : horizons) {
    check_stop(log);
    Trial t = run_trial(scene, res, ref.check_seeds, f_c, h, threads, log);
    const bool ok = converges(t);
    say(log, fmt::format("{}: step check over {} period(s): {}", scene.name, h,
                         res.size() < 3 ? "two resolutions: the change is measured, its shrinking cannot be"
                         : ok           ? "converges"
                                        : "does not converge (chaos)"));
    if (ok || !have) {
      best = std::move(t);
      have = true;
    }
    converged |= ok;
    // Two resolutions always "converge" (there is no second change to compare): longer horizons
    // would only be more chaotic.
    if (!ok || res.size() < 3) break;
  }
  ref.check_periods = best.horizon;
  // The check separates the step's error from chaos only where the changes on halving shrink
  // as the step falls: a change that does not shrink is the trajectories parting (or an impact's
  // onset moving between steps), and on a short horizon it is small at any step. A bed parts
  // from the first tenth of a period (fig9-200: changes of 1e-4 to 6e-4 from 25 to 200 steps
  // per contact, none shrinking), and two resolutions cannot show a shrink at all. The choice
  // below is the same either way (the rule: halving the step changes sigma_x by < 0.1 %); the
  // text says whether the check could tell, and that the half-step measurement is the test.
  out.established = converged && res.size() >= 3;
  out.chosen = static_cast<int>(res.size()) - 1;
  for (int i = 0; i + 1 < static_cast<int>(res.size()); ++i) {
    double worst = 0;
    for (const auto& v : best.rk4) worst = std::max(worst, changes(v)[i]);
    if (worst < 1e-3) {
      out.chosen = i;
      ref.check_spread = worst;
      break;
    }
  }
  out.within = ref.check_spread > 0 || out.chosen + 1 < static_cast<int>(res.size());
  const std::vector<double>& v0 = best.rk4[0];
  const double finest = v0.back();
  for (size_t i = 0; i < res.size(); ++i) {
    ConvergenceRow row{"rk4",
                       res[i],
                       best.dt[i],
                       v0[i],
                       i + 1 < res.size() ? std::fabs(v0[i] / v0[i + 1] - 1) : nan,
                       std::fabs(v0[i] / finest - 1)};
    ref.convergence.push_back(row);
  }
  for (size_t i = 0; i < best.verlet[0].size(); ++i) {
    const std::vector<double>& w = best.verlet[0];
    ConvergenceRow row{"verlet",
                       res[i],
                       best.dt[i],
                       w[i],
                       i + 1 < w.size() ? std::fabs(w[i] / w[i + 1] - 1) : nan,
                       std::fabs(w[i] / finest - 1)};
    ref.convergence.push_back(row);
  }
  return out;
}

// The paragraph ref.how: how convergence was established, and why the measurement's integrator.
std::string how_text(const Reference& ref, const ReferencePlan& plan, const std::vector<double>& res,
                     const StepCheck& check, double est) {
  const double spc_rk4 = res[check.chosen];
  const std::string verlet_note =
      "; Verlet at this resolution is within 0.1 % of the finest RK4 on the check where the table says so";
  const std::string untested = plan.stat_check
                                   ? " (the half-step measurement below is the test)"
                                   : " (the half-step measurement, which is the test, was skipped)";
  const std::string change =
      check.within
          ? fmt::format(
                "RK4 at {} steps per contact changes sigma_x by {:.2g} at most on halving the step (< 0.1 %)",
                spc_rk4, ref.check_spread)
          : fmt::format(
                "No halving changed sigma_x by less than 0.1 % for every start, so RK4's resolution is the "
                "finest, {} steps per contact",
                spc_rk4);
  const std::string verdict =
      check.established
          ? fmt::format(
                "this is the longest horizon of those tried on which the change on halving the step "
                "shrinks as the step falls for every start (further out the trajectories part, chaos, "
                "and a change measures that, not the step). {}",
                change)
      : res.size() < 3
          ? fmt::format(
                "{}; but with two resolutions the check cannot see the change shrink as the step falls, "
                "so it cannot tell the step's error from the trajectories parting (chaos): it does not "
                "establish the step's convergence{}",
                change, untested)
          : fmt::format(
                "on no horizon tried did the change on halving shrink as the step fell for every "
                "start (the trajectories part from the first horizon, chaos, or an impact's onset "
                "moves between steps). {}; but the check does not establish the step's convergence{}",
                change, untested);
  return fmt::format(
      "From {} start(s) at {:.4g} Hz ({}), sigma_x over the first {} period(s) with RK4 at "
      "{} steps per contact: {}. The measurement uses {} at {} steps per contact{}.",
      ref.check_seeds.size(), ref.check_frequency,
      plan.frequencies.empty() ? "the coarse maximum" : "the middle given frequency", check.best.horizon,
      fmt::join(res, ", "), verdict, ref.integrator, ref.steps_per_contact,
      ref.integrator == "rk4" ? ""
      : plan.integrator == "verlet"
          ? fmt::format(" (Verlet as asked, --ref-integrator verlet; RK4 was estimated at {:.0f} CPU s{})",
                        est, verlet_note)
          : fmt::format(" (RK4 was estimated at {:.0f} CPU s, over the budget of {:.0f} s{})", est,
                        plan.budget_seconds, verlet_note));
}

// 3. The measurement's integrator: RK4 at the chosen resolution unless its estimated cost is
//    beyond the budget; then Verlet at the coarsest resolution within 0.1 % of the finest RK4
//    (on every check seed), else at the chosen one. Sets ref.integrator, steps_per_contact, how.
void choose_integrator(Reference& ref, const Scene& scene, const ReferencePlan& plan,
                       const std::vector<double>& res, const StepCheck& check, const ProgressSink& log) {
  const double f_c = ref.check_frequency, spc_rk4 = res[check.chosen];
  const Design probe = with_sim(scene, "rk4", spc_rk4, plan.periods, plan.transient_periods, 1, ref_seed);
  const double sps = seconds_per_particle_step(probe, f_c);
  const Model pm = compile_model(probe, f_c);
  const double est = sps * pm.n * static_cast<double>(pm.total_steps) * plan.fine_points * plan.seeds;
  std::string integ = plan.integrator;
  if (integ == "auto") integ = est <= plan.budget_seconds ? "rk4" : "verlet";
  double spc = spc_rk4;
  if (integ == "verlet") {
    const Trial& best = check.best;
    spc = res.back();
    for (size_t i = 0; i + 1 < res.size(); ++i) {
      double worst = 0;
      for (size_t s = 0; s < best.verlet.size(); ++s)
        worst = std::max(worst, std::fabs(best.verlet[s][i] / best.rk4[s].back() - 1));
      if (worst < 1e-3) {
        spc = res[i];
        break;
      }
    }
  }
  ref.integrator = integ;
  ref.steps_per_contact = spc;
  ref.how = how_text(ref, plan, res, check, est);
  say(log, fmt::format("{}: reference integrator {} at {} steps per contact", scene.name, integ, spc));
}

// 4. Measure around the coarse maximum with the chosen integrator and step; extend while the
//    largest fine point is at an end, then refine around it. Reads R_ref from the points.
void measure(Reference& ref, const Scene& scene, const ReferencePlan& plan, const ParallelOptions& po,
             const ProgressSink& log) {
  const Design& d = scene.design;
  const double fn = d.structure.natural_frequency, lo = d.excitation.band_lo, hi = d.excitation.band_hi;
  const double f_c = ref.check_frequency;
  ref.periods = plan.periods;
  ref.transient_periods = plan.transient_periods;
  ref.seeds = plan.seeds;
  const Design dm = with_sim(scene, ref.integrator, ref.steps_per_contact, plan.periods,
                             plan.transient_periods, plan.seeds, ref_seed + 2);
  ref.measure_settings = measurement_settings(dm);
  const double h = plan.fine_spacing * fn;
  std::vector<double> f;
  const int half = plan.fine_points / 2;
  for (int k = -half; k <= half; ++k) f.push_back(std::clamp(f_c + k * h, lo, hi));
  f.erase(std::unique(f.begin(), f.end()), f.end());
  auto run = [&](const std::vector<double>& fs) {
    check_stop(log);
    for (const FrequencyResult& r : run_frequencies(dm, fs, po)) ref.points.push_back(point_of(r));
    std::sort(ref.points.begin(), ref.points.end(),
              [](auto& a, auto& b) { return a.frequency < b.frequency; });
    say(log, fmt::format("{}: measured {} point(s), {} seeds x {} periods", scene.name, fs.size(), plan.seeds,
                         plan.periods));
  };
  if (!plan.frequencies.empty()) f = plan.frequencies;
  run(f);
  for (int extra = 0; extra < 4 && plan.frequencies.empty(); ++extra) {
    const auto top = std::max_element(ref.points.begin(), ref.points.end(), lower_sigma);
    if (top == ref.points.begin() && top->frequency > lo + 1e-9 * hi)
      run({std::max(lo, top->frequency - h)});
    else if (top == ref.points.end() - 1 && top->frequency < hi - 1e-9 * hi)
      run({std::min(hi, top->frequency + h)});
    else
      break;
  }
  // Refine: halve the spacing around the largest point until it is below plan.resolution x fn
  // or both neighbours are within one combined standard error of it (a flat top, where further
  // points would only pick noise).
  for (int round = 0; round < 12 && plan.frequencies.empty(); ++round) {
    const int i = static_cast<int>(std::max_element(ref.points.begin(), ref.points.end(), lower_sigma) -
                                   ref.points.begin()),
              n = static_cast<int>(ref.points.size());
    if (i == 0 || i == n - 1) break;  // at the band's edge
    const ReferencePoint &L = ref.points[i - 1], &C = ref.points[i], &R = ref.points[i + 1];
    const bool flat = C.sigma_x - L.sigma_x <= std::hypot(C.sigma_x_stderr, L.sigma_x_stderr) &&
                      C.sigma_x - R.sigma_x <= std::hypot(C.sigma_x_stderr, R.sigma_x_stderr);
    std::vector<double> next;
    if (C.frequency - L.frequency > 2 * plan.resolution * fn)
      next.push_back(0.5 * (L.frequency + C.frequency));
    if (R.frequency - C.frequency > 2 * plan.resolution * fn)
      next.push_back(0.5 * (C.frequency + R.frequency));
    if (flat || next.empty()) break;
    run(next);
  }
  read_top(ref);
}

// 5. The statistical step check: the resonance again at half the step, the same seeds and
//    window. With chaos this is the only check that speaks for the long window; its floor is
//    the two standard errors combined (conservative: the same starts correlate them).
void check_half_step(Reference& ref, const Scene& scene, const ReferencePlan& plan, const ParallelOptions& po,
                     const ProgressSink& log) {
  check_stop(log);
  const ReferencePoint top = *std::max_element(ref.points.begin(), ref.points.end(), lower_sigma);
  const Design d2 = with_sim(scene, ref.integrator, 2 * ref.steps_per_contact, plan.periods,
                             plan.transient_periods, plan.seeds, ref_seed + 2);
  const ReferencePoint p2 = point_of(run_frequencies(d2, {top.frequency}, po)[0]);
  ref.half_step_sigma = p2.sigma_x;
  ref.half_step_change = top.sigma_x / p2.sigma_x - 1;
  ref.half_step_floor = std::hypot(top.sigma_x_stderr, p2.sigma_x_stderr) / p2.sigma_x;
  say(log, fmt::format("{}: halving the step at {:.4g} Hz changes sigma_x by {:+.3f} % (floor {:.3f} %)",
                       scene.name, top.frequency, 100 * ref.half_step_change, 100 * ref.half_step_floor));
}

}  // namespace

Reference make_reference(const Scene& scene, const ReferencePlan& plan, int threads,
                         const ProgressSink& log) {
  const double cpu0 = cpu_now();
  const Design& d = scene.design;
  Reference ref;
  ref.scene = scene.name;
  ref.scene_json = scene_fingerprint(d);
  ref.created = now_iso();
  ref.sigma_x0_max =
      sigma_x0_band_max(d.excitation.band_lo, d.excitation.band_hi, d.structure.natural_frequency,
                        d.structure.damping_ratio, d.excitation.amplitude)
          .sigma;
  ParallelOptions po;
  po.threads = threads;
  po.stop = log.stop;
  ref.check_frequency = locate(ref, scene, plan, po, log);
  std::vector<double> res = plan.check_resolutions;
  std::sort(res.begin(), res.end());
  for (int k = 0; k < plan.check_seeds; ++k) ref.check_seeds.push_back(replicate_seed(ref_seed + 1, k));
  const StepCheck check = check_step(ref, scene, plan, res, ref.check_frequency, threads, log);
  choose_integrator(ref, scene, plan, res, check, log);
  measure(ref, scene, plan, po, log);
  if (plan.stat_check) check_half_step(ref, scene, plan, po, log);
  ref.cpu_seconds = cpu_now() - cpu0;
  return ref;
}

ReferencePoint pooled(const ReferencePoint& p, const std::vector<double>& more) {
  // A point added to the reference (with_new_points) has no seeds: the update below then gives
  // the new block's own mean and standard error, which needs two seeds or more.
  if (p.seeds == 0 && more.size() < 2)
    throw std::invalid_argument("pooled: a new point needs two seeds or more");
  if (p.seeds == 1) throw std::invalid_argument("pooled: a point needs two seeds or more");
  if (more.empty()) return p;
  // Mean and sum of squared deviations of the seeds so far, recovered from the stored
  // standard error (stat_of: se^2 = M2 / (n - 1) / n), then Chan's update with the new block.
  const double na = p.seeds;
  const double m2a = p.sigma_x_stderr * p.sigma_x_stderr * na * (na - 1);
  const Stat b = stat_of(more);
  double m2b = 0;
  for (double x : more) m2b += (x - b.mean) * (x - b.mean);
  const double nb = b.n, n = na + nb, delta = b.mean - p.sigma_x;
  ReferencePoint q = p;
  q.seeds = p.seeds + b.n;
  q.sigma_x = p.sigma_x + delta * nb / n;
  const double m2 = m2a + m2b + delta * delta * na * nb / n;
  q.sigma_x_stderr = std::sqrt(m2 / (n - 1) / n);
  q.values.insert(q.values.end(), more.begin(), more.end());  // still the last seeds' values
  return q;
}

json measurement_settings(const Design& d) {
  json s = d.raw.contains("simulation") ? d.raw["simulation"] : json::object();
  s.erase("seed");
  s.erase("replicates");
  return s;
}

Design reference_measure_design(const Scene& scene, const Reference& ref) {
  return with_sim(scene, ref.integrator, ref.steps_per_contact, ref.periods, ref.transient_periods, 1,
                  reference_measure_seed);
}

std::vector<opt::RunTask> extension_tasks(const Reference& ref, const Design& design, int seeds,
                                          const std::vector<double>& at) {
  std::vector<const ReferencePoint*> chosen;
  for (const ReferencePoint& p : ref.points)
    if (at.empty() || std::find(at.begin(), at.end(), p.frequency) != at.end()) chosen.push_back(&p);
  for (double f : at)
    if (std::find_if(ref.points.begin(), ref.points.end(),
                     [&](const ReferencePoint& p) { return p.frequency == f; }) == ref.points.end()) {
      std::vector<std::string> have;
      for (const ReferencePoint& p : ref.points) have.push_back(fmt::format("{}", p.frequency));
      throw std::invalid_argument(
          fmt::format("{} Hz is not one of the reference's points ({} Hz)", f, fmt::join(have, ", ")));
    }
  std::vector<opt::RunTask> tasks;
  for (int k = 0; k < seeds; ++k)
    for (const ReferencePoint* p : chosen) tasks.push_back({&design, p->frequency, p->seeds + k});
  return tasks;
}

Reference with_new_points(const Reference& ref, const Design& scene, const std::vector<double>& add) {
  Reference r = ref;
  const double lo = scene.excitation.band_lo, hi = scene.excitation.band_hi;
  for (double f : add) {
    if (!(f >= lo && f <= hi))
      throw std::invalid_argument(fmt::format("{} Hz is outside the scene's band [{}, {}] Hz", f, lo, hi));
    if (std::any_of(r.points.begin(), r.points.end(),
                    [&](const ReferencePoint& p) { return p.frequency == f; }))
      throw std::invalid_argument(
          fmt::format("{} Hz is already one of the reference's points (--extend-at adds seeds there)", f));
    ReferencePoint p;
    p.frequency = f;
    r.points.insert(std::upper_bound(r.points.begin(), r.points.end(), f,
                                     [](double x, const ReferencePoint& q) { return x < q.frequency; }),
                    p);
  }
  return r;
}

Reference extended(const Reference& ref, const std::vector<opt::RunTask>& tasks,
                   const std::vector<RunResult>& results, const std::string& command) {
  std::vector<double> at;  // the points the runs add to, in the reference's order
  for (const ReferencePoint& p : ref.points)
    if (std::any_of(tasks.begin(), tasks.end(),
                    [&](const opt::RunTask& t) { return t.frequency == p.frequency; }))
      at.push_back(p.frequency);
  if (tasks.size() != results.size() || at.empty() || tasks.size() % at.size() != 0)
    throw std::invalid_argument("extended: results do not match the tasks");
  Reference r = ref;
  if (r.measure_settings.is_null() && !tasks.empty())
    r.measure_settings = measurement_settings(*tasks.front().design);
  for (ReferencePoint& p : r.points) {
    std::vector<double> more;
    for (size_t i = 0; i < tasks.size(); ++i)
      if (tasks[i].frequency == p.frequency) more.push_back(results[i].sigma_x);
    p = pooled(p, more);
  }
  read_top(r);
  r.seeds = r.points.front().seeds;
  for (const ReferencePoint& p : r.points) r.seeds = std::min(r.seeds, p.seeds);
  double seconds = 0;  // of the runs themselves, also those a journal kept from an earlier try
  for (const RunResult& x : results) seconds += x.wall_seconds;
  const int per_point = static_cast<int>(tasks.size() / at.size());
  if (at.size() == ref.points.size()) at.clear();  // every point: the record says nothing more
  r.extensions.push_back({now_iso(), per_point, seconds, command, at});
  return r;
}

}  // namespace pdamp::bench
