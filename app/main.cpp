// pdamp: particle-damper design tool. Parses the command line and hands over to a command.
#include <fmt/format.h>

#include <CLI/CLI.hpp>
#include <iostream>
#include <optional>

#include "app/cli_bench.h"
#include "app/cli_common.h"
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
  CLI::App app{"pdamp: particle-damper simulation and design optimisation"};
  app.require_subcommand(1);
  std::vector<std::function<int()>> runners;
  pdamp::cli::add_sim_commands(app, runners, runner_factory);
  pdamp::cli::add_bench_commands(app, runners);
  pdamp::cli::add_optimize_commands(app, runners, runner_factory);
  pdamp::cli::add_study_commands(app, runners, runner_factory);
  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForAllHelp& e) {
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    fmt::print(stderr, "pdamp: {}\n", e.what());
    return 2;
  }
  pdamp::cli::install_signal_handlers();
  try {
    for (auto& run : runners) {
      const int rc = run();
      if (rc >= 0) return rc;
    }
  } catch (const pdamp::DesignError& e) {
    fmt::print(stderr, "pdamp: {}\n", e.what());
    return 2;
  } catch (const pdamp::cli::UsageError& e) {
    fmt::print(stderr, "pdamp: {}\n", e.what());
    return 2;
  } catch (const pdamp::SimulationError& e) {
    // A command without its own stop handling (bench, its reference and stress sweep) ends here
    // when a signal stops its runs: that is a stop, not a failed simulation.
    if (pdamp::cli::stop_flag().load()) {
      fmt::print(stderr, "pdamp: stopped by a signal ({}); nothing written\n", e.what());
      return pdamp::cli::exit_signal;
    }
    fmt::print(stderr, "pdamp: simulation failed: {}\n", e.what());
    return 3;
  } catch (const std::exception& e) {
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
