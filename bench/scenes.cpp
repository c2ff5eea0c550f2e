#include "bench/scenes.h"

#include <fmt/format.h>

#include <algorithm>
#include <filesystem>

#include "bench/common.h"

namespace pdamp::bench {

namespace fs = std::filesystem;
using nlohmann::json;

namespace {

fs::path exe_dir() {
  std::error_code ec;
  fs::path p = fs::read_symlink("/proc/self/exe", ec);
  return ec ? fs::path() : p.parent_path();
}

}  // namespace

fs::path detail::bench_dir() {
  std::error_code ec;
  if (fs::is_directory("bench/scenes", ec)) return "bench";
  const fs::path e = exe_dir();
  if (!e.empty() && fs::is_directory(e.parent_path() / "bench" / "scenes", ec))
    return e.parent_path() / "bench";
  if (!e.empty() && fs::is_directory(e.parent_path() / "share" / "pdamp" / "bench" / "scenes", ec))
    return e.parent_path() / "share" / "pdamp" / "bench";
  return PDAMP_BENCH_DIR;
}

std::string default_scene_dir() {
  return (detail::bench_dir() / "scenes").string();
}

std::string default_reference_dir() {
  return (detail::bench_dir() / "reference").string();
}

std::vector<std::string> scene_names(const std::string& dir) {
  std::vector<std::string> out;
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) return out;
  for (const auto& e : fs::directory_iterator(dir, ec))
    if (e.is_regular_file() && e.path().extension() == ".json") out.push_back(e.path().stem().string());
  std::sort(out.begin(), out.end());
  return out;
}

Scene load_scene(const std::string& name_or_path, const std::string& dir, const std::vector<Override>& sets) {
  Scene s;
  const bool is_path = name_or_path.size() > 5 && name_or_path.ends_with(".json");
  s.path = is_path ? name_or_path : (fs::path(dir) / (name_or_path + ".json")).string();
  std::error_code ec;
  if (!fs::is_regular_file(s.path, ec)) {
    std::string known;
    for (const std::string& n : scene_names(dir)) known += (known.empty() ? "" : ", ") + n;
    throw DesignError(fmt::format("--scene: {}: no such scene{}", name_or_path,
                                  known.empty() ? fmt::format(" (no scenes in {})", dir)
                                                : fmt::format(" (scenes in {}: {})", dir, known)));
  }
  s.name = fs::path(s.path).stem().string();
  s.design = load_design(s.path, sets);
  return s;
}

json scene_fingerprint(const Design& d) {
  json j = d.raw;
  j.erase("name");
  j.erase("description");
  j.erase("search");
  // The bench sets these itself (the skips per row, in configure()); a scene differing only in
  // them is the same physics.
  if (j.contains("simulation") && j["simulation"].is_object())
    for (const char* k :
         {"periods", "transient_periods", "seed", "replicates", "points", "integrator", "steps_per_contact",
          "time_step", "batches", "target_stderr", "batch_periods", "min_batches", "free_flight",
          "pair_search", "skip_walls", "skip_rotation", "rest_steps"})
      j["simulation"].erase(k);
  return j;
}

}  // namespace pdamp::bench
