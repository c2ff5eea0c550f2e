// Help around the commands: a worked example at the foot of each command's help, and the bash
// completion script, made from the parsed command-line definition so that it cannot go stale.
#pragma once
#include <CLI/CLI.hpp>
#include <functional>
#include <string>
#include <vector>

namespace pdamp::cli {
// Sets the "Examples:" footer of every registered command.
void add_examples(CLI::App& app);
// Registers `completion bash`: prints the bash completion script of `app` on stdout.
void add_completion_command(CLI::App& app, std::vector<std::function<int()>>& runners);
// The bash completion script: commands, each command's options, and file names after options
// that take a path.
std::string bash_completion(const CLI::App& app);
}  // namespace pdamp::cli
