#pragma once
#include <CLI/CLI.hpp>
#include <functional>

#include "app/cli_common.h"

namespace pdamp::cli {
// Registers `study`; returns the function that runs it when it was chosen.
// Their simulations go to runner_factory (empty: this process's threads).
void add_study_commands(CLI::App& app, std::vector<std::function<int()>>& runners,
                        const RunnerFactory& runner_factory = {});
}  // namespace pdamp::cli
