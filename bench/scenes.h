// The bench's scenes: design files in bench/scenes, one scene source for every job, found from
// the repository root, from a build folder or through the source tree compiled in. Also what
// every job shares: NaN for "not measured" and the progress sink it reports to.
#pragma once

#include <atomic>
#include <functional>
#include <limits>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "sim/design.h"

namespace pdamp::bench {

inline constexpr double nan = std::numeric_limits<double>::quiet_NaN();

struct ProgressSink {
  std::function<void(const std::string&)> line;  // a finished step, for stderr
  const std::atomic<bool>* stop = nullptr;
};

struct Scene {
  std::string name;  // the file's stem
  std::string path;
  Design design;  // --set overrides applied
};

// The bench's scenes (bench/scenes) and references (bench/reference): ./bench from the
// repository root, else the bench/ beside the running executable's build folder, else the
// source tree's.
std::string default_scene_dir();
std::string default_reference_dir();
// The *.json stems in `dir`, sorted.
std::vector<std::string> scene_names(const std::string& dir);
// A scene by name (dir/NAME.json) or by path (anything ending in .json). Throws DesignError.
Scene load_scene(const std::string& name_or_path, const std::string& dir,
                 const std::vector<Override>& sets = {});

// The scene's physics as a reference's staleness check and a pool of bench files compare it:
// the design less its name, description, search and the simulation settings the bench sets
// itself.
nlohmann::json scene_fingerprint(const Design& d);

}  // namespace pdamp::bench
