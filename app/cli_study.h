#pragma once
#include <CLI/CLI.hpp>
#include <functional>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "app/cli_common.h"
#include "optimize/study.h"

namespace pdamp::cli {
// Registers `study`; returns the function that runs it when it was chosen.
// Their simulations go to runner_factory (empty: this process's threads).
void add_study_commands(CLI::App& app, std::vector<std::function<int()>>& runners,
                        const RunnerFactory& runner_factory = {});

// What study takes besides the design.
struct StudyArgs {
  Common common;
  std::vector<std::string> vary;
  std::string mass_by;
  std::string csv;
  bool resume = false;
  std::string plot, plot_eme, plot_impacts, plot_filling, plot_min, plot_x;
};

// The study of a.common.design_path (a design file, or a study file that names one), with the
// arguments' --set (design paths or derived fields), --seed, --vary and --mass-by; plot_x is
// set from a study file's when empty. With `design`, that JSON is the design (no study file)
// and a.common.design_path its name. Throws DesignError or UsageError.
opt::Study build_study(const StudyArgs& a, std::string& plot_x, const nlohmann::json* design = nullptr);
// Every point's run, estimated before any runs: one over the limits stops the study here (a
// UsageError, unless --force), not after hours of the others.
void check_study_limits(const Common& c, const opt::Study& s);
// --vary and --mass-by as the command line's flags, for the reproduce line.
std::string study_flags(const StudyArgs& a);
}  // namespace pdamp::cli
