#pragma once
#include <CLI/CLI.hpp>
#include <functional>

#include "app/cli_common.h"

namespace pdamp::cli {
// Registers `simulate` and `sweep`; returns the function that runs whichever was chosen.
// Their simulations go to runner_factory (empty: this process's threads).
void add_sim_commands(CLI::App& app, std::vector<std::function<int()>>& runners,
                      const RunnerFactory& runner_factory = {});
}  // namespace pdamp::cli
