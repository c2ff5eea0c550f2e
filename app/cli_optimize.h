#pragma once
#include <CLI/CLI.hpp>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "app/cli_common.h"
#include "optimize/search_spec.h"

namespace pdamp::cli {
// Registers `optimize` and `trade`; adds the function that runs whichever was chosen.
// Their simulations go to runner_factory (empty: this process's threads).
void add_optimize_commands(CLI::App& app, std::vector<std::function<int()>>& runners,
                           const RunnerFactory& runner_factory = {});

// What optimize and trade take besides the design.
struct SearchArgs {
  Common common;
  std::string algorithm;
  std::optional<int> max_evals;
  std::optional<double> time_limit;
  std::string report;
  std::string pictures = "svg";
  bool no_amplitude = false;
  std::string checkpoint;
  bool resume = false;
};

// The design's search settings with the arguments' --algorithm, --max-evals and --time-limit on
// top. Throws DesignError or UsageError.
opt::SearchSpec spec_of(const Design& d, const SearchArgs& a);
// Those arguments as the command line's flags, for the reproduce line.
std::string search_flags(const SearchArgs& a);
// The report options as given, for the reproduce line (not part of a checkpoint's identity).
std::string report_flags(const SearchArgs& a);
// Refuses a search estimated over the resource limits, unless --force (check_limits).
void check_search_limits(const Common& c, const Design& d, const opt::SearchSpec& s);
}  // namespace pdamp::cli
