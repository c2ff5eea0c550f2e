// MpiRunner (exec/mpi.h) under mpirun with several ranks: the same results as local_runner,
// bit for bit and in task order, tasks spread over every rank, the first failure in task order
// rethrown with its type and message, calls from several threads at once, a stopped call that
// frees its slots, and designs resent after they fell out of the workers' cache.
#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <thread>

#include "exec/mpi.h"

namespace {

using namespace pdamp;
using namespace pdamp::opt;
using nlohmann::json;

// Set by main before the tests run: the process's one MPI context.
MpiContext*& context() {
  static MpiContext* c = nullptr;
  return c;
}

// One ball in a box, a few periods: tens of milliseconds a run.
Design tiny(int count = 1, double periods = 10) {
  json j = json::parse(R"({
    "name": "tiny",
    "structure":  { "mass": 0.573, "natural_frequency": 11.4, "damping_ratio": 0.02 },
    "excitation": { "amplitude": 2.69e-4 },
    "container":  { "length": 0.030, "width": 0.0476, "height": 0.050 },
    "particles":  { "count": 1, "diameter": 0.0156, "density": 7800 },
    "contact":    { "restitution": 0.75, "friction": 0.05, "wall_stiffness": 1.3e5, "particle_stiffness": 1.0e5 },
    "simulation": { "periods": 10, "transient_periods": 4, "seed": 3, "replicates": 1, "batches": 3 }
  })");
  j["particles"]["count"] = count;
  j["simulation"]["periods"] = periods;
  return design_from_json(j, "tiny.json");
}

// A result as JSON without its wall-clock time, the one field that may differ between runs.
json comparable(const RunResult& r) {
  json j = result_to_json(r);
  j.erase("wall_seconds");
  return j;
}

void expect_same(const std::vector<RunResult>& a, const std::vector<RunResult>& b) {
  ASSERT_EQ(a.size(), b.size());
  for (size_t i = 0; i < a.size(); ++i) EXPECT_EQ(comparable(a[i]), comparable(b[i])) << "task " << i;
}

// Every (design, frequency, replicate); the tasks point into `designs`, which must outlive them.
std::vector<RunTask> tasks_of(const std::vector<Design>& designs, const std::vector<double>& f,
                              int replicates) {
  std::vector<RunTask> t;
  for (const Design& d : designs)
    for (double x : f)
      for (int r = 0; r < replicates; ++r) t.push_back({&d, x, r});
  return t;
}
std::vector<RunTask> tasks_of(const std::vector<Design>&&, const std::vector<double>&, int) = delete;

TEST(MpiRunner, SameResultsAsLocalInTaskOrderOnEveryRank) {
  MpiContext& mpi = *context();
  ASSERT_GE(mpi.size(), 2) << "run under mpirun -np 2 or more";
  auto runner = mpi.runner(1);
  EXPECT_EQ(runner->slots(), mpi.size());
  const std::vector<Design> designs = {tiny(1), tiny(2)};
  const auto tasks = tasks_of(designs, {10.5, 11.4, 12.3}, 2);
  const std::vector<int> before = mpi.tasks_per_rank();
  std::vector<int> seen(tasks.size(), 0);
  const auto got = runner->run(tasks, nullptr, [&](size_t i, const RunResult&) { ++seen[i]; });
  expect_same(got, local_runner(1)->run(tasks, nullptr));
  for (size_t i = 0; i < tasks.size(); ++i) EXPECT_EQ(seen[i], 1) << "done for task " << i;
  const std::vector<int> after = mpi.tasks_per_rank();
  ASSERT_EQ(after.size(), static_cast<size_t>(mpi.size()));
  int total = 0;
  for (int r = 0; r < mpi.size(); ++r) {
    EXPECT_GT(after[r] - before[r], 0) << "rank " << r << " ran nothing";
    total += after[r] - before[r];
  }
  EXPECT_EQ(total, static_cast<int>(tasks.size()));
}

