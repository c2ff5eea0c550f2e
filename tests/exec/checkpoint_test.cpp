// Runners and checkpoints (exec/runner.h): a design written as JSON reads back to the same
// design, a task's key follows its physics and nothing else, a checkpoint gives back exactly the
// results it was given, and a stopped optimize or trade resumed from its checkpoint ends with
// the numbers of a run that was never interrupted.
#include <gtest/gtest.h>
#include <signal.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <functional>
#include <nlohmann/json.hpp>
#include <thread>

#include "exec/runner.h"
#include "optimize/optimizer.h"
#include "optimize/search_spec.h"
#include "report/report.h"
#include "sim/design.h"
#include "tests/cli_run.h"

namespace pdamp::opt {
namespace {

using nlohmann::json;
namespace fs = std::filesystem;

const fs::path& scratch() {
  static const pdamp::testing::ScratchDir dir("pdamp_checkpoint_test");
  return dir.path();
}

// One ball without gravity or friction (cheap, and its runs are deterministic per seed), with
// a search section small enough for a test: two counts, a few evaluations.
const char* kBall = R"({
  "name": "checkpoint-ball",
  "structure":  { "mass": 0.573, "natural_frequency": 11.4, "damping_ratio": 0.05 },
  "excitation": { "amplitude": 7.5e-4 },
  "container":  { "length": 0.040, "width": 0.025, "height": 0.025 },
  "particles":  { "count": 1, "diameter": 0.019, "density": 7800 },
  "contact":    { "restitution": 0.5, "friction": 0, "wall_stiffness": 1.3e5, "particle_stiffness": 1.0e5 },
  "gravity": 0,
  "simulation": { "periods": 40, "transient_periods": 20, "seed": 1, "replicates": 2 },
  "search": { "length": [0.030, 0.052], "max_evals": 5, "stall": 0, "confirm_replicates": 1, "time_limit": 0,
              "robustness": { "max_evals": 2, "amplitude": false }, "report": { "curve_points": 0 } }
})";

Design ball(const std::vector<Override>& ov = {}) {
  json j = json::parse(kBall);
  apply_overrides(j, ov, "ball.json");
  return design_from_json(j, "ball.json");
}

TEST(DesignJson, EveryShippedDesignReadsBackToItself) {
  int seen = 0;
  for (const char* dir : {"designs", "bench/scenes"})
    for (const auto& e : fs::directory_iterator(fs::path(PDAMP_SOURCE_DIR) / dir)) {
      if (e.path().extension() != ".json") continue;
      const Design d = load_design(e.path().string());
      const json once = design_to_json(d);
      const Design back = design_from_json(once, "back");
      EXPECT_EQ(once.dump(), design_to_json(back).dump()) << e.path();
      // And the physics is the same: the same task key.
      EXPECT_EQ(task_key({&d, 11.0, 3}), task_key({&back, 11.0, 3})) << e.path();
      ++seen;
    }
  EXPECT_GE(seen, 8);
}

std::string key_with(const std::string& path, const json& value) {
  const Design d = ball({{path, value}});
  return task_key({&d, 11.0, 0});
}

TEST(TaskKey, FollowsThePhysicsTheFrequencyAndTheSeedOnly) {
  const Design a = ball();
  const std::string k = task_key({&a, 11.0, 0});
  EXPECT_EQ(k.size(), 16u);
  EXPECT_NE(k, task_key({&a, 11.0, 1}));
  EXPECT_NE(k, task_key({&a, std::nextafter(11.0, 12.0), 0}));
  EXPECT_NE(k, key_with("contact.restitution", 0.51));
  EXPECT_NE(k, key_with("simulation.seed", 2));
  EXPECT_NE(k, key_with("simulation.periods", 41));
  EXPECT_NE(k, key_with("simulation.start", "orbit"));
  // The default start is not written, so keys (and study hashes) from before the option hold.
  EXPECT_EQ(k, key_with("simulation.start", "rest"));
  EXPECT_FALSE(design_to_json(a)["simulation"].contains("start"));
  const Design orbit = ball({{"simulation.start", "orbit"}});
  EXPECT_EQ(design_from_json(design_to_json(orbit), "back").simulation.start, Start::orbit);
  // A warm start's orbit is another run: its own key, and the default (0) not written.
  const Design warm = ball({{"simulation.start", "orbit"}, {"simulation.orbit_damping_ratio", 0.01}});
  const Design own = ball({{"simulation.start", "orbit"}, {"simulation.orbit_damping_ratio", 0}});
  EXPECT_NE(task_key({&orbit, 11.0, 0}), task_key({&warm, 11.0, 0}));
  EXPECT_EQ(task_key({&orbit, 11.0, 0}), task_key({&own, 11.0, 0}));
  EXPECT_EQ(design_from_json(design_to_json(warm), "back").simulation.orbit_damping_ratio, 0.01);
  // What one run does not depend on.
  EXPECT_EQ(k, key_with("name", "another"));
  EXPECT_EQ(k, key_with("simulation.replicates", 7));
  EXPECT_EQ(k, key_with("simulation.points", 5));
}

