// The bench's results as output: JSON, CSV, the table, speed factors and the picture, and the
// seeds of several bench runs' JSON files pooled back into results.
#pragma once

#include <map>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "bench/evaluate.h"

namespace pdamp::bench {

// The seeds of several bench runs (their --json output) pooled per scene and configuration,
// against the references in opt.reference_dir as they are now: a noise floor that one run
// cannot bring down is brought down by runs on other seeds, at other times. Refused
// (std::runtime_error naming the file): a file that is not bench output, a scene run on other
// physics than its file has now, a configuration whose summary differs between files, a seed in
// two files. Timing columns pool too (the best seconds per particle-step over all seeds), so
// pool runs of one machine. sigma_x at the resonance is compared where every seed ran it at one
// frequency that the reference measured.
//
// `as` renames configurations, OLD to NEW: a file's rows named OLD, a name this build may not
// have, pool as this build's NEW, under its summary; with OLD = NEW, the rows named NEW whose
// summary differs from this build's do (rows with this build's summary pass as they are). Such
// a row is refused if it recorded settings that are not NEW's. The settings record a row's
// switches, not what the default of each was, so the rename is the caller's word that the
// difference does not touch those evaluations; the note says which files came in under it. An
// OLD that no file has is refused.
struct PooledFile {
  std::string path;
  nlohmann::json json;
};
std::vector<SceneResult> pool(const std::vector<PooledFile>& files, const std::string& scene_dir,
                              const Options& opt, const std::map<std::string, std::string>& as = {});

nlohmann::json to_json(const std::vector<SceneResult>& r, const Options& opt);
std::string to_csv(const std::vector<SceneResult>& r);
std::string table(const std::vector<SceneResult>& r, const Options& opt);
// Speed factors of `fast` over `slow` per scene where both ran: "default vs paper".
std::string speed_factors(const std::vector<SceneResult>& r, const std::string& fast,
                          const std::string& slow);
// A gnuplot picture: |error of R| against time per scene, one panel each, the Pareto front drawn.
// `path` ends in .svg or .png; written atomically. Throws std::runtime_error when gnuplot fails.
void plot(const std::vector<SceneResult>& r, const std::string& path);

}  // namespace pdamp::bench
