// What every pdamp subcommand shares: the design, --set overrides, seed, threads, JSON output.
#pragma once

#include <CLI/CLI.hpp>
#include <atomic>
#include <functional>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "exec/runner.h"
#include "sim/design.h"

namespace pdamp::cli {

// Makes the Runner that a command's simulations go to, for --threads N. main decides: this
// process's threads (empty: opt::local_runner), or in the MPI build the ranks of the job.
using RunnerFactory = std::function<std::unique_ptr<opt::Runner>(int threads)>;

// A command-line value that is out of range: reported like a design error, exit code 2.
class UsageError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

struct Common {
  std::string design_path;
  std::vector<std::string> sets;
  std::optional<std::uint64_t> seed;
  int threads = 0;
  bool json = false;
  // Set by add_run_limits (a command that does not call it keeps these defaults).
  bool force = false;            // --force: run past the resource limits of exec/limits.h
  double time_limit = 0;         // --time-limit SECONDS: stop cleanly after this long; 0 for none
  RunnerFactory runner_factory;  // from main, through add_*_commands; empty: local_runner
};

// The runner for this command's simulations: runner_factory(threads), or local_runner(threads).
// Inline, so that the fuzz targets, which build cli_common.cpp without the runners, link.
inline std::unique_ptr<opt::Runner> make_runner(const Common& c) {
  return c.runner_factory ? c.runner_factory(c.threads) : opt::local_runner(c.threads);
}

void add_common(CLI::App* sub, Common& c);

// Prints a command's JSON answer on stdout, with the version that produced it
// ("pdamp_version") added to an object.
void print_json(nlohmann::json j);

// A check for an option whose value may not be empty: CLI11 takes `--points ""` (an unset
// shell variable) as the option's default, which would run something nobody asked for.
std::string nonempty(const std::string& value);

// --force and --time-limit, for a command that runs simulations. Separate from add_common so a
// command with a --time-limit of its own (optimize, trade) keeps it.
void add_run_limits(CLI::App* sub, Common& c);

// Exit codes of a command stopped before it finished (nothing is written under a final name).
inline constexpr int exit_time_limit = 124;  // --time-limit reached (as timeout(1))
inline constexpr int exit_signal = 130;      // SIGINT or SIGTERM

// --time-limit checked: finite and >= 0 (CLI11 reads "nan"). Throws UsageError.
double time_limit_seconds(const Common& c);

// Refuses, before anything is allocated, a run of `d` at `frequencies` (every replicate) whose
// numbers would mean nothing (DesignError, exec/limits.h check_meaningful) or that is over
// a resource limit unless --force (UsageError naming the design file, with the estimate).
void check_limits(const Common& c, const Design& d, const std::vector<double>& frequencies);

// A message as one line: control characters (a newline in a file name, a key or a --set
// argument) written as \n, \t or \xHH.
std::string one_line(const std::string& message);

// Loads the design with --set and --seed applied. Throws DesignError (or UsageError for --seed),
// its message on one line. With `design`, that JSON is the design and c.design_path its name in
// messages (the Python module's dicts).
Design load(const Common& c, const nlohmann::json* design = nullptr);

// Runs f(); a DesignError it throws that does not name the design file yet (one raised while
// setting up a run, e.g. particles that cannot be placed) is rethrown with the file in front,
// so every design message reads "FILE: PATH: problem".
template <class F>
auto naming_design(const Design& d, F&& f) -> decltype(f()) {
  try {
    return f();
  } catch (const DesignError& e) {
    const std::string what = e.what();
    if (what.rfind(d.source + ":", 0) == 0) throw DesignError(one_line(what), e.path());
    throw DesignError(one_line(d.source + ": " + what), e.path());
  }
}

// Checks that an output file given by `option` (e.g. "--csv") can be created, before any work.
// Throws UsageError: "--csv: PATH: directory /x does not exist".
void check_output(const std::string& option, const std::string& path);

// check_output for each (option, path) with a path, and that no two of them, nor any of them and
// the design file, are the same file (a trace written over the design would destroy it).
void check_outputs(const std::string& design_path,
                   const std::vector<std::pair<std::string, std::string>>& outputs);

// Checks that an output folder given by `option` (e.g. "--vtk") can be made: absent or empty, in a
// writable directory (exec/output.h check_new_folder), and not the folder of any of `files` (the
// other outputs, which would be in it when it is renamed into place). Throws UsageError.
void check_output_folder(const std::string& option, const std::string& path,
                         const std::vector<std::pair<std::string, std::string>>& files);

// The command line that reproduces a run, for reports.
// " --csv 'FILE' --report 'FILE.md'": the output options a user gave, for a reproduce line (the
// outputs shape what a command writes, not its numbers, so they are not in any checkpoint identity).
// CLI11's range check in the tool's own wording: "--threads: must be in [0, 4096] (got 5000)",
// as the design reader words its ranges.
CLI::Validator in_range(double lo, double hi);

std::string output_flags(const std::vector<std::pair<std::string, std::string>>& outputs);
std::string reproduce_line(const std::string& command, const Common& c, const std::string& extra = "");

bool stderr_is_terminal();

// The progress line on stderr. On a terminal, one line rewritten in place; elsewhere (a log, a
// batch job) the same text as a line of its own every 10 s at most, the first after 10 s, so a
// long command shows it is alive and a short one prints nothing. Safe from any thread.
void progress(const std::string& text);
// Clears the terminal's progress line, before an answer or an error is printed.
void end_progress();

// Set by SIGINT/SIGTERM; long commands poll it and stop cleanly.
std::atomic<bool>& stop_flag();
void install_signal_handlers();

}  // namespace pdamp::cli