std::vector<RunTask> tasks_of(const Design& d) {
  std::vector<RunTask> t;
  for (double f : {10.5, 11.4, 12.0})
    for (int r = 0; r < 2; ++r) t.push_back({&d, f, r});
  return t;
}

TEST(JournalThreads, GivesBackExactlyWhatItWasGiven) {
  const Design d = ball();
  const std::string path = (scratch() / "journal").string();
  const std::vector<RunResult> fresh = local_runner(2)->run(tasks_of(d), nullptr);
  JournalInfo first;
  {
    auto j = with_journal(local_runner(2), path, "id", false, &first);
    j->run(tasks_of(d), nullptr);
  }
  EXPECT_EQ(first.appended, 6);
  // A run killed while writing leaves a torn last line: it is dropped, not fatal.
  std::ofstream(path, std::ios::app) << R"({"key":"0123456789abcdef","result":{"freq)";
  JournalInfo again;
  auto j = with_journal(local_runner(2), path, "id", true, &again);
  const std::vector<RunResult> back = j->run(tasks_of(d), nullptr);
  EXPECT_EQ(again.reused, 6);
  EXPECT_EQ(again.appended, 0);
  ASSERT_EQ(back.size(), fresh.size());
  for (size_t i = 0; i < back.size(); ++i) {
    json a = result_to_json(fresh[i]), b = result_to_json(back[i]);
    a.erase("wall_seconds");
    b.erase("wall_seconds");
    EXPECT_EQ(a.dump(), b.dump()) << i;
    EXPECT_EQ(back[i].sigma_x, fresh[i].sigma_x);  // bit for bit, not to a tolerance
  }
}

TEST(JournalThreads, AnotherIdentityOrAForeignFileIsRefused) {
  const Design d = ball();
  const std::string path = (scratch() / "journal-foreign").string();
  with_journal(local_runner(1), path, "one", false)->run({{&d, 11.4, 0}}, nullptr);
  EXPECT_THROW(with_journal(local_runner(1), path, "two", true), std::runtime_error);
  std::ofstream(path) << "mass_ratio,ratio\n0.03,0.5\n";
  try {
    with_journal(local_runner(1), path, "one", true);
    ADD_FAILURE() << "a CSV was taken for a checkpoint";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find(path), std::string::npos) << e.what();
  }
}

RunResult made_up() {
  RunResult r;
  r.frequency = 11.4;
  r.seed = 7;
  r.sigma_x = 1e-3;
  r.sigma_x_stderr = 1e-5;
  r.batch_sigma = {1e-3, 1.1e-3};
  r.impacts.useful = 3;
  r.excitation_momentum = 0.5;
  r.dt = 1e-5;
  r.steps = 1000;
  r.flown_steps = 400;
  r.coarse_steps = 100;
  r.coarse_rejected = 2;
  r.window_periods = 20;
  r.settled = false;
  r.settle_periods = 5;
  return r;
}

TEST(ResultJson, ReadsBackEveryField) {
  const RunResult r = made_up();
  const RunResult back = result_from_json(result_to_json(r));
  EXPECT_EQ(result_to_json(back).dump(), result_to_json(r).dump());
  EXPECT_FALSE(back.settled);
  EXPECT_EQ(back.flown_steps, 400);
  EXPECT_EQ(back.coarse_rejected, 2);
}

