#pragma once
#include <CLI/CLI.hpp>
#include <functional>

namespace pdamp::cli {
// Registers `bench`: run time against error per scene and solver, and the LAMMPS peer.
void add_bench_commands(CLI::App& app, std::vector<std::function<int()>>& runners);
}  // namespace pdamp::cli
