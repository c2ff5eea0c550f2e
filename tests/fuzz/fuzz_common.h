// What every fuzz target shares: the contract an input must keep, checked in-process.
//
// The contract: an input either runs to finite numbers or is refused the way the CLI
// refuses it: a DesignError or UsageError (exit code 2) whose message is one non-empty line.
// Anything else (another exception, a crash, a sanitizer report, a non-finite number) is a
// finding: it is printed with "FINDING:" and the process aborts, so libFuzzer saves the input
// and the replay test fails on it.
#pragma once

#include <fcntl.h>
#include <sys/mman.h>
#include <unistd.h>

#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <string>
#include <string_view>

#include "app/cli_common.h"
#include "sim/design.h"
#include "sim/run.h"

namespace pdamp::fuzz {

[[noreturn]] inline void finding(const std::string& what) {
  std::fprintf(stderr, "FINDING: %s\n", what.c_str());
  std::fflush(stderr);
  std::abort();
}

inline void check_finite(double x, const char* what) {
  if (!std::isfinite(x)) finding(std::string("non-finite ") + what + " = " + std::to_string(x));
}

// A refusal must read like the CLI's: one line, not empty.
inline void check_message(const std::string& m) {
  if (m.empty()) finding("a refusal with an empty message");
  if (m.find('\n') != std::string::npos || m.find('\r') != std::string::npos)
    finding("a refusal message of more than one line: " + m);
}

// Runs f() and accepts what the CLI turns into exit code 2 with one line, and the simulator's
// overlap guard (exit code 3, below); a SimulationError of a non-finite run counts as a finding,
// because validation should have refused the design. Every other exception is a finding too.
template <class F>
void expect_clean(F&& f) {
  try {
    f();
  } catch (const DesignError& e) {
    check_message(e.what());
  } catch (const cli::UsageError& e) {
    check_message(e.what());
  } catch (const SimulationError& e) {
    // The simulator's own guard: a run whose balls sink more than half a radius into a wall or
    // each other is stopped with that cause (exit code 3). Whether a design trips it depends on
    // the motion it reaches, which validation cannot bound without refusing sound designs (the
    // bare structure's resonance overstates a damped one's speed many times), so it is a stated
    // outcome. Any other SimulationError (a non-finite state) is a finding.
    const std::string what = e.what();
    if (what.find("sank into another (overlap") == std::string::npos)
      finding(std::string("SimulationError (exit code 3) for a validated design: ") + what);
    check_message(what);
  } catch (const std::exception& e) {
    finding(std::string("unexpected exception: ") + e.what());
  } catch (...) {
    finding("unexpected non-standard exception");
  }
}

// An in-memory file with a path (/proc/self/fd/N) that load_design opens like any other.
class MemFile {
 public:
  MemFile() : fd_(memfd_create("pdamp-fuzz", 0)) {
    if (fd_ < 0) finding("memfd_create failed");
    path_ = "/proc/self/fd/" + std::to_string(fd_);
  }
  ~MemFile() { close(fd_); }
  const std::string& write(const std::uint8_t* data, size_t size) {
    if (ftruncate(fd_, 0) != 0) finding("ftruncate failed");
    size_t done = 0;
    while (done < size) {
      const ssize_t w = pwrite(fd_, data + done, size - done, static_cast<off_t>(done));
      if (w <= 0) finding("pwrite failed");
      done += static_cast<size_t>(w);
    }
    return path_;
  }

 private:
  int fd_;
  std::string path_;
};

inline const std::string& source_dir() {
  static const std::string dir = PDAMP_SOURCE_DIR;
  return dir;
}

// A validated design, as far as the CLI takes it before a run: the resource estimate (finite,
// and refused past the limits), then the model at the band's ends. What a design that passes
// validation compiles to must be finite and runnable.
void check_validated(const Design& d);

}  // namespace pdamp::fuzz