// A checkpoint is a file a user can edit: every line that is not a finished run, other than a
// torn last line, refuses the file with one line naming it and the line; nothing is misread.
TEST(Journal, DamagedOrEditedFilesAreRefusedNamingTheLine) {
  const std::string header = journal_header("v", "id") + "\n";
  const json good = {{"key", "0123456789abcdef"}, {"result", result_to_json(made_up())}};
  const auto file = [&](const std::function<void(json&)>& edit) {
    json j = good;
    edit(j);
    return header + good.dump() + "\n" + j.dump() + "\n";
  };
  const JournalContents ok =
      read_journal(file([](json& j) { j["key"] = "fedcba9876543210"; }), "f", "v", "id");
  EXPECT_EQ(ok.records.size(), 2u);
  EXPECT_FALSE(ok.torn);
  // A task written twice (listed twice in one run): one record.
  EXPECT_EQ(read_journal(file([](json&) {}), "f", "v", "id").records.size(), 1u);
  const std::vector<std::pair<std::string, std::string>> bad = {
      {file([](json& j) { j["result"]["sigma_x"] = -1e-3; }), "\"sigma_x\""},
      {file([](json& j) { j["result"]["impacts"]["harmful"] = -2; }), "\"harmful\""},
      {file([](json& j) { j["result"]["steps"] = 1.5; }), "\"steps\""},
      {file([](json& j) { j["result"]["steps"] = 0; }), "\"steps\""},
      {file([](json& j) { j["result"]["flown_steps"] = 5000; }), "\"flown_steps\""},
      {file([](json& j) { j["result"]["dt"] = nullptr; }), "\"dt\""},  // NaN as nlohmann writes it
      {file([](json& j) { j["result"]["seed"] = -7; }), "\"seed\""},
      {file([](json& j) { j["result"]["batch_sigma"][1] = "x"; }), "\"batch_sigma\""},
      {file([](json& j) { j["result"]["settled"] = 1; }), "\"settled\""},
      {file([](json& j) { j["result"].erase("eme"); }), "\"eme\""},
      {file([](json& j) { j["result"]["energy"]["extra"] = 1; }), "\"extra\""},
      {file([](json& j) { j["key"] = 12; }), "\"key\""},
      {file([](json& j) { j["key"] = "0123"; }), "\"key\""},
      {file([](json& j) { j["note"] = "x"; }), "\"note\""},
      {file([](json& j) { j = json::array(); }), "line 3"},
      {header + good.dump().substr(0, 50) + "\n" + good.dump() + "\n", "line 2 is not JSON"},
      {header + R"({"key":"0123456789abcdef","result":{"sigma_x":NaN}})" + "\n", "line 2 is not JSON"},
      {journal_header("w", "id") + "\n", "pdamp w (this is v)"},
      {journal_header("v", "other") + "\n", "another design"},
      {R"({"identity":"id","pdamp_checkpoint":1,"version":"v"})"
       "\n",
       "format 1"},
      {R"({"identity":"id","pdamp_checkpoint":2,"version":"v","x":0})"
       "\n",
       "\"x\""},
      {R"({"identity":"id","pdamp_checkpoint":2,"version":3})"
       "\n",
       "pdamp 3"},
      {"f [Hz],sigma_x [m]\n", "not a pdamp checkpoint"},
      {std::string("\0\xff\x01", 3), "not a pdamp checkpoint"},
  };
  for (const auto& [text, says] : bad) {
    try {
      read_journal(text, "dir/x.checkpoint", "v", "id");
      ADD_FAILURE() << "read: " << text;
    } catch (const std::runtime_error& e) {
      const std::string m = e.what();
      EXPECT_EQ(m.rfind("dir/x.checkpoint: ", 0), 0u) << m;
      EXPECT_NE(m.find(says), std::string::npos) << m;
      EXPECT_EQ(m.find('\n'), std::string::npos) << m;
    }
  }
  // A last line cut short (no newline after it) is the run a kill interrupted: dropped.
  const JournalContents torn =
      read_journal(header + good.dump() + "\n" + good.dump().substr(0, 80), "f", "v", "id");
  EXPECT_TRUE(torn.torn);
  EXPECT_EQ(torn.records.size(), 1u);
  EXPECT_TRUE(read_journal("", "f", "v", "id").records.empty());
}

