#pragma once
#include <CLI/CLI.hpp>
#include <functional>
#include <vector>

#include "app/cli_common.h"

namespace pdamp::cli {
// Registers `optimize` and `trade`; adds the function that runs whichever was chosen.
// Their simulations go to runner_factory (empty: this process's threads).
void add_optimize_commands(CLI::App& app, std::vector<std::function<int()>>& runners,
                           const RunnerFactory& runner_factory = {});
}  // namespace pdamp::cli
