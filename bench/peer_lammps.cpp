#include "bench/peer_lammps.h"

#include <fmt/format.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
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
      !fs::is_regular_file(fs::path(o.peer_dir) / "gen_scene.py", ec))
    return fmt::format("the LAMMPS peer's files (in.damper, gen_scene.py) are not in {}", o.peer_dir);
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

Design peer_design(const PeerCase& c, const PeerOptions& o) {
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
        {"time_step", o.dt},
        {"seed", 12345},
        {"replicates", 1}}}};
  return design_from_json(j, "<lammps peer>");
}

std::vector<PeerResult> run_lammps_peer(const PeerOptions& o) {
  std::vector<PeerResult> out;
  TempDir tmp;
  const fs::path gen = fs::path(o.peer_dir) / "gen_scene.py", in = fs::path(o.peer_dir) / "in.damper";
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
    // pdamp's side: the same spheres, read from positions.csv, at rest.
    const Design d = peer_design(c, o);
    const Model m = compile_model(d, 11.4);
    State s0 = initial_state(m, d.simulation.seed);
    {
      std::istringstream csv(read_text(dir / "positions.csv"));
      std::string line;
      std::getline(csv, line);  // id,x,y,z,d
      int i = 0;
      while (std::getline(csv, line) && i < m.n) {
        std::replace(line.begin(), line.end(), ',', ' ');
        std::istringstream ls(line);
        int id;
        double x, y, z, dd;
        if (ls >> id >> x >> y >> z >> dd) s0.p[i++] = Vec3(x, y, z);
      }
      if (i != m.n) {
        r.note = fmt::format("positions.csv holds {} spheres, expected {}", i, m.n);
        out.push_back(r);
        continue;
      }
    }
    r.pdamp_dt = m.dt;
    r.pdamp_steps = m.total_steps;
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
      // pdamp, one thread.
      RunControl ctl;
      ctl.stop = o.log.stop;
      const RunResult rr = run_from(m, s0, d.simulation.seed, ctl);
      if (!std::isfinite(r.pdamp_seconds) || rr.wall_seconds < r.pdamp_seconds)
        r.pdamp_seconds = rr.wall_seconds;
      r.pdamp_steps = rr.steps;
      say(o.log, fmt::format("peer {} particles, try {}: LAMMPS {:.2f} s, pdamp {:.2f} s", c.n, k + 1, secs,
                             rr.wall_seconds));
    }
    if (std::isfinite(r.lmp_seconds) && r.lmp_seconds > 0)
      r.lmp_rate = static_cast<double>(c.n) * r.steps / r.lmp_seconds;
    if (std::isfinite(r.pdamp_seconds) && r.pdamp_seconds > 0)
      r.pdamp_rate = static_cast<double>(c.n) * r.pdamp_steps / r.pdamp_seconds;
    if (std::isfinite(r.lmp_rate) && std::isfinite(r.pdamp_rate)) r.ratio = r.pdamp_rate / r.lmp_rate;
    out.push_back(r);
  }
  return out;
}

std::string peer_table(const std::vector<PeerResult>& r) {
  std::string out = fmt::format("  {:>6} {:>9} {:>11} {:>9} {:>11} {:>12} {:>12} {:>7}\n", "N", "steps",
                                "LAMMPS [s]", "pdamp [s]", "pdamp dt", "LAMMPS ps/s", "pdamp ps/s", "ratio");
  for (const PeerResult& p : r) {
    out +=
        fmt::format("  {:>6} {:>9} {:>11} {:>9} {:>11} {:>12} {:>12} {:>7}\n", p.c.n, p.steps,
                    num(p.lmp_seconds, "{:.3f}"), num(p.pdamp_seconds, "{:.3f}"), num(p.pdamp_dt, "{:.4g}"),
                    num(p.lmp_rate, "{:.3g}"), num(p.pdamp_rate, "{:.3g}"), num(p.ratio, "{:.2f}"));
    if (!p.note.empty()) out += fmt::format("         note: {}\n", p.note);
  }
  return out;
}

json to_json(const std::vector<PeerResult>& r, const PeerOptions& o) {
  json rows = json::array();
  for (const PeerResult& p : r)
    rows.push_back({{"particles", p.c.n},
                    {"diameter", p.c.d},
                    {"box", {p.c.dx, p.c.dy, p.c.dz}},
                    {"steps", p.steps},
                    {"lammps_seconds", number_or_null(p.lmp_seconds)},
                    {"lammps_particle_steps_per_second", number_or_null(p.lmp_rate)},
                    {"pdamp_seconds", number_or_null(p.pdamp_seconds)},
                    {"pdamp_particle_steps_per_second", number_or_null(p.pdamp_rate)},
                    {"pdamp_dt", p.pdamp_dt},
                    {"pdamp_steps", p.pdamp_steps},
                    {"ratio", number_or_null(p.ratio)},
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