TEST(Journal, ARunUnderAnotherTasksKeyIsRefused) {
  const Design d = ball({{"simulation.periods", 4}, {"simulation.transient_periods", 1}});
  const std::string path = (scratch() / "journal-swapped").string();
  const std::vector<RunTask> tasks = {{&d, 11.0, 0}, {&d, 12.0, 0}};
  with_journal(local_runner(1), path, "id", false)->run(tasks, nullptr);
  std::ifstream in(path);
  std::string header, a, b;
  std::getline(in, header);
  std::getline(in, a);
  std::getline(in, b);
  in.close();
  json ja = json::parse(a), jb = json::parse(b);
  std::swap(ja["key"], jb["key"]);
  std::ofstream(path) << header << '\n' << ja.dump() << '\n' << jb.dump() << '\n';
  auto j = with_journal(local_runner(1), path, "id", true);
  try {
    j->run(tasks, nullptr);
    ADD_FAILURE() << "a run was answered by another task's result";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find(path), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("edited"), std::string::npos) << e.what();
  }
}

// Sets the stop flag after `after` finished runs, as SIGINT would in the middle of a search.
class StopAfter final : public Runner {
 public:
  StopAfter(int after, std::atomic<bool>& stop) : inner_(local_runner(2)), left_(after), stop_(stop) {}
  std::vector<RunResult> run(const std::vector<RunTask>& tasks, const std::atomic<bool>* stop,
                             const std::function<void(size_t, const RunResult&)>& done) override {
    return inner_->run(tasks, stop, [&](size_t i, const RunResult& r) {
      if (done) done(i, r);
      if (--left_ <= 0) stop_ = true;
    });
  }
  int slots() const override { return 2; }

 private:
  std::unique_ptr<Runner> inner_;
  std::atomic<int> left_;
  std::atomic<bool>& stop_;
};

json stripped(const OptimizeResult& r) {
  json j = result_json(r, "x");
  j.erase("wall_seconds");
  return j;
}

TEST(ResumeThreads, AStoppedOptimisationEndsWithTheSameAnswer) {
  const Design d = ball();
  const SearchSpec s = read_search_spec(d);
  RunOptions ro;
  ro.threads = 2;
  const OptimizeResult whole = optimize_design(d, s, ro);
  ASSERT_TRUE(whole.found);
  ASSERT_GT(whole.simulations, 20);

  const std::string path = (scratch() / "optimize.checkpoint").string();
  std::atomic<bool> stop{false};
  {
    auto j = with_journal(std::make_unique<StopAfter>(whole.simulations / 2, stop), path, "opt", false);
    RunOptions r1 = ro;
    r1.stop = &stop;
    r1.runner = j.get();
    optimize_design(d, s, r1);
  }
  ASSERT_TRUE(stop.load());
  JournalInfo info;
  auto j = with_journal(local_runner(2), path, "opt", true, &info);
  RunOptions r2 = ro;
  r2.runner = j.get();
  const OptimizeResult resumed = optimize_design(d, s, r2);
  EXPECT_GE(info.reused, whole.simulations / 2 - 2);  // runs in flight at the stop are lost
  EXPECT_LT(info.appended, whole.simulations);
  EXPECT_EQ(info.reused + info.appended, whole.simulations);
  EXPECT_EQ(stripped(whole).dump(), stripped(resumed).dump());
}

std::string ball_file() {
  const fs::path p = scratch() / "ball.json";
  std::ofstream(p) << kBall;
  return p.string();
}

// Runs `args --csv FILE` once whole, then again with SIGINT at half the whole run's time and
// once more with --resume; returns (whole CSV, resumed CSV). The signal may come after the end
// on a slow machine: the resume must then change nothing.
struct Interrupted {
  std::string whole, resumed;
  bool stopped = false;         // the signal came before the end (exit 130)
  bool csv_after_stop = false;  // a CSV under the final name right after the stop
  bool checkpoint_after_stop = false;
};
Interrupted interrupted(const std::string& args, const std::string& name) {
  using pdamp::testing::run_cli;
  using pdamp::testing::slurp_file;
  const fs::path whole = scratch() / (name + "-whole.csv"), part = scratch() / (name + "-part.csv");
  const auto t0 = std::chrono::steady_clock::now();
  const auto w = run_cli(fmt::format("{} --csv {}", args, whole.string()));
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  EXPECT_EQ(w.code, 0) << w.err;
  const std::string cmd = fmt::format("{} {} --csv {}", PDAMP_BINARY, args, part.string());
  const pid_t pid = fork();
  if (pid == 0) {
    execl("/bin/sh", "sh", "-c", ("exec " + cmd + " >/dev/null 2>&1").c_str(), static_cast<char*>(nullptr));
    _exit(127);
  }
  std::this_thread::sleep_for(std::chrono::duration<double>(0.5 * seconds));
  kill(pid, SIGINT);
  int status = 0;
  waitpid(pid, &status, 0);
  EXPECT_TRUE(WIFEXITED(status));
  EXPECT_TRUE(WEXITSTATUS(status) == 130 || WEXITSTATUS(status) == 0) << WEXITSTATUS(status);
  Interrupted out;
  out.stopped = WEXITSTATUS(status) == 130;
  out.csv_after_stop = fs::exists(part);
  out.checkpoint_after_stop = fs::exists(part.string() + ".checkpoint");
  const auto r = run_cli(fmt::format("{} --csv {} --resume", args, part.string()));
  EXPECT_EQ(r.code, 0) << r.err;
  out.whole = slurp_file(whole);
  out.resumed = slurp_file(part);
  return out;
}

