#pragma once
#include <CLI/CLI.hpp>
#include <functional>
#include <vector>

namespace pdamp::cli {
// Registers `init`: a first design from the numbers a designer has.
void add_init_command(CLI::App& app, std::vector<std::function<int()>>& runners);
}  // namespace pdamp::cli
