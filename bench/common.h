// Internal to bench/: the small helpers several of its files share. Not part of the bench's
// interface (bench/bench.h does not include it); everything here is in bench::detail.
#pragma once

#include <fmt/format.h>
#include <time.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>

#include "bench/evaluate.h"
#include "sim/run.h"

namespace pdamp::bench::detail {

inline double wall_now() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}
inline double cpu_now() {
  timespec ts{};
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

inline void say(const ProgressSink& log, const std::string& s) {
  if (log.line) log.line(s);
}
inline void check_stop(const ProgressSink& log) {
  if (log.stop && log.stop->load()) throw StopRequested("stopped before the bench finished");
}

// JSON numbers that may be missing: NaN is written as null and read back from null or absence.
inline nlohmann::json number_or_null(double x) {
  return std::isfinite(x) ? nlohmann::json(x) : nlohmann::json(nullptr);
}
inline double number_or_nan(const nlohmann::json& j, const char* key) {
  auto it = j.find(key);
  return it == j.end() || it->is_null() ? nan : it->get<double>();
}

// Table cells: a percentage or a number, "-" where not measured.
inline std::string pct(double x, int digits = 2) {
  return std::isfinite(x) ? fmt::format("{:.{}f}", 100 * x, digits) : "-";
}
inline std::string num(double x, const char* f = "{:.4g}") {
  return std::isfinite(x) ? fmt::format(fmt::runtime(f), x) : "-";
}

// A whole file as a string (empty when it cannot be read).
inline std::string read_text(const std::filesystem::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::ostringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

// The bench folder (scenes.cpp): ./bench when run from the repository root, else the one beside
// the running executable's build folder (build*/pdamp -> bench/), else an installed one
// (PREFIX/bin/pdamp -> PREFIX/share/pdamp/bench), else the source tree it was built from
// (PDAMP_BENCH_DIR).
std::filesystem::path bench_dir();

// Wall seconds per particle-step of one thread for an integrator at a resolution, from a short
// run (about 2e6 particle-steps) at `frequency` (evaluate.cpp). The reference prices RK4 by it,
// the bench its configurations.
double seconds_per_particle_step(const Design& d, double frequency);

// Whether an evaluation's wall time counts at `threads` worker threads (0: every one does): wall
// time on one thread and on two do not average (evaluate.cpp).
bool timed_at(const Evaluation& e, int threads);

// A row's statistics over its evaluations, and its errors against the scene's reference
// (evaluate.cpp). The wall-clock figures (seconds, rate, mean wall) come from the evaluations
// timed_at `timing_threads`; the errors, the work and the CPU seconds come from every evaluation.
// run_bench summarizes its rows, pool() the rows it gathers from files.
void summarize(Row& row, const SceneResult& res, double target, int timing_threads = 0);

}  // namespace pdamp::bench::detail
