// Runs the pdamp binary as a user does, through the shell, and captures what it says.
#pragma once

#include <fmt/format.h>
#include <sys/wait.h>
#include <unistd.h>

#include <atomic>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

namespace pdamp::testing {

struct CliResult {
  int code = -1;  // exit status; -1 when killed by a signal
  std::string out, err;
};

// A directory of a test file's own under the temporary directory (NAME_PID), created on first
// use and removed with everything in it when the test binary exits.
class ScratchDir {
 public:
  explicit ScratchDir(const std::string& name)
      : path_(std::filesystem::temp_directory_path() / fmt::format("{}_{}", name, getpid())) {
    std::filesystem::create_directories(path_);
  }
  ~ScratchDir() {
    std::error_code ec;
    std::filesystem::remove_all(path_, ec);
  }
  ScratchDir(const ScratchDir&) = delete;
  ScratchDir& operator=(const ScratchDir&) = delete;
  const std::filesystem::path& path() const { return path_; }

 private:
  std::filesystem::path path_;
};

inline std::string slurp_file(const std::filesystem::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

// `args` is a shell command line after the binary's name (quote what needs quoting).
inline CliResult run_cli(const std::string& args) {
  static std::atomic<int> calls{0};
  const auto dir = std::filesystem::temp_directory_path();
  const int k = calls++;
  const auto o = dir / fmt::format("pdamp-cli-out-{}-{}", getpid(), k);
  const auto e = dir / fmt::format("pdamp-cli-err-{}-{}", getpid(), k);
  const int status =
      std::system(fmt::format("{} {} > {} 2> {}", PDAMP_BINARY, args, o.string(), e.string()).c_str());
  CliResult r;
  r.code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  r.out = slurp_file(o);
  r.err = slurp_file(e);
  std::filesystem::remove(o);
  std::filesystem::remove(e);
  return r;
}

}  // namespace pdamp::testing
