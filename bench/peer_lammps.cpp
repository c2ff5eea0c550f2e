#include "bench/peer_lammps.h"

#include <fmt/format.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <numbers>
#include <sstream>
#include <stdexcept>

#include "bench/common.h"
#include "sim/model.h"
#include "sim/run.h"
#include "sim/state.h"

namespace pdamp::bench {

namespace fs = std::filesystem;
using nlohmann::json;
using namespace detail;

namespace {

// Runs a shell command; returns its exit status (-1 when it could not run).
int shell(const std::string& cmd) {
  const int rc = std::system(cmd.c_str());
  if (rc == -1) return -1;
  return WIFEXITED(rc) ? WEXITSTATUS(rc) : -1;
}

// A single-quoted shell word.
std::string quote(const std::string& s) {
  std::string out = "'";
  for (char c : s) out += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return out + "'";
}

// A private temporary folder, removed when it goes out of scope.
struct TempDir {
  fs::path path;
  TempDir() {
    std::string tmpl = (fs::temp_directory_path() / "pdamp-bench-XXXXXX").string();
    if (!mkdtemp(tmpl.data())) throw std::runtime_error("cannot create a temporary folder");
    path = tmpl;
  }
  ~TempDir() {
    std::error_code ec;
    fs::remove_all(path, ec);
  }
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;
};

}  // namespace

std::string default_peer_dir() {
  return (detail::bench_dir() / "peers" / "lammps").string();
}

std::string peer_unavailable(const PeerOptions& o) {
  std::error_code ec;
  if (!fs::is_regular_file(fs::path(o.peer_dir) / "in.damper", ec) ||
      !fs::is_regular_file(fs::path(o.peer_dir) / "in.impact", ec) ||
      !fs::is_regular_file(fs::path(o.peer_dir) / "gen_scene.py", ec))
    return fmt::format("the LAMMPS peer's files (in.damper, in.impact, gen_scene.py) are not in {}",
                       o.peer_dir);
  if (shell(fmt::format("command -v {} > /dev/null 2>&1", quote(o.lmp))) != 0)
    return fmt::format("{} is not installed (apt-get install -y --no-install-recommends lammps)", o.lmp);
  if (shell(fmt::format("command -v {} > /dev/null 2>&1", quote(o.python))) != 0)
    return fmt::format("{} is not installed (gen_scene.py needs it)", o.python);
  return "";
}

bool parse_loop_time(const std::string& log, double& seconds, std::int64_t& steps, int& atoms) {
  const std::string key = "Loop time of ";
  const size_t p = log.rfind(key);
  if (p == std::string::npos) return false;
  std::istringstream in(log.substr(p + key.size()));
  std::string on, procs_word, for_word, steps_word, with_word;
  int procs = 0;
  in >> seconds >> on >> procs >> procs_word >> for_word >> steps >> steps_word >> with_word >> atoms;
  return static_cast<bool>(in) && on == "on" && for_word == "for" && with_word == "with";
}

Design peer_design(const PeerCase& c, const PeerOptions& o, double dt) {
  // LAMMPS moves the walls as prescribed motion, x_w = -A cos(w t), A = 5 mm at 11.4 Hz; pdamp's
  // container hangs on a structure. A heavy, stiff structure (M = 100 kg, fn = 1000 Hz, zeta =
  // 0.1) driven at 11.4 Hz with a = 5 mm follows the base within 0.02 % and is not moved by the
  // particles, so the container moves as LAMMPS's walls do (phase aside).
  const double f = 11.4;
  json j = {
      {"name", fmt::format("lammps-peer-{}", c.n)},
      {"description", "pdamp's side of the LAMMPS peer scene (bench/peer_lammps.cpp, peer_design)"},
      {"structure", {{"mass", 100.0}, {"natural_frequency", 1000.0}, {"damping_ratio", 0.1}}},
      {"excitation", {{"amplitude", 0.005}, {"band", {0.9 * f, 1.1 * f}}}},
      {"container", {{"length", c.dx}, {"width", c.dy}, {"height", c.dz}}},
      {"particles", {{"count", c.n}, {"diameter", c.d}, {"density", 7800}}},
      {"contact",
       {{"restitution", 0.75}, {"friction", 0.05}, {"wall_stiffness", 1.3e5}, {"particle_stiffness", 1.3e5}}},
      {"gravity", 9.81},
      {"simulation",
       {{"periods", o.duration * f},
        {"transient_periods", 0},
        {"integrator", "verlet"},
        {"time_step", dt},
        {"seed", 12345},
        {"replicates", 1}}}};
  return design_from_json(j, "<lammps peer>");
}

ImpactError lammps_impact_error(const PeerOptions& o, ImpactKind kind, double d) {
  TempDir tmp;
  const fs::path in = fs::absolute(fs::path(o.peer_dir) / "in.impact"), out = tmp.path / "out.txt";
  return over_phases(0.75, [&](double ph) {  // in.impact's COR
    const std::string cmd = fmt::format(
        "cd {} && {} -in {} -var MODE {} -var D {} -var DT {} -var PHASE {} -log none -echo none > {} 2>&1",
        quote(tmp.path.string()), quote(o.lmp), quote(in.string()), name(kind), d, o.dt, ph,
        quote(out.string()));
    if (shell(cmd) != 0)
      throw std::runtime_error("lmp failed on in.impact: " + read_text(out).substr(0, 400));
    const std::string text = read_text(out);
    const size_t p = text.rfind("RESTITUTION ");
    if (p == std::string::npos) throw std::runtime_error("in.impact printed no RESTITUTION line");
    return std::stod(text.substr(p + 12));
  });
}

double matched_time_step(const Design& d, const ImpactError& wall, const ImpactError& pair) {
  Design probe = d;
  probe.simulation.time_step = 0;
  probe.simulation.steps_per_contact = 0;
  const double n0 = resolved_steps_per_contact(probe), dt0 = base_time_step(probe);
  double best = dt0;
  // Coarser steps until one is less accurate than LAMMPS on either kind (n >= pi: omega dt <= 1).
  for (double n = n0 - 0.25; n >= std::numbers::pi; n -= 0.25) {
    probe.simulation.time_step = dt0 * n0 / n;
    const ImpactError w = impact_error(probe, ImpactKind::wall), p = impact_error(probe, ImpactKind::pair);
    if (std::fabs(w.worst) > std::fabs(wall.worst) || std::fabs(p.worst) > std::fabs(pair.worst)) break;
    best = probe.simulation.time_step;
  }
  return best;
}

std::vector<PeerResult> run_lammps_peer(const PeerOptions& o) {
  std::vector<PeerResult> out;
  TempDir tmp;
  // Absolute: each lmp runs in a folder of its own.
  const fs::path gen = fs::absolute(fs::path(o.peer_dir) / "gen_scene.py"),
                 in = fs::absolute(fs::path(o.peer_dir) / "in.damper");
  for (const PeerCase& c : o.cases) {
    PeerResult r;
    r.c = c;
    const fs::path dir = tmp.path / fmt::format("s{}", c.n);
    const fs::path err = tmp.path / "err.txt";
    const std::string g =
        fmt::format("{} {} --n {} --d {} --dx {} --dy {} --dz {} --seed 12345 --outdir {} > /dev/null 2> {}",
                    quote(o.python), quote(gen.string()), c.n, c.d, c.dx, c.dy, c.dz, quote(dir.string()),
                    quote(err.string()));
    if (shell(g) != 0) {
      r.note = "gen_scene.py failed: " + read_text(err);
      out.push_back(r);
      continue;
    }
    // pdamp's side: the same spheres, read from positions.csv, at rest, at three steps.
    std::vector<Vec3> spheres;
    {
      std::istringstream csv(read_text(dir / "positions.csv"));
      std::string line;
      std::getline(csv, line);  // id,x,y,z,d
      while (std::getline(csv, line)) {
        std::replace(line.begin(), line.end(), ',', ' ');
        std::istringstream ls(line);
        int id;
        double x, y, z, dd;
        if (ls >> id >> x >> y >> z >> dd) spheres.emplace_back(x, y, z);
      }
    }
    if (static_cast<int>(spheres.size()) != c.n) {
      r.note = fmt::format("positions.csv holds {} spheres, expected {}", spheres.size(), c.n);
      out.push_back(r);
      continue;
    }
    try {
      r.lmp_wall = lammps_impact_error(o, ImpactKind::wall, c.d);
      r.lmp_pair = lammps_impact_error(o, ImpactKind::pair, c.d);
    } catch (const std::runtime_error& e) {
      r.note = e.what();
      out.push_back(r);
      continue;
    }
    const Design base = peer_design(c, o, 0);
    r.same.dt = o.dt;
    r.fine.dt = base_time_step(base);
    r.matched.dt = matched_time_step(base, r.lmp_wall, r.lmp_pair);
    struct Prepared {
      PeerRun* run;
      Design d;
      Model m;
      State s0;
    };
    std::vector<Prepared> runs;
    for (PeerRun* pr : {&r.same, &r.fine, &r.matched}) {
      Design d = peer_design(c, o, pr->dt);
      pr->wall = impact_error(d, ImpactKind::wall);
      pr->pair = impact_error(d, ImpactKind::pair);
      Model m = compile_model(d, 11.4);
      State s0 = initial_state(m, d.simulation.seed);
      for (int i = 0; i < m.n; ++i) s0.p[i] = spheres[i];
      pr->steps = m.total_steps;
      runs.push_back({pr, std::move(d), std::move(m), std::move(s0)});
    }
    const std::string lmp_cmd = fmt::format(
        "cd {} && {} -in {} -var POSFILE {} -var D {} -var DX {} -var DY {} -var DZ {} -var DT {} -var T {} "
        "-var SKIN {} "
        "-var DIAG 0 -var OUTDIR {} -log {} -screen none > /dev/null 2> {}",
        quote(dir.string()), quote(o.lmp), quote(in.string()), quote((dir / "positions.in").string()), c.d,
        c.dx, c.dy, c.dz, o.dt, o.duration, c.skin, quote(dir.string()), quote((dir / "log.lammps").string()),
        quote(err.string()));
    for (int k = 0; k < std::max(1, o.repeats); ++k) {
      check_stop(o.log);
      // LAMMPS.
      if (shell(lmp_cmd) != 0) {
        r.note = "lmp failed: " + read_text(err).substr(0, 400);
        break;
      }
      double secs = 0;
      std::int64_t steps = 0;
      int atoms = 0;
      if (!parse_loop_time(read_text(dir / "log.lammps"), secs, steps, atoms)) {
        r.note = "no 'Loop time of' line in LAMMPS's log";
        break;
      }
      if (atoms != c.n) r.note = fmt::format("LAMMPS ended with {} of {} atoms (some lost)", atoms, c.n);
      r.steps = steps;
      if (!std::isfinite(r.lmp_seconds) || secs < r.lmp_seconds) r.lmp_seconds = secs;
      // pdamp, one thread, at each step.
      std::string times;
      for (Prepared& p : runs) {
        RunControl ctl;
        ctl.stop = o.log.stop;
        const RunResult rr = run_from(p.m, p.s0, p.d.simulation.seed, ctl);
        if (!std::isfinite(p.run->seconds) || rr.wall_seconds < p.run->seconds)
          p.run->seconds = rr.wall_seconds;
        p.run->steps = rr.steps;
        times += fmt::format(", pdamp {:.2f} s at dt {:.3g} s", rr.wall_seconds, p.run->dt);
      }
      say(o.log, fmt::format("peer {} particles, try {}: LAMMPS {:.2f} s{}", c.n, k + 1, secs, times));
    }
    if (std::isfinite(r.lmp_seconds) && r.lmp_seconds > 0) {
      r.lmp_rate = static_cast<double>(c.n) * r.steps / r.lmp_seconds;
      r.per_second_default = r.lmp_seconds / r.fine.seconds;
      r.per_second_matched = r.lmp_seconds / r.matched.seconds;
    }
    if (std::isfinite(r.same.seconds) && r.same.seconds > 0)
      r.pdamp_rate = static_cast<double>(c.n) * r.same.steps / r.same.seconds;
    if (std::isfinite(r.lmp_rate) && std::isfinite(r.pdamp_rate)) r.ratio = r.pdamp_rate / r.lmp_rate;
    out.push_back(r);
  }
  return out;
}

std::string peer_table(const std::vector<PeerResult>& r) {
  auto err = [](const ImpactError& w, const ImpactError& p) {
    return fmt::format("{:+.2f}/{:+.2f}", 100 * w.worst, 100 * p.worst);
  };
  std::string out = fmt::format("  {:>5} {:>10} {:>13} {:>8} {:>9} {:>9} {:>13} {:>8} {:>9} {:>13} {:>8}\n",
                                "N", "LAMMPS [s]", "e err % w/p", "ratio/ps", "dt", "pdamp [s]",
                                "e err % w/p", "ratio/s", "dt", "e err % w/p", "ratio/s");
  out += fmt::format("  {:>5} {:>10} {:>13} {:>8} {:>33} {:>32}\n", "", "", "(its step)", "(same dt)",
                     "--- pdamp's default step ---", "--- as accurate as LAMMPS ---");
  for (const PeerResult& p : r) {
    out += fmt::format("  {:>5} {:>10} {:>13} {:>8} {:>9} {:>9} {:>13} {:>8} {:>9} {:>13} {:>8}\n", p.c.n,
                       num(p.lmp_seconds, "{:.3f}"), err(p.lmp_wall, p.lmp_pair), num(p.ratio, "{:.2f}"),
                       num(p.fine.dt, "{:.3g}"), num(p.fine.seconds, "{:.3f}"), err(p.fine.wall, p.fine.pair),
                       num(p.per_second_default, "{:.2f}"), num(p.matched.dt, "{:.3g}"),
                       err(p.matched.wall, p.matched.pair), num(p.per_second_matched, "{:.2f}"));
    if (!p.note.empty()) out += fmt::format("         note: {}\n", p.note);
  }
  out +=
      "  e err: the worst of 8 onset phases of a head-on wall / pair impact, returned e against the "
      "request;\n"
      "  ratio/ps: pdamp's particle-steps per second over LAMMPS's at LAMMPS's step; ratio/s: LAMMPS's time\n"
      "  over pdamp's for the same simulated time.\n";
  return out;
}

json to_json(const std::vector<PeerResult>& r, const PeerOptions& o) {
  auto impact = [](const ImpactError& w, const ImpactError& p) {
    return json{{"wall", {{"worst", w.worst}, {"mean", w.mean}}},
                {"pair", {{"worst", p.worst}, {"mean", p.mean}}}};
  };
  auto run = [&](const PeerRun& pr) {
    return json{{"dt", pr.dt},
                {"steps", pr.steps},
                {"seconds", number_or_null(pr.seconds)},
                {"restitution_error", impact(pr.wall, pr.pair)}};
  };
  json rows = json::array();
  for (const PeerResult& p : r)
    rows.push_back({{"particles", p.c.n},
                    {"diameter", p.c.d},
                    {"box", {p.c.dx, p.c.dy, p.c.dz}},
                    {"steps", p.steps},
                    {"lammps_seconds", number_or_null(p.lmp_seconds)},
                    {"lammps_particle_steps_per_second", number_or_null(p.lmp_rate)},
                    {"lammps_restitution_error", impact(p.lmp_wall, p.lmp_pair)},
                    {"pdamp_same_step", run(p.same)},
                    {"pdamp_particle_steps_per_second", number_or_null(p.pdamp_rate)},
                    {"ratio_per_particle_step", number_or_null(p.ratio)},
                    {"pdamp_default_step", run(p.fine)},
                    {"ratio_per_simulated_second_default", number_or_null(p.per_second_default)},
                    {"pdamp_matched_step", run(p.matched)},
                    {"ratio_per_simulated_second_matched", number_or_null(p.per_second_matched)},
                    {"note", p.note}});
  return {{"peer", "lammps"},
          {"dt", o.dt},
          {"duration_s", o.duration},
          {"repeats", o.repeats},
          {"positions", "the same spheres: gen_scene.py's positions.csv read by pdamp"},
          {"threads", 1},
          {"cases", rows}};
}

}  // namespace pdamp::bench
