#include "bench/memory.h"

#include <fcntl.h>
#include <fmt/format.h>
#include <spawn.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <exception>
#include <filesystem>

#include "bench/common.h"
#include "exec/limits.h"
#include "sim/design.h"

namespace pdamp::memory {

using nlohmann::json;
namespace fs = std::filesystem;

namespace {

const std::vector<std::string> kShort = {"simulation.periods=1", "simulation.transient_periods=0",
                                         "simulation.settle_periods=0", "simulation.replicates=1"};

std::string mib(double bytes) {
  return fmt::format("{:.1f} MiB", bytes / (1024.0 * 1024.0));
}

std::vector<std::string> command_of(const Case& c, const std::string& exe) {
  std::vector<std::string> v = {
      exe, "simulate", c.file, "--frequency", fmt::format("{:g}", c.frequency), "--threads", "1"};
  for (const std::string& s : c.sets) {
    v.push_back("--set");
    v.push_back(s);
  }
  return v;
}

}  // namespace

std::vector<Case> cases() {
  const fs::path root = (bench::detail::bench_dir() / "..").lexically_normal();
  auto at = [&](const char* rel) { return (root / rel).lexically_normal().string(); };
  Case fig10;
  fig10.name = "saeki2005-fig10";
  fig10.what = "the largest shipped design: 5 cylinders of 192 acrylic balls, 960 in all";
  fig10.file = at("designs/saeki2005-fig10.json");
  fig10.sets = kShort;
  fig10.frequency = 10;
  Case bed;
  bed.name = "bed-2000";
  bed.what = "2000 acrylic balls of 6 mm in a 52 x 200 x 80 mm box (bed-1000 twice as wide)";
  bed.file = at("bench/scenes/bed-1000.json");
  bed.sets = {"particles.count=2000", "container.width=0.200", "structure.mass=2.9257788"};
  bed.sets.insert(bed.sets.end(), kShort.begin(), kShort.end());
  bed.frequency = 10;
  return {fig10, bed};
}

Child run_child(const std::vector<std::string>& argv) {
  Child c;
  std::vector<char*> args;
  for (const std::string& a : argv) args.push_back(const_cast<char*>(a.c_str()));
  args.push_back(nullptr);
  posix_spawn_file_actions_t fa;
  posix_spawn_file_actions_init(&fa);
  posix_spawn_file_actions_addopen(&fa, STDOUT_FILENO, "/dev/null", O_WRONLY, 0);
  posix_spawn_file_actions_addopen(&fa, STDERR_FILENO, "/dev/null", O_WRONLY, 0);
  const auto t0 = std::chrono::steady_clock::now();
  pid_t pid = 0;
  const int rc = posix_spawn(&pid, args[0], &fa, nullptr, args.data(), environ);
  posix_spawn_file_actions_destroy(&fa);
  if (rc != 0) return c;
  int status = 0;
  rusage ru{};
  if (wait4(pid, &status, 0, &ru) != pid) return c;
  c.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  c.status = status;
  c.peak_bytes = 1024.0 * static_cast<double>(ru.ru_maxrss);  // Linux: kilobytes
  return c;
}

Child floor(const std::string& exe) {
  return run_child({exe, "--version"});
}

Outcome measure(const Case& c, const std::string& exe) {
  Outcome o;
  const std::vector<std::string> argv = command_of(c, exe);
  o.command = "pdamp";
  for (size_t i = 1; i < argv.size(); ++i) o.command += " " + argv[i];
  try {
    std::vector<Override> ov;
    for (const std::string& s : c.sets) ov.push_back(parse_override(s));
    const Design d = load_design(c.file, ov);
    o.estimate_bytes = estimate_run(d, {c.frequency}, 1).bytes;
  } catch (const std::exception& e) {
    o.error = e.what();
    return o;
  }
  const Child ch = run_child(argv);
  o.peak_bytes = ch.peak_bytes;
  o.seconds = ch.seconds;
  if (ch.status == -1)
    o.error = fmt::format("{} could not be started", exe);
  else if (!WIFEXITED(ch.status) || WEXITSTATUS(ch.status) != 0)
    o.error = WIFEXITED(ch.status) ? fmt::format("exit code {}", WEXITSTATUS(ch.status))
                                   : fmt::format("killed by signal {}", WTERMSIG(ch.status));
  return o;
}

std::string table(const std::vector<Case>& cases, const std::vector<Outcome>& out, const Child& fl) {
  std::string t = fmt::format("{:<16} {:>12} {:>12} {:>12} {:>9} {:>8}  {}\n", "case", "peak RSS",
                              "less floor", "estimate", "peak/est", "wall [s]", "command");
  for (size_t i = 0; i < cases.size(); ++i) {
    const Outcome& o = out[i];
    if (!o.error.empty()) {
      t += fmt::format("{:<16} FAILED: {}  ({})\n", cases[i].name, o.error, o.command);
      continue;
    }
    t += fmt::format("{:<16} {:>12} {:>12} {:>12} {:>9.2f} {:>8.1f}  {}\n", cases[i].name, mib(o.peak_bytes),
                     mib(o.peak_bytes - fl.peak_bytes), mib(o.estimate_bytes),
                     o.estimate_bytes > 0 ? o.peak_bytes / o.estimate_bytes : 0.0, o.seconds, o.command);
  }
  t += fmt::format(
      "\nfloor (pdamp --version: the binary and its libraries, no design) {}. Peak RSS: the child's "
      "ru_maxrss, one thread; estimate: exec/limits.h estimate_run, Model + State + Scratch of the run.\n",
      mib(fl.peak_bytes));
  for (size_t i = 0; i < cases.size(); ++i) t += fmt::format("  {}: {}\n", cases[i].name, cases[i].what);
  return t;
}

json to_json(const std::vector<Case>& cases, const std::vector<Outcome>& out, const Child& fl) {
  json rows = json::array();
  for (size_t i = 0; i < cases.size(); ++i)
    rows.push_back({{"case", cases[i].name},
                    {"what", cases[i].what},
                    {"command", out[i].command},
                    {"peak_bytes", out[i].peak_bytes},
                    {"peak_less_floor_bytes", out[i].peak_bytes - fl.peak_bytes},
                    {"estimate_bytes", out[i].estimate_bytes},
                    {"wall_seconds", out[i].seconds},
                    {"error", out[i].error}});
  return {{"floor_bytes", fl.peak_bytes}, {"cases", rows}};
}

}  // namespace pdamp::memory