TEST(MpiRunner, FirstFailedTaskInOrderIsRethrownWithItsTypeAndMessage) {
  auto runner = context()->runner(1);
  const Design d = tiny();
  // Tasks 1 and 3 fail on whichever ranks take them (a frequency compile_model refuses); the
  // others run, and `done` sees only those.
  const std::vector<RunTask> tasks = {{&d, 11.4, 0}, {&d, -1, 0}, {&d, 11.0, 0}, {&d, -2, 0}, {&d, 12.0, 0}};
  std::string local_message;
  try {
    local_runner(1)->run(tasks, nullptr);
  } catch (const DesignError& e) {
    local_message = e.what();
  }
  ASSERT_NE(local_message.find("(got -1)"), std::string::npos) << local_message;
  std::atomic<int> done{0};
  try {
    runner->run(tasks, nullptr, [&](size_t i, const RunResult&) {
      EXPECT_TRUE(i == 0 || i == 2 || i == 4) << i;
      ++done;
    });
    ADD_FAILURE() << "no error";
  } catch (const DesignError& e) {
    EXPECT_EQ(std::string(e.what()), local_message);
    EXPECT_EQ(e.path(), "");
  }
  EXPECT_EQ(done.load(), 3);
  // The ranks are free again.
  expect_same(runner->run({{&d, 11.4, 1}}, nullptr), local_runner(1)->run({{&d, 11.4, 1}}, nullptr));
}

TEST(MpiRunner, CallsFromSeveralThreadsAtOnce) {
  auto runner = context()->runner(1);
  const std::vector<std::vector<Design>> designs = {{tiny(1)}, {tiny(2)}, {tiny(3)}};
  std::vector<std::vector<RunResult>> got(designs.size());
  std::vector<std::thread> callers;
  for (size_t k = 0; k < designs.size(); ++k)
    callers.emplace_back([&, k] { got[k] = runner->run(tasks_of(designs[k], {10.8, 11.6}, 2), nullptr); });
  for (auto& t : callers) t.join();
  for (size_t k = 0; k < designs.size(); ++k)
    expect_same(got[k], local_runner(1)->run(tasks_of(designs[k], {10.8, 11.6}, 2), nullptr));
}

TEST(MpiRunner, StopAbandonsTheCallAndFreesTheSlots) {
  auto runner = context()->runner(1);
  const std::vector<Design> slow = {tiny(1, 400)};  // over a second a run, more than the test waits
  const auto tasks = tasks_of(slow, {10.5, 11.0, 11.4, 12.0}, 4);
  std::atomic<bool> stop{false};
  std::thread stopper([&] {
    std::this_thread::sleep_for(std::chrono::milliseconds(200));
    stop = true;
  });
  const auto t0 = std::chrono::steady_clock::now();
  EXPECT_THROW(runner->run(tasks, &stop), StoppedError);
  stopper.join();
  EXPECT_LT(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(), 5.0);
  // Cancelled runs end on their ranks and give their slots back: a new call gets every rank.
  const std::vector<Design> d = {tiny()};
  const auto quick = tasks_of(d, {11.4}, context()->size());
  expect_same(runner->run(quick, nullptr), local_runner(1)->run(quick, nullptr));
}

TEST(MpiRunner, DesignsFallenOutOfTheWorkersCacheAreSentAgain) {
  MpiContext& mpi = *context();
  auto runner = mpi.runner(1);
  // Far more designs than a worker keeps (64), one task each, twice over: a worker given more
  // than 64 tasks has seen more than 64 designs (few come to it twice), so some fell out of its
  // cache, and a design given to it again after that is sent again.
  std::vector<Design> designs;
  for (int k = 0; k < 100 * mpi.size(); ++k) {
    designs.push_back(tiny(1, 5));
    designs.back().excitation.amplitude *= 1 + 1e-3 * k;
  }
  std::vector<RunTask> tasks;
  for (int pass = 0; pass < 2; ++pass)
    for (const Design& d : designs) tasks.push_back({&d, 11.4, pass});
  const std::vector<int> before = mpi.tasks_per_rank();
  const auto got = runner->run(tasks, nullptr);
  const std::vector<int> after = mpi.tasks_per_rank();
  expect_same(got, local_runner(1)->run(tasks, nullptr));
  for (int r = 1; r < mpi.size(); ++r)
    EXPECT_GT(after[r] - before[r], 64)
        << "rank " << r << " got too few tasks to evict a design: " << after[r] - before[r];
}

TEST(MpiRunner, OtherThreadCountIsRefused) {
  (void)context()->runner(1);
  EXPECT_THROW((void)context()->runner(2), std::logic_error);
}

}  // namespace

int main(int argc, char** argv) {
  MpiContext mpi(&argc, &argv);
  if (!mpi.coordinator()) {
    mpi.serve();
    return 0;
  }
  ::testing::InitGoogleTest(&argc, argv);
  context() = &mpi;
  return RUN_ALL_TESTS();
}
