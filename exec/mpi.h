// Simulations on MPI ranks (built only with -DPDAMP_MPI=ON). Every rank starts the same pdamp;
// rank 0, the coordinator, runs the command and hands its tasks out through runner(); the
// other ranks call serve() and only run tasks. A task goes to whichever rank has a free slot
// when it is next in line (runs differ in cost by orders of magnitude, so a fixed split would
// leave ranks idle), and results come back in task order: the answers are those of
// local_runner, whatever the number of ranks.
//
// Threads: on the coordinator one communication thread makes every MPI call after
// MPI_Init_thread (MPI_THREAD_SERIALIZED), so run() may be called from several threads;
// callers wait on their own call's results and run `done` themselves. The coordinator also
// runs tasks on its own threads: under one rank per node, its node would otherwise be idle.
//
// Faults: a task that fails on a worker comes back as its error (DesignError,
// SimulationError, StoppedError or a plain message) and run() throws it as local_runner would.
// A rank that dies is not survived: MPI errors are fatal (MPI_ERRORS_ARE_FATAL) and mpirun or
// srun ends the whole job, so nothing waits for a dead rank; the checkpoint that wraps this
// runner keeps every run that had come back.
#pragma once

#include <memory>
#include <vector>

#include "exec/runner.h"

namespace pdamp::opt {

class MpiContext {
 public:
  // MPI_Init_thread. Made once per process, in main, before any other thread starts. Throws
  // std::runtime_error when the MPI library cannot give MPI_THREAD_SERIALIZED.
  MpiContext(int* argc, char*** argv);
  // On the coordinator: tells the workers to stop (abandoning what they run), then
  // MPI_Finalize on every rank.
  ~MpiContext();
  MpiContext(const MpiContext&) = delete;
  MpiContext& operator=(const MpiContext&) = delete;

  int rank() const { return rank_; }
  int size() const { return size_; }
  bool coordinator() const { return rank_ == 0; }

  // Ranks > 0: runs the coordinator's tasks until it says stop. Prints nothing, writes nothing.
  void serve();

  // Rank 0: a Runner over every rank, each running up to `threads` tasks at once (0: as many
  // as the cores its CPU affinity allows, so ranks that mpirun binds to one core run one).
  // The ranks are set up on the first call; every runner shares them, and a later call with
  // another thread count throws std::logic_error.
  std::unique_ptr<Runner> runner(int threads);

  // Rank 0: how many tasks each rank was given so far (rank 0 first); empty before runner().
  std::vector<int> tasks_per_rank() const;

  struct Coordinator;  // exec/mpi.cpp

 private:
  int rank_ = 0, size_ = 1;
  int threads_ = -1;  // of the running coordinator; -1 before runner() was called
  std::shared_ptr<Coordinator> coordinator_;
};

// The cores this process may run on (its CPU affinity), at least 1.
int affinity_cores();

}  // namespace pdamp::opt
