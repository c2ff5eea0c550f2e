// pdamp: particle-damper design tool. Parses the command line and hands over to a command.
#include <fmt/format.h>
#include <fmt/ranges.h>

#include <CLI/CLI.hpp>
#include <algorithm>
#include <iostream>
#include <optional>

#include "app/cli_bench.h"
#include "app/cli_common.h"
#include "app/cli_help.h"
#include "app/cli_init.h"
#include "app/cli_optimize.h"
#include "app/cli_sim.h"
#include "app/cli_study.h"
#include "sim/design.h"
#include "sim/run.h"
#ifdef PDAMP_MPI
#include "exec/mpi.h"
#endif

namespace {

// Runs the command the arguments name, its simulations through `runner_factory`.
int run_command(int argc, char** argv, const pdamp::cli::RunnerFactory& runner_factory) {
  CLI::App app{"pdamp " PDAMP_VERSION ": particle-damper simulation and design optimisation"};
  app.require_subcommand(1);
  app.set_version_flag("--version", "pdamp " PDAMP_VERSION);
  std::vector<std::function<int()>> runners;
  pdamp::cli::add_sim_commands(app, runners, runner_factory);
  pdamp::cli::add_bench_commands(app, runners);
  pdamp::cli::add_optimize_commands(app, runners, runner_factory);
  pdamp::cli::add_study_commands(app, runners, runner_factory);
  pdamp::cli::add_init_command(app, runners);
  pdamp::cli::add_completion_command(app, runners);
  std::string help_on;
  CLI::App* help = app.add_subcommand("help", "Help on pdamp, or on one command: pdamp help COMMAND");
  help->add_option("command", help_on, "The command");
  pdamp::cli::add_examples(app);

  // A first argument that is neither an option nor a command is named, with the commands.
  std::vector<std::string> names;
  for (const CLI::App* sub : app.get_subcommands({})) names.push_back(sub->get_name());
  if (argc == 1) {
    fmt::print(stderr, "pdamp: a command is required: {} (pdamp help COMMAND)\n", fmt::join(names, ", "));
    return 2;
  }
  if (argv[1][0] != '-' && std::find(names.begin(), names.end(), argv[1]) == names.end()) {
    fmt::print(stderr, "pdamp: unknown command \"{}\"; the commands are {} (pdamp help COMMAND)\n",
               pdamp::cli::one_line(argv[1]), fmt::join(names, ", "));
    return 2;
  }
  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForAllHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForVersion& e) {
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    fmt::print(stderr, "pdamp: {}\n", e.what());
    return 2;
  }
  if (help->parsed()) {
    if (help_on.empty()) {
      std::cout << app.get_formatter()->make_help(&app, "pdamp", CLI::AppFormatMode::Normal);
      return 0;
    }
    for (CLI::App* sub : app.get_subcommands({}))
      if (sub->get_name() == help_on) {
        std::cout << sub->help();
        return 0;
      }
    fmt::print(stderr, "pdamp: help: unknown command \"{}\"; the commands are {}\n",
               pdamp::cli::one_line(help_on), fmt::join(names, ", "));
    return 2;
  }
  pdamp::cli::install_signal_handlers();
  try {
    for (auto& run : runners) {
      const int rc = run();
      if (rc >= 0) return rc;
    }
  } catch (const pdamp::DesignError& e) {
    pdamp::cli::end_progress();  // an error starts its own line
    fmt::print(stderr, "pdamp: {}\n", e.what());
    return 2;
  } catch (const pdamp::cli::UsageError& e) {
    pdamp::cli::end_progress();
    fmt::print(stderr, "pdamp: {}\n", e.what());
    return 2;
  } catch (const pdamp::SimulationError& e) {
    pdamp::cli::end_progress();
    // A command without its own stop handling (bench, its reference and stress sweep) ends here
    // when a signal stops its runs: that is a stop, not a failed simulation.
    if (pdamp::cli::stop_flag().load()) {
      fmt::print(stderr, "pdamp: stopped by a signal ({}); nothing written\n", e.what());
      return pdamp::cli::exit_signal;
    }
    fmt::print(stderr, "pdamp: simulation failed: {}\n", e.what());
    return 3;
  } catch (const std::exception& e) {
    pdamp::cli::end_progress();
    fmt::print(stderr, "pdamp: {}\n", e.what());
    return 2;
  }
  return 1;
}

}  // namespace

int main(int argc, char** argv) {
#ifdef PDAMP_MPI
  // Every rank of `mpirun -np N pdamp ...` starts here. Rank 0 runs the command with its
  // simulations spread over the ranks; the others only run those simulations, printing and
  // writing nothing, until rank 0 is done (the context's destructor tells them).
  std::optional<pdamp::opt::MpiContext> mpi;
  try {
    mpi.emplace(&argc, &argv);
  } catch (const std::exception& e) {
    fmt::print(stderr, "pdamp: {}\n", e.what());
    return 2;
  }
  if (!mpi->coordinator()) {
    mpi->serve();
    return 0;
  }
  return run_command(argc, argv, [&mpi](int threads) { return mpi->runner(threads); });
#else
  return run_command(argc, argv, {});
#endif
}
