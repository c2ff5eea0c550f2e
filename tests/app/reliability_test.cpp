// Reliability, run as a user runs pdamp: hostile command lines, resource limits,
// --time-limit, SIGINT and --resume, and determinism across thread counts.
//
// A refused command: exit code 2, exactly one line on stderr starting "pdamp: ", nothing on
// stdout, and no file left in the scratch directory (neither the output nor a temporary).
#include <fcntl.h>
#include <fmt/format.h>
#include <gtest/gtest.h>
#include <signal.h>
#include <spawn.h>
#include <sys/socket.h>
#include <sys/un.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "tests/cli_run.h"

extern char** environ;

namespace {

namespace fs = std::filesystem;
using nlohmann::json;

const fs::path& scratch() {
  static const pdamp::testing::ScratchDir dir("pdamp_reliability_test");
  return dir.path();
}

std::string slurp(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

struct Result {
  int rc = -1;
  std::string out, err;
};

// Runs `pdamp ARGS...` (no shell: any byte may go in an argument) with stdout and stderr in files.
Result pdamp(const std::vector<std::string>& args) {
  static int n = 0;
  const fs::path out = fs::temp_directory_path() / fmt::format("pdamp_rel_{}_out{}", getpid(), n);
  const fs::path err = fs::temp_directory_path() / fmt::format("pdamp_rel_{}_err{}", getpid(), n++);
  std::vector<std::string> argv_s = {PDAMP_BINARY};
  argv_s.insert(argv_s.end(), args.begin(), args.end());
  std::vector<char*> argv;
  for (std::string& a : argv_s) argv.push_back(a.data());
  argv.push_back(nullptr);
  posix_spawn_file_actions_t fa;
  posix_spawn_file_actions_init(&fa);
  posix_spawn_file_actions_addopen(&fa, 0, "/dev/null", O_RDONLY, 0);
  posix_spawn_file_actions_addopen(&fa, 1, out.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  posix_spawn_file_actions_addopen(&fa, 2, err.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  pid_t pid = -1;
  Result r;
  if (posix_spawn(&pid, argv[0], &fa, nullptr, argv.data(), environ) == 0) {
    int status = 0;
    waitpid(pid, &status, 0);
    r.rc = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
  }
  posix_spawn_file_actions_destroy(&fa);
  r.out = slurp(out);
  r.err = slurp(err);
  fs::remove(out);
  fs::remove(err);
  return r;
}

std::string design(const std::string& name) {
  return (fs::path(PDAMP_SOURCE_DIR) / "designs" / name).string();
}

// quickstart, cut to a run of well under a second per frequency.
std::vector<std::string> quick(const std::string& command, std::vector<std::string> more = {}) {
  std::vector<std::string> a = {command,     design("quickstart.json"),
                                "--set",     "simulation.periods=6",
                                "--set",     "simulation.transient_periods=2",
                                "--set",     "simulation.replicates=1",
                                "--threads", "1"};
  a.insert(a.end(), more.begin(), more.end());
  return a;
}

std::vector<std::string> scratch_files() {
  std::vector<std::string> out;
  for (const auto& e : fs::directory_iterator(scratch())) out.push_back(e.path().filename().string());
  std::sort(out.begin(), out.end());
  return out;
}

std::string shown(const std::vector<std::string>& args) {
  std::string s = "pdamp";
  for (const auto& a : args) s += " " + a;
  return s;
}

void expect_refused(const std::vector<std::string>& args, const std::string& says) {
  const auto before = scratch_files();
  const Result r = pdamp(args);
  EXPECT_EQ(r.rc, 2) << shown(args) << "\n" << r.err;
  EXPECT_TRUE(r.out.empty()) << shown(args) << "\n" << r.out;
  EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << shown(args) << "\n" << r.err;
  EXPECT_EQ(r.err.rfind("pdamp: ", 0), 0u) << shown(args) << "\n" << r.err;
  EXPECT_NE(r.err.find(says), std::string::npos)
      << shown(args) << "\nexpected: " << says << "\ngot: " << r.err;
  EXPECT_EQ(scratch_files(), before) << shown(args) << ": left a file behind";
}

std::string csv_in_scratch(const std::string& name) {
  return (scratch() / name).string();
}

// --- hostile command lines -----------------------------------------------------------------

TEST(Hostile, Frequencies) {
  const std::string trace = csv_in_scratch("trace.csv");
  for (const char* f : {"0", "-0", "-1", "-1e300", "nan", "-nan", "inf", "-inf", "1e400", "abc", ""})
    expect_refused(quick("simulate", {"--frequency", f, "--trace", trace}), "--frequency");
  // Outside the band (quickstart: 0.8 fn to 1.2 fn = [9.12, 13.68] Hz), just and far.
  for (const char* f : {"9.1", "13.7", "1e9", "1e-300"})
    expect_refused(quick("simulate", {"--frequency", f, "--trace", trace}),
                   "--frequency: must lie in the design's band");
}

TEST(Hostile, PointCounts) {
  const std::string csv = csv_in_scratch("points.csv");
  for (const char* p : {"0", "-3", "10001", "1000000000", "99999999999999999999", "1e9", "nan", "2.5", ""})
    expect_refused(quick("sweep", {"--points", p, "--csv", csv}), "--points");
  expect_refused(quick("sweep", {"--set", "simulation.points=0", "--csv", csv}), "simulation.points");
  expect_refused(quick("sweep", {"--set", "simulation.points=1e9", "--csv", csv}), "simulation.points");
}

TEST(Hostile, Bands) {
  const std::string csv = csv_in_scratch("band.csv");
  expect_refused(quick("sweep", {"--set", "excitation.band=[10,10]", "--csv", csv}), "f_lo < f_hi");
  expect_refused(quick("sweep", {"--set", "excitation.band=[12,10]", "--csv", csv}), "f_lo < f_hi");
  expect_refused(quick("sweep", {"--set", "excitation.band=[0,10]", "--csv", csv}), "excitation.band[0]");
  expect_refused(quick("sweep", {"--set", "excitation.band=[-5,10]", "--csv", csv}), "excitation.band[0]");
  expect_refused(quick("sweep", {"--set", "excitation.band=[5,1e400]", "--csv", csv}), "excitation.band");
  expect_refused(quick("sweep", {"--set", "excitation.band=[5,NaN]", "--csv", csv}), "excitation.band");
  expect_refused(quick("sweep", {"--set", "excitation.band=[]", "--csv", csv}), "excitation.band");
  expect_refused(quick("sweep", {"--set", "excitation.band=[5]", "--csv", csv}), "excitation.band");
  expect_refused(quick("sweep", {"--set", "excitation.band=wide", "--csv", csv}), "excitation.band");
  expect_refused(quick("simulate", {"--set", "structure.natural_frequency=0"}),
                 "structure.natural_frequency");
  expect_refused(quick("simulate", {"--set", "structure.natural_frequency=-11"}),
                 "structure.natural_frequency");
}

// Designs that pass validation but whose numbers would mean nothing are refused before a run.
TEST(Hostile, MeaninglessRuns) {
  const std::string csv = csv_in_scratch("meaningless.csv");
  // A window shorter than one step: sigma_x = 0 would read as R = 0, a perfect damper.
  const std::vector<std::string> instant = {"--set", "simulation.periods=1e-6", "--set",
                                            "simulation.transient_periods=0"};
  std::vector<std::string> sim = {"simulate", design("quickstart.json")},
                           sweep = {"sweep", design("quickstart.json")};
  sim.insert(sim.end(), instant.begin(), instant.end());
  sweep.insert(sweep.end(), instant.begin(), instant.end());
  sweep.insert(sweep.end(), {"--points", "2", "--csv", csv});
  expect_refused(sim, "leave no time step to measure");
  expect_refused(sweep, "leave no time step to measure");
  // A held structure without damping: the closed form sigma_x0 is infinite at fn.
  expect_refused({"simulate", design("quickstart.json"), "--set", "structure.fixed=true", "--set",
                  "structure.damping_ratio=0"},
                 "sigma_x0 is not finite");
}

TEST(Hostile, DesignFiles) {
  expect_refused({"sweep", csv_in_scratch("missing.json")}, "no such design file");
  expect_refused({"sweep", ""}, "pdamp: ");
  expect_refused({"simulate", scratch().string()}, "is a directory, not a design file");
  // A UNIX socket exists and is no directory, but cannot be opened as a file, not even by root.
  const fs::path sock = scratch() / "design.sock";
  const int fd = socket(AF_UNIX, SOCK_STREAM, 0);
  ASSERT_GE(fd, 0);
  sockaddr_un addr{};
  addr.sun_family = AF_UNIX;
  const std::string sock_path = sock.string();
  ASSERT_LT(sock_path.size(), sizeof addr.sun_path);
  std::copy(sock_path.begin(), sock_path.end(), addr.sun_path);
  ASSERT_EQ(bind(fd, reinterpret_cast<sockaddr*>(&addr), sizeof addr), 0);
  expect_refused({"simulate", sock.string()}, "cannot open design file");
  close(fd);
  fs::remove(sock);
  // Without read permission (root reads it anyway, so only checked for other users).
  const fs::path locked = scratch() / "locked.json";
  fs::copy_file(design("quickstart.json"), locked);
  fs::permissions(locked, fs::perms::none);
  if (geteuid() != 0) expect_refused({"simulate", locked.string()}, "not readable");
  fs::remove(locked);
  // A file name with a newline is still reported on one line.
  expect_refused({"simulate", csv_in_scratch("two\nlines.json")}, "two\\nlines.json: no such design file");
  // So is a --set argument holding one, and an unknown key holding one.
  expect_refused(quick("simulate", {"--set", "particles.co\nunt=3"}), "particles.co\\nunt");
  expect_refused(quick("simulate", {"--set", "particles.count"}), "--set: expected PATH=VALUE");
}

TEST(Hostile, OutputPaths) {
  const fs::path file = scratch() / "plain-file";
  std::ofstream(file) << "x";
  const std::vector<std::string> bad = {"/nonexistent/out.csv", scratch().string(),
                                        (file / "out.csv").string(), ""};
  for (const std::string& p : bad) {
    expect_refused(quick("sweep", {"--points", "2", "--csv", p}), "--csv");
    expect_refused(quick("simulate", {"--trace", p}), "--trace");
    expect_refused(quick("simulate", {"--dump", p}), "--dump");
    expect_refused(quick("simulate", {"--vtk", p}), "--vtk");  // scratch() is a folder with files
  }
  // A read-only directory (root writes anyway, so only checked for other users).
  const fs::path ro = scratch() / "read-only";
  fs::create_directories(ro);
  fs::permissions(ro, fs::perms::owner_read | fs::perms::owner_exec);
  if (geteuid() != 0)
    expect_refused(quick("sweep", {"--points", "2", "--csv", (ro / "x.csv").string()}), "not writable");
  fs::permissions(ro, fs::perms::owner_all);
  fs::remove_all(ro);
  // The checkpoint's path is checked with the CSV's: a directory there refuses the sweep.
  const fs::path csv = scratch() / "blocked.csv";
  fs::create_directories(scratch() / "blocked.csv.checkpoint");
  expect_refused(quick("sweep", {"--points", "2", "--csv", csv.string()}), "checkpoint");
  fs::remove_all(scratch() / "blocked.csv.checkpoint");
  fs::remove(file);
}

TEST(Hostile, LimitOptions) {
  for (const char* t : {"-1", "nan", "inf", "abc", ""})
    expect_refused(quick("sweep", {"--points", "2", "--time-limit", t}), "--time-limit");
  expect_refused(quick("sweep", {"--points", "2", "--resume"}), "--resume: needs --csv");
}

// --- resource limits -------------------------------------------------------------------------

TEST(Limits, RunsOfDaysAreRefusedWithTheEstimate) {
  // The parametric baseline (4 replicates) for 10^7 periods: 16 particles x about 2e11 steps per
  // run, weeks on one thread at any rate this simulator reaches (about 2e7 particle-steps per
  // second here; a thousand times that would still be over the day).
  const std::string csv = csv_in_scratch("big.csv");
  const std::vector<std::string> big = {"sweep",     design("parametric-baseline.json"),
                                        "--set",     "simulation.periods=1e7",
                                        "--points",  "3",
                                        "--threads", "1",
                                        "--csv",     csv};
  expect_refused(big, "too long to run: about");
  expect_refused(big, "more than the 24.0 h limit");
  expect_refused(big, "give --force to run it anyway");
  const Result r = pdamp(big);
  EXPECT_NE(r.err.find("12 runs x"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("x 16 particles"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("particle-steps per thread-second (measured on this design)"), std::string::npos)
      << r.err;
  expect_refused({"simulate", design("parametric-baseline.json"), "--set", "simulation.periods=1e7"},
                 "too long to run");
}

TEST(Limits, ALongRunShowsItsProgressInALogEveryTenSeconds) {
  // stderr is a file here, not a terminal: no progress in the first 10 s, then a line of its own.
  const Result r = pdamp({"simulate", design("quickstart.json"), "--set", "particles.count=0", "--set",
                          "simulation.periods=1e7", "--threads", "1", "--set", "simulation.replicates=1",
                          "--time-limit", "11.5"});
  EXPECT_EQ(r.rc, 124) << r.err;
  EXPECT_NE(r.err.find("\npdamp: simulate "), std::string::npos) << r.err;
  EXPECT_NE(r.err.find(" %\n"), std::string::npos) << r.err;
  EXPECT_EQ(r.err.find('\r'), std::string::npos) << "a terminal's carriage return in a log";
}

TEST(Limits, RunsOfMinutesGoThroughWithTheEstimatePrinted) {
  // A minute or so of bare-structure steps (2 x 1e9, the structure alone): over the size that
  // is timed, under the day. Stopped by --time-limit once it has started.
  const Result r = pdamp({"simulate", design("quickstart.json"), "--set", "particles.count=0", "--set",
                          "simulation.periods=1e7", "--threads", "2", "--time-limit", "0.5"});
  EXPECT_EQ(r.rc, 124) << r.err;
  EXPECT_NE(r.err.find("0 of 2 replicate run(s) finished"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("designs/quickstart.json: estimated "), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("on 2 thread(s)"), std::string::npos) << r.err;
}

TEST(Limits, MemoryIsRefusedWithTheEstimate) {
  // 10^6 particles per run (the design's ceiling), 4096 of them in memory at once.
  expect_refused({"sweep", design("quickstart.json"), "--set", "particles.count=2000", "--set",
                  "container.units=500", "--set", "particles.diameter=0.001", "--set",
                  "simulation.replicates=10000", "--set", "simulation.periods=0.001", "--set",
                  "simulation.transient_periods=0", "--points", "1", "--threads", "4096"},
                 "of memory");
}

TEST(Limits, UnrepresentableRunsAreRefusedEvenWithForce) {
  // 100 particles of 10 um in a metre cube: a neighbour grid of about 10^14 cells.
  const std::vector<std::string> grid = {
      "simulate", design("quickstart.json"), "--set", "particles.count=100",
      "--set",    "particles.diameter=1e-5", "--set", "container.length=1",
      "--set",    "container.width=1",       "--set", "container.height=1",
      "--force"};
  expect_refused(grid, "cannot be run: the neighbour grid");
  // A step of 1e-300 s: more steps than a 64-bit counter holds.
  expect_refused({"simulate", design("quickstart.json"), "--set", "simulation.time_step=1e-300", "--force"},
                 "beyond the simulator's step counter");
}

TEST(Limits, OptimizeAndTradeEstimateTheWholeSearchFirst) {
  // A search whose largest count (20000 balls of 0.5 mm at quickstart's mass ratio) would need
  // about 2e14 particle-steps over its budget: refused before the first evaluation, naming it.
  expect_refused(
      {"optimize", design("quickstart.json"), "--set", "search.counts=[2,20000]", "--max-evals", "1"},
      "(the search's largest evaluation, N = 20000");
  expect_refused({"trade", design("quickstart.json"), "--set", "search.counts=[2,20000]", "--mass-ratios",
                  "0.02,0.05", "--max-evals", "1"},
                 "too long to run");
  // A budget of 3 x 10^5 evaluations is over the limit too (about ten days on two threads); with
  // --force the search starts, and its own time limit ends it with the best point so far.
  const std::vector<std::string> big = {"optimize", design("quickstart.json"), "--max-evals", "300000",
                                        "--no-amplitude"};
  // 3 x 10^5 search evaluations shared over counts 2 and 4 (150000 x 2/4 + 150000 of the
  // largest's cost), 2 confirmations and the two uncapped margin scans' expected 12 each.
  expect_refused(big, "x 225026 evaluations of its cost");
  expect_refused(big, "too long to run");
  std::vector<std::string> forced = big;
  forced.insert(forced.end(), {"--force", "--time-limit", "1"});
  const Result r = pdamp(forced);
  EXPECT_EQ(r.rc, 0) << r.err;
  EXPECT_NE(r.out.find("time limit reached"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("--force"), std::string::npos) << "the reproduce line keeps --force:\n" << r.out;
}

TEST(LimitsThreads, ForceRunsPastTheLimitAndTheTimeLimitStopsIt) {
  // 2 x 1000 runs of quickstart at 1000 times its periods, 1.5e13 particle-steps in all (days on
  // two threads): refused without --force;
  // with it the sweep starts, and --time-limit stops it cleanly: exit code 124, one line saying
  // what finished, no file.
  const std::string csv = csv_in_scratch("forced.csv");
  std::vector<std::string> args = {"sweep",     design("quickstart.json"),
                                   "--set",     "simulation.replicates=1000",
                                   "--set",     "simulation.periods=1.2e5",
                                   "--points",  "2",
                                   "--threads", "2",
                                   "--csv",     csv};
  expect_refused(args, "too long to run");
  args.insert(args.end(), {"--force", "--time-limit", "0.5"});
  const auto before = scratch_files();
  const auto t0 = std::chrono::steady_clock::now();
  const Result r = pdamp(args);
  const double took = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  EXPECT_EQ(r.rc, 124) << r.err;
  EXPECT_TRUE(r.out.empty()) << r.out;
  // Two lines: the estimate it went ahead with, and what finished.
  EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 2) << r.err;
  EXPECT_NE(r.err.find("designs/quickstart.json: estimated "), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("--time-limit 0.5 s reached"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("0 of 2 frequencies finished"), std::string::npos) << r.err;
  EXPECT_LT(took, 60) << "the stop came late";
  EXPECT_EQ(scratch_files(), before);
  // simulate stops the same way: 10^4 replicates of 10^5 periods.
  const std::vector<std::string> sim = {
      "simulate", design("quickstart.json"), "--set",     "simulation.replicates=10000",
      "--set",    "simulation.periods=1e5",  "--threads", "2"};
  expect_refused(sim, "too long to run");
  std::vector<std::string> forced = sim;
  forced.insert(forced.end(), {"--force", "--time-limit", "0.5"});
  const Result s = pdamp(forced);
  EXPECT_EQ(s.rc, 124) << s.err;
  EXPECT_TRUE(s.out.empty()) << s.out;
  EXPECT_NE(s.err.find("of 10000 replicate run(s) finished; nothing written"), std::string::npos) << s.err;
}

// --- determinism -----------------------------------------------------------------------------

// sweep --json (wall_seconds aside, the one field that is a measurement of the machine) and its
// CSV are byte-identical on 1, 2 and 4 threads and on a repeated run.
TEST(SweepThreads, SweepIsByteIdenticalAcrossThreadCounts) {
  std::string json_ref, csv_ref;
  for (const char* threads : {"1", "2", "4", "2"}) {
    // One file name for every run: the reproduce line names it.
    const std::string csv = csv_in_scratch("det.csv");
    const Result r = pdamp({"sweep", design("quickstart.json"), "--set", "simulation.periods=6", "--set",
                            "simulation.transient_periods=2", "--set", "simulation.replicates=2", "--points",
                            "5", "--json", "--threads", threads, "--csv", csv});
    ASSERT_EQ(r.rc, 0) << r.err;
    std::string text;
    std::stringstream ss(r.out);
    for (std::string line; std::getline(ss, line);)
      if (line.find("\"wall_seconds\"") == std::string::npos) text += line + "\n";
    const std::string c = slurp(csv);
    fs::remove(csv);
    EXPECT_FALSE(fs::exists(csv + ".checkpoint"));
    if (json_ref.empty()) {
      json_ref = text;
      csv_ref = c;
      continue;
    }
    EXPECT_EQ(text, json_ref) << "threads " << threads;
    EXPECT_EQ(c, csv_ref) << "threads " << threads;
  }
}

// --- interrupted and resumed sweeps ------------------------------------------------------------

std::vector<std::string> resumable(const std::string& csv, const std::string& threads = "2",
                                   const std::string& points = "6") {
  return {"sweep",     design("quickstart.json"),
          "--set",     "simulation.periods=16",
          "--set",     "simulation.transient_periods=4",
          "--set",     "simulation.replicates=1",
          "--points",  points,
          "--threads", threads,
          "--csv",     csv};
}

// Starts pdamp in the background, its stderr to `err` (empty: discarded); returns its pid.
pid_t spawn(const std::vector<std::string>& args, const std::string& err = "") {
  std::vector<std::string> argv_s = {PDAMP_BINARY};
  argv_s.insert(argv_s.end(), args.begin(), args.end());
  std::vector<char*> argv;
  for (std::string& a : argv_s) argv.push_back(a.data());
  argv.push_back(nullptr);
  posix_spawn_file_actions_t fa;
  posix_spawn_file_actions_init(&fa);
  posix_spawn_file_actions_addopen(&fa, 1, "/dev/null", O_WRONLY, 0);
  posix_spawn_file_actions_addopen(&fa, 2, err.empty() ? "/dev/null" : err.c_str(),
                                   O_WRONLY | O_CREAT | O_TRUNC, 0644);
  pid_t pid = -1;
  posix_spawn(&pid, argv[0], &fa, nullptr, argv.data(), environ);
  posix_spawn_file_actions_destroy(&fa);
  return pid;
}

TEST(Signals, ABenchStoppedBySigtermExitsWith130NotAsAFailedSimulation) {
  // The bench has no checkpoint: a signal stops its runs, which throw, and that must read as a
  // stop (130), not as a simulation that failed (3).
  const pid_t pid = spawn({"bench", "--scene", "single-nograv", "--solver", "paper", "--seeds", "100",
                           "--threads", "1", "--max-seconds", "1e6"});
  ASSERT_GT(pid, 0);
  std::this_thread::sleep_for(std::chrono::milliseconds(1500));
  kill(pid, SIGTERM);
  int status = 0;
  waitpid(pid, &status, 0);
  ASSERT_TRUE(WIFEXITED(status));
  EXPECT_EQ(WEXITSTATUS(status), 130);
}

TEST(SweepResumeThreads, ASecondSigintExitsAtOnceAndTheCheckpointStillResumes) {
  const std::string ref = csv_in_scratch("twice-ref.csv"), csv = csv_in_scratch("twice.csv");
  const std::string ckpt = csv + ".checkpoint", err = csv_in_scratch("twice.err");
  const Result full = pdamp(resumable(ref, "2", "8"));
  ASSERT_EQ(full.rc, 0) << full.err;
  auto lines_in = [&] {
    const std::string text = slurp(ckpt);
    return std::count(text.begin(), text.end(), '\n');
  };
  const pid_t pid = spawn(resumable(csv, "2", "8"), err);
  ASSERT_GT(pid, 0);
  int status = 0;
  for (int k = 0; k < 6000 && (!fs::exists(ckpt) || lines_in() < 2); ++k) {
    ASSERT_NE(waitpid(pid, &status, WNOHANG), pid) << "the sweep ended before a run was in its checkpoint";
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  // Two in a row (the second may come before or during the clean stop): whichever way it ends,
  // the checkpoint holds whole records only, and resumes to the uninterrupted CSV.
  kill(pid, SIGINT);
  kill(pid, SIGINT);
  waitpid(pid, &status, 0);
  ASSERT_TRUE(WIFEXITED(status));
  if (WEXITSTATUS(status) == 0) GTEST_SKIP() << "the sweep finished before SIGINT arrived";
  EXPECT_EQ(WEXITSTATUS(status), 130);
  EXPECT_FALSE(fs::exists(csv));
  std::vector<std::string> again = resumable(csv, "1", "8");
  again.push_back("--resume");
  const Result res = pdamp(again);
  ASSERT_EQ(res.rc, 0) << res.err;
  EXPECT_EQ(slurp(csv), slurp(ref));
  for (const std::string& f : {csv, ref, err}) fs::remove(f);
}

TEST(Signals, ASecondSigintExitsAtOnce) {
  // Placing 30000 balls at random takes seconds and looks at no stop flag: the first SIGINT asks
  // for a stop that can only come after it, the second exits at once.
  const std::string err = csv_in_scratch("placing.err");
  const pid_t pid = spawn({"simulate",  design("quickstart.json"),
                           "--set",     "particles.count=30000",
                           "--set",     "particles.diameter=0.001",
                           "--set",     "container.length=0.1",
                           "--set",     "container.width=0.1",
                           "--set",     "container.height=0.1",
                           "--set",     "simulation.periods=0.01",
                           "--set",     "simulation.transient_periods=0",
                           "--set",     "simulation.settle_periods=0",
                           "--set",     "simulation.replicates=1",
                           "--threads", "1"},
                          err);
  ASSERT_GT(pid, 0);
  std::this_thread::sleep_for(std::chrono::milliseconds(800));  // past start-up, into the placement
  kill(pid, SIGINT);
  std::this_thread::sleep_for(std::chrono::milliseconds(100));
  const auto t0 = std::chrono::steady_clock::now();
  kill(pid, SIGINT);
  int status = 0;
  waitpid(pid, &status, 0);
  const double took = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  ASSERT_TRUE(WIFEXITED(status));
  EXPECT_EQ(WEXITSTATUS(status), 130);
  EXPECT_LT(took, 0.5) << "the second SIGINT did not end it at once";
  EXPECT_EQ(slurp(err).find("finished"), std::string::npos) << "it stopped cleanly instead:\n" << slurp(err);
  fs::remove(err);
}

TEST(SweepResumeThreads, SigintKeepsACheckpointAndResumeEndsWithTheSameCsv) {
  const std::string ref = csv_in_scratch("ref.csv");
  const Result full = pdamp(resumable(ref, "1"));
  ASSERT_EQ(full.rc, 0) << full.err;
  ASSERT_TRUE(fs::exists(ref));
  EXPECT_FALSE(fs::exists(ref + ".checkpoint"));

  // Interrupted once the first run is in the checkpoint (its header line and one run).
  const std::string csv = csv_in_scratch("resumed.csv");
  const std::string ckpt = csv + ".checkpoint";
  auto lines_in = [&] {
    const std::string text = slurp(ckpt);
    return std::count(text.begin(), text.end(), '\n');
  };
  const pid_t pid = spawn(resumable(csv, "1"));
  ASSERT_GT(pid, 0);
  int status = 0;
  bool exited = false;
  for (int k = 0; k < 6000 && (!fs::exists(ckpt) || lines_in() < 2); ++k) {
    if (waitpid(pid, &status, WNOHANG) == pid) {
      exited = true;
      break;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  ASSERT_FALSE(exited) << "the sweep ended before a run was in its checkpoint";
  ASSERT_GE(lines_in(), 2) << "no run in the checkpoint within a minute";
  kill(pid, SIGINT);
  waitpid(pid, &status, 0);
  ASSERT_TRUE(WIFEXITED(status));
  if (WEXITSTATUS(status) == 0)
    GTEST_SKIP() << "the sweep finished before SIGINT arrived (a very fast machine)";
  EXPECT_EQ(WEXITSTATUS(status), 130);
  EXPECT_FALSE(fs::exists(csv)) << "an interrupted sweep wrote its CSV";
  ASSERT_TRUE(fs::exists(ckpt));
  const std::string kept = slurp(ckpt);
  const long runs = lines_in() - 1;
  EXPECT_GE(runs, 1);
  EXPECT_LT(runs, 6);

  // A checkpoint of another design, another --points or another version is refused.
  std::vector<std::string> other = resumable(csv);
  other.insert(other.end(), {"--set", "particles.count=3", "--resume"});
  expect_refused(other, "another design or other settings");
  std::vector<std::string> fewer = resumable(csv, "2", "5");
  fewer.push_back("--resume");
  expect_refused(fewer, "another design or other settings");
  const size_t eol = kept.find('\n');
  json header = json::parse(kept.substr(0, eol));
  header["version"] = "0.0.1";
  std::ofstream(ckpt, std::ios::trunc) << header.dump() << kept.substr(eol);
  std::vector<std::string> again = resumable(csv);
  again.push_back("--resume");
  expect_refused(again, "written by pdamp 0.0.1");
  std::ofstream(ckpt, std::ios::trunc) << "{ not a checkpoint";
  expect_refused(again, "not a pdamp checkpoint");
  std::ofstream(ckpt, std::ios::trunc) << kept;

  // Resumed on another thread count: the same bytes as the uninterrupted run.
  const Result res = pdamp(again);
  ASSERT_EQ(res.rc, 0) << res.err;
  EXPECT_NE(res.err.find("--resume: " + std::to_string(runs) + " of 6 simulations"), std::string::npos)
      << res.err;
  EXPECT_EQ(slurp(csv), slurp(ref));
  EXPECT_FALSE(fs::exists(ckpt)) << "the checkpoint outlived the finished sweep";
  fs::remove(csv);
  fs::remove(ref);
}

TEST(SweepResumeThreads, TimeLimitThenResumeEndsWithTheSameCsv) {
  const std::string ref = csv_in_scratch("ref-t.csv");
  const auto t0 = std::chrono::steady_clock::now();
  ASSERT_EQ(pdamp(resumable(ref, "1")).rc, 0);
  const double full = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  const std::string csv = csv_in_scratch("timed.csv");
  std::vector<std::string> cut = resumable(csv, "1");
  cut.insert(cut.end(), {"--time-limit", fmt::format("{:.3f}", std::max(0.05, 0.5 * full))});
  const Result r = pdamp(cut);
  if (r.rc == 0) GTEST_SKIP() << "finished within half its own time";
  EXPECT_EQ(r.rc, 124) << r.err;
  EXPECT_NE(r.err.find("of 6 frequencies finished"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(csv));
  std::vector<std::string> again = resumable(csv, "2");
  again.push_back("--resume");
  const Result res = pdamp(again);
  ASSERT_EQ(res.rc, 0) << res.err;
  EXPECT_EQ(slurp(csv), slurp(ref));
  EXPECT_FALSE(fs::exists(csv + ".checkpoint"));
  fs::remove(csv);
  fs::remove(ref);
}

}  // namespace
