#pragma once
#include <CLI/CLI.hpp>
#include <functional>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>

#include "app/cli_common.h"
#include "sim/model.h"
#include "sim/run.h"

namespace pdamp::cli {
// Registers `simulate` and `sweep`; returns the function that runs whichever was chosen.
// Their simulations go to runner_factory (empty: this process's threads).
void add_sim_commands(CLI::App& app, std::vector<std::function<int()>>& runners,
                      const RunnerFactory& runner_factory = {});

// simulate's frequency: `frequency`, or the bare structure's peak in the band; it must lie in
// the band. Throws UsageError.
double simulate_frequency(const Design& d, std::optional<double> frequency);
// sweep's point count: `points`, or simulation.points; in [1, 10000]. Throws UsageError.
int sweep_points(const Design& d, std::optional<int> points);

// The answers of `simulate --json` (fr of the model m) and `sweep --json`, without the version
// print_json adds; the command line and the Python module print or return these.
nlohmann::json simulate_json(const Design& d, const Model& m, const FrequencyResult& fr,
                             const std::string& reproduce);
nlohmann::json sweep_json(const Design& d, const SweepResult& s, const std::string& reproduce);
}  // namespace pdamp::cli
