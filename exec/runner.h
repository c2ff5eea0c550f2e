// Where simulations run. Every multi-run command reduces to tasks (a design, a frequency, a
// replicate) whose results depend on nothing else, so the commands hand their tasks to a Runner
// and never ask where or in which order they ran: on this process's threads (local_runner),
// from a checkpoint of an earlier run (with_journal), or on other MPI ranks (exec/mpi.h).
// Results come back in task order, so every number is the same whichever runner produced it.
#pragma once

#include <atomic>
#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "sim/design.h"
#include "sim/run.h"

namespace pdamp::opt {

struct RunTask {
  const Design* design = nullptr;  // alive until run() returns
  double frequency = 0;            // [Hz]
  int replicate = 0;               // seed = replicate_seed(design->simulation.seed, replicate)
  std::uint64_t seed() const { return replicate_seed(design->simulation.seed, replicate); }
};

// Thrown by run() when the stop flag ended it before every task finished.
class StoppedError : public StopRequested {
 public:
  StoppedError() : StopRequested("stopped before the runs finished") {}
};

class Runner {
 public:
  virtual ~Runner() = default;
  // Runs every task and returns the results in task order. Safe to call from several threads
  // at once. `stop`, when set, abandons what has not finished (StoppedError). A task that fails
  // makes run() throw the error of the first failed task in task order once the others ended;
  // `done` (serialised, any thread) is called for each task that finished, failed ones not.
  virtual std::vector<RunResult> run(
      const std::vector<RunTask>& tasks, const std::atomic<bool>* stop,
      const std::function<void(size_t index, const RunResult&)>& done = {}) = 0;
  // How many tasks it runs at once (threads, times ranks).
  virtual int slots() const = 0;
};

// Tasks on `threads` threads of this process (0: all cores), a pool per call.
std::unique_ptr<Runner> local_runner(int threads);

// A runner that hands every call to `inner`, which the caller keeps alive and owns (so that a
// journal can sit in front of a runner it does not own).
std::unique_ptr<Runner> borrowed_runner(Runner& inner);

// One task as the local runner runs it: the model compiled at the frequency, run_one from the
// replicate's seed. Throws DesignError or SimulationError.
RunResult run_task(const Design& d, double frequency, int replicate, const std::atomic<bool>* stop);

// The identity of a task: a hash of everything that decides its result (the design's physics
// and simulation settings, the frequency, the seed), 16 hex digits.
std::string task_key(const RunTask& t);

// RunResult to and from JSON, exactly (doubles round-trip, so a result read back is the result).
nlohmann::json result_to_json(const RunResult& r);
// An impact tally's counts and impulses, as result_to_json writes them.
nlohmann::json tally_json(const ImpactTally& t);
// Every key read and checked: one missing, unknown, of the wrong kind or out of what a run can
// give (a non-finite number, a negative count or sigma_x, no steps) is refused with
// std::invalid_argument naming it.
RunResult result_from_json(const nlohmann::json& j);

// The checkpoint every resumable command keeps (sweep, optimize, trade, study, the bench's
// reference extension): a file of one JSON line per finished run (its task_key and result),
// after a header line naming the tool version and `identity` (the command's design and
// settings). Tasks found in it are not run again; new results are appended as they finish and
// flushed, so a run killed at any point loses only the runs in progress, and a command that
// reduces the same runs in the same order gives the same answer resumed or not. `resume` false
// starts a new file (an existing one is replaced); true reads it first and refuses
// (std::runtime_error naming the file) one written for another identity or version. A last
// line cut short by a kill is dropped, said on stderr, and its run is run again; any other line
// that is not a finished run (not JSON, a result result_from_json refuses, a malformed key) is
// damage or an edit, and the file is refused, as it is when a task finds a run of another
// frequency or seed under its key.
struct JournalInfo {
  int held = 0;      // finished runs the file held when it was opened
  int reused = 0;    // tasks answered from the file
  int appended = 0;  // tasks run and written
};
std::unique_ptr<Runner> with_journal(std::unique_ptr<Runner> inner, const std::string& path,
                                     const std::string& identity, bool resume, JournalInfo* info = nullptr);

// The journal's reader and header, which with_journal uses with the version PDAMP_VERSION (a
// fuzz target, tests/fuzz/fuzz_journal.cpp, with its own).
struct JournalRecord {
  std::string key;  // the task_key
  RunResult result;
  std::string line;  // as the file holds it, to be written back unchanged
};
struct JournalContents {
  std::vector<JournalRecord> records;  // in file order, one per key (the first)
  bool torn = false;                   // a last line cut short was dropped
};
// The records of a checkpoint's whole text; an empty text holds none. Throws std::runtime_error
// of one line, starting "PATH: ", for a file that is not a checkpoint of this version, format and
// identity, or is damaged or edited.
JournalContents read_journal(const std::string& text, const std::string& path, const std::string& version,
                             const std::string& identity);
// The header line (no newline) of a checkpoint for `version` and `identity`.
std::string journal_header(const std::string& version, const std::string& identity);

}  // namespace pdamp::opt