TEST(StudyCli, SigintThenResumeWritesTheSameCsv) {
  const Interrupted r = interrupted(
      fmt::format("study {} --threads 2 --vary container.length=0.030:0.050:6", ball_file()), "study");
  EXPECT_EQ(std::count(r.whole.begin(), r.whole.end(), '\n'), 7) << r.whole;
  EXPECT_EQ(r.resumed, r.whole);
}

TEST(StudyCliSlow, TimeLimitStopsCleanlyAndResumeFinishes) {
  using pdamp::testing::run_cli;
  using pdamp::testing::slurp_file;
  // Long enough runs (a second or more per point) that 0.3 s cannot finish the study on any machine.
  const std::string args = fmt::format(
      "study {} --threads 2 --vary container.length=0.030:0.050:4 --set simulation.periods=400", ball_file());
  const fs::path whole = scratch() / "tl-whole.csv", part = scratch() / "tl-part.csv";
  ASSERT_EQ(run_cli(fmt::format("{} --csv {}", args, whole.string())).code, 0);
  const auto stopped = run_cli(fmt::format("{} --csv {} --time-limit 0.3", args, part.string()));
  EXPECT_EQ(stopped.code, 130) << stopped.err;
  EXPECT_NE(stopped.err.find("time limit"), std::string::npos) << stopped.err;
  const auto r = run_cli(fmt::format("{} --csv {} --resume", args, part.string()));
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_EQ(slurp_file(part), slurp_file(whole));
}

TEST(TradeCliSlow, SigintThenResumeWritesTheSameCsv) {
  using pdamp::testing::run_cli;
  const std::string design = ball_file();
  const std::string args =
      fmt::format("trade {} --threads 2 --mass-ratios 0.05,0.02,0.035 --max-evals 3", design);
  const Interrupted r = interrupted(args, "trade");
  ASSERT_EQ(std::count(r.whole.begin(), r.whole.end(), '\n'), 4) << r.whole;
  EXPECT_FALSE(fs::exists(scratch() / "trade-whole.csv.checkpoint")) << "removed once the answer is written";
  EXPECT_FALSE(fs::exists(scratch() / "trade-part.csv.checkpoint"))
      << "removed once the resumed answer is written";
  if (r.stopped) {
    EXPECT_FALSE(r.csv_after_stop) << "a stopped trade leaves no CSV that looks like an answer";
    EXPECT_TRUE(r.checkpoint_after_stop);
  }
  EXPECT_EQ(r.resumed, r.whole);

  // A checkpoint of another command line is refused with one line, exit 2.
  const fs::path other = scratch() / "other.checkpoint";
  const std::string one = fmt::format("trade {} --threads 2 --mass-ratios 0.05 --max-evals 2", design);
  ASSERT_EQ(run_cli(fmt::format("{} --checkpoint {}", one, other.string())).code, 0);
  EXPECT_TRUE(fs::exists(other)) << "a checkpoint named with --checkpoint is kept";
  const auto refused = run_cli(fmt::format("{} --checkpoint {} --resume", args, other.string()));
  EXPECT_EQ(refused.code, 2) << refused.err;
  EXPECT_NE(refused.err.find("another design or other settings"), std::string::npos) << refused.err;
  EXPECT_EQ(std::count(refused.err.begin(), refused.err.end(), '\n'), 1) << refused.err;
}

}  // namespace
}  // namespace pdamp::opt
