// Peak resident memory of runs, measured against the resource estimate (exec/limits.h,
// estimate_run) that refuses a design before anything is allocated.
//
// Each case runs `pdamp simulate` as a child process of the binary itself (its own path,
// /proc/self/exe), on one thread, and reads the child's peak resident set (ru_maxrss from
// wait4), so that no case's peak hides another's and the parent's own memory counts in none.
// A child that prints its version and exits gives the floor: what the binary and its libraries
// hold before any design is read, which the estimate (Model, State and Scratch only) leaves out.
#pragma once

#include <nlohmann/json.hpp>
#include <string>
#include <vector>

namespace pdamp::memory {

// A shipped design file and the --set overrides that make it the case, so that the child's
// command line runs by hand as it stands.
struct Case {
  std::string name;
  std::string what;               // one line: what it is
  std::string file;               // the design file
  std::vector<std::string> sets;  // PATH=VALUE overrides
  double frequency = 0;           // [Hz]
};

// The largest shipped design by particle count (designs/saeki2005-fig10.json: 5 cavities of 192
// balls, 960 in all) and a 2000-ball bed (bench/scenes/bed-1000.json twice as wide, with twice
// the structure's mass), each 1 period from rest, one replicate.
std::vector<Case> cases();

struct Outcome {
  double peak_bytes = 0;      // the child's ru_maxrss
  double estimate_bytes = 0;  // estimate_run(design, {frequency}, 1).bytes
  double seconds = 0;         // the child's wall time
  std::string command;        // what the child ran, to run by hand
  std::string error;          // a child that did not exit 0, in words
};

// Peak resident memory [bytes] and exit status of `argv` run as a child (stdout and stderr to
// /dev/null); status is the wait status, -1 where it could not be started.
struct Child {
  double peak_bytes = 0;
  double seconds = 0;
  int status = -1;
};
Child run_child(const std::vector<std::string>& argv);

// Runs the case through `exe simulate`.
Outcome measure(const Case& c, const std::string& exe);
// The floor: `exe --version`.
Child floor(const std::string& exe);

// What `pdamp bench --memory` prints, and its JSON.
std::string table(const std::vector<Case>& cases, const std::vector<Outcome>& out, const Child& floor);
nlohmann::json to_json(const std::vector<Case>& cases, const std::vector<Outcome>& out, const Child& floor);

}  // namespace pdamp::memory
