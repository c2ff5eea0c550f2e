#include "app/cli_common.h"

#include <fmt/format.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <csignal>
#include <filesystem>
#include <iostream>
#include <mutex>

#include "exec/limits.h"
#include "exec/output.h"

namespace pdamp::cli {

std::string nonempty(const std::string& value) {
  return value.empty() ? "must not be empty" : "";
}

void print_json(nlohmann::json j) {
  if (j.is_object()) j["pdamp_version"] = PDAMP_VERSION;
  std::cout << j.dump(2) << "\n";
}

void add_common(CLI::App* sub, Common& c) {
  sub->add_option("design", c.design_path, "Design file (JSON)")->required();
  sub->add_option("--set", c.sets, "Override a design field, PATH=VALUE (repeatable)");
  // The check reads the text as a signed number, so "-1" is refused rather than wrapped to 2^64 - 1.
  sub->add_option("--seed", c.seed, "Seed of the initial positions (simulation.seed)")
      ->check(nonempty)
      ->check(in_range(0, 0x1p53));
  sub->add_option("--threads", c.threads, "Worker threads (default: all cores)")
      ->check(nonempty)
      ->check(in_range(0, 4096));
  sub->add_flag("--json", c.json, "Print one JSON object on stdout");
}

void add_run_limits(CLI::App* sub, Common& c) {
  sub->add_flag("--force", c.force,
                "Run even when the estimated memory or wall time (a day) is over the limits");
  sub->add_option("--time-limit", c.time_limit, "Stop cleanly after SECONDS of wall-clock time (0: no limit)")
      ->check(nonempty);
}

double time_limit_seconds(const Common& c) {
  if (!std::isfinite(c.time_limit) || c.time_limit < 0)
    throw UsageError(
        fmt::format("--time-limit: must be a finite number of seconds >= 0 (got {})", c.time_limit));
  return c.time_limit;
}

std::string one_line(const std::string& message) {
  std::string out;
  out.reserve(message.size());
  for (unsigned char ch : message) {
    if (ch == '\n')
      out += "\\n";
    else if (ch == '\t')
      out += "\\t";
    else if (ch < 0x20 || ch == 0x7f)
      out += fmt::format("\\x{:02x}", ch);
    else
      out += static_cast<char>(ch);
  }
  return out;
}

Design load(const Common& c, const nlohmann::json* design) {
  try {
    std::vector<Override> ov;
    for (const std::string& s : c.sets) ov.push_back(parse_override(s));
    if (c.seed) {
      // The design's own range for simulation.seed: seeds travel through JSON, exact to 2^53.
      constexpr std::uint64_t max_seed = std::uint64_t{1} << 53;
      if (*c.seed > max_seed)
        throw UsageError(fmt::format("--seed: must be in [0, {}] (got {})", max_seed, *c.seed));
      ov.push_back({"simulation.seed", nlohmann::json(*c.seed)});
    }
    return design ? load_design_json(*design, c.design_path, ov) : load_design(c.design_path, ov);
  } catch (const DesignError& e) {
    // The reader quotes file names, keys and --set arguments as given; any of them may hold a
    // newline, and the promise is one line on stderr.
    const std::string line = one_line(e.what());
    if (line == e.what()) throw;
    throw DesignError(line, e.path());
  }
}

void check_limits(const Common& c, const Design& d, const std::vector<double>& frequencies) {
  naming_design(d, [&] {
    check_meaningful(d, frequencies);
    return 0;
  });
  const ResourceLimits limits;
  try {
    const RunEstimate e = estimate_run(d, frequencies, c.threads);
    check_resources(e, limits, c.force);
    if (e.particle_steps > limits.timed_above && !frequencies.empty()) {
      // Timed on the design itself: the rate depends on its contacts, its step and this machine.
      const double rate = measure_rate(d, frequencies[frequencies.size() / 2]);
      check_time(e, rate, limits, c.force);
      fmt::print(stderr, "{}: estimated {} on {:g} thread(s) ({})\n", one_line(d.source),
                 human_seconds(estimated_seconds(e, rate)), std::max(e.concurrent, 1.0), describe(e));
    }
  } catch (const ResourceError& e) {
    throw UsageError(one_line(fmt::format("{}: {}", d.source, e.what())));
  }
}

void check_output(const std::string& option, const std::string& path) {
  try {
    check_writable(path);
  } catch (const std::runtime_error& e) {
    throw UsageError(one_line(fmt::format("{}: {}", option, e.what())));
  }
}

void check_outputs(const std::string& design_path,
                   const std::vector<std::pair<std::string, std::string>>& outputs) {
  namespace fs = std::filesystem;
  auto same = [](const std::string& a, const std::string& b) {
    std::error_code ec1, ec2;
    const fs::path pa = fs::weakly_canonical(a, ec1), pb = fs::weakly_canonical(b, ec2);
    return !ec1 && !ec2 && pa == pb;
  };
  for (size_t i = 0; i < outputs.size(); ++i) {
    const auto& [option, path] = outputs[i];
    if (path.empty()) continue;
    check_output(option, path);
    if (same(path, design_path))
      throw UsageError(
          one_line(fmt::format("{}: {}: is the design file; choose another output", option, path)));
    for (size_t k = 0; k < i; ++k)
      if (!outputs[k].second.empty() && same(path, outputs[k].second))
        throw UsageError(one_line(fmt::format("{}: {}: is also the {} file; choose another output", option,
                                              path, outputs[k].first)));
  }
}

void check_output_folder(const std::string& option, const std::string& path,
                         const std::vector<std::pair<std::string, std::string>>& files) {
  namespace fs = std::filesystem;
  if (path.empty()) return;
  try {
    check_new_folder(path);
  } catch (const std::runtime_error& e) {
    throw UsageError(one_line(fmt::format("{}: {}", option, e.what())));
  }
  std::error_code ec;
  fs::path folder = fs::weakly_canonical(path, ec);
  if (!folder.has_filename()) folder = folder.parent_path();  // "out/"
  for (const auto& [other, file] : files) {
    if (file.empty() || ec) continue;
    std::error_code ec2;
    const fs::path p = fs::weakly_canonical(file, ec2);
    if (ec2) continue;
    if (p == folder)
      throw UsageError(
          one_line(fmt::format("{}: {}: is also the {} file; choose another output", option, path, other)));
    if (p.parent_path() == folder)
      throw UsageError(one_line(fmt::format("{}: {}: would hold the {} file {}; choose another output",
                                            option, path, other, file)));
  }
}

namespace {
// 4096, 1e-06, 9007199254740992: integers as integers, the rest in the shortest form.
std::string bound_text(double v) {
  if (v == std::floor(v) && std::fabs(v) < 1e16) return fmt::format("{}", static_cast<long long>(v));
  return fmt::format("{}", v);
}
}  // namespace

CLI::Validator in_range(double lo, double hi) {
  const std::string range = fmt::format("[{}, {}]", bound_text(lo), bound_text(hi));
  return CLI::Validator(
      [lo, hi, range](std::string& s) -> std::string {
        double v = 0;
        if (!CLI::detail::lexical_cast(s, v) || !(v >= lo && v <= hi))
          return fmt::format("must be in {} (got {})", range, one_line(s));
        return {};
      },
      "in " + range);
}

std::string output_flags(const std::vector<std::pair<std::string, std::string>>& outputs) {
  std::string s;
  for (const auto& [option, value] : outputs)
    if (!value.empty()) s += fmt::format(" {} '{}'", option, value);
  return s;
}

std::string reproduce_line(const std::string& command, const Common& c, const std::string& extra) {
  std::string s = fmt::format("pdamp {} {}", command, c.design_path);
  for (const std::string& o : c.sets) s += fmt::format(" --set '{}'", o);
  if (c.seed) s += fmt::format(" --seed {}", *c.seed);
  if (c.force) s += " --force";
  if (!extra.empty()) s += (extra.front() == ' ' ? "" : " ") + extra;
  return s;
}

bool stderr_is_terminal() {
  return isatty(STDERR_FILENO) == 1;
}

namespace {
struct ProgressLine {
  std::mutex mu;
  bool dirty = false;  // a terminal line is showing
  std::chrono::steady_clock::time_point next = std::chrono::steady_clock::now() + std::chrono::seconds(10);
};
ProgressLine& progress_state() {
  static ProgressLine p;  // the one stderr this process has
  return p;
}
}  // namespace

void progress(const std::string& text) {
  ProgressLine& p = progress_state();
  const std::lock_guard<std::mutex> lock(p.mu);
  if (stderr_is_terminal()) {
    fmt::print(stderr, "\r\033[K{}", text);
    p.dirty = true;
    return;
  }
  const auto now = std::chrono::steady_clock::now();
  if (now < p.next) return;
  p.next = now + std::chrono::seconds(10);
  fmt::print(stderr, "pdamp: {}\n", text);
}

void end_progress() {
  ProgressLine& p = progress_state();
  const std::lock_guard<std::mutex> lock(p.mu);
  if (p.dirty) fmt::print(stderr, "\r\033[K");
  p.dirty = false;
}

std::atomic<bool>& stop_flag() {
  static std::atomic<bool> flag{false};  // the one process-wide fact a signal handler may set
  return flag;
}

namespace {
// The first SIGINT or SIGTERM asks the command to stop cleanly (it finishes or abandons the runs
// in flight and says what it kept); a second one exits at once with 130. Either way the
// checkpoint on disk stays valid: its records are appended whole and synced, and a reader drops
// a torn last line. Only async-signal-safe calls here: a lock-free atomic and _exit.
std::atomic<int> signals_seen{0};
static_assert(std::atomic<int>::is_always_lock_free);
extern "C" void on_signal(int) {
  if (signals_seen.fetch_add(1) > 0) _exit(exit_signal);
  stop_flag().store(true);
}
}  // namespace

void install_signal_handlers() {
  std::signal(SIGINT, on_signal);
  std::signal(SIGTERM, on_signal);
}

}  // namespace pdamp::cli
