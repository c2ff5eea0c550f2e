#include "exec/runner.h"

#include <fcntl.h>
#include <fmt/format.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <fstream>
#include <map>
#include <mutex>
#include <stdexcept>
#include <thread>

#include "exec/hash.h"
#include "exec/output.h"

namespace pdamp::opt {
namespace {

using nlohmann::json;

class LocalRunner final : public Runner {
 public:
  explicit LocalRunner(int threads) : threads_(threads > 0 ? threads : default_threads()) {}

  std::vector<RunResult> run(const std::vector<RunTask>& tasks, const std::atomic<bool>* stop,
                             const std::function<void(size_t, const RunResult&)>& done) override {
    const size_t n = tasks.size();
    std::vector<RunResult> results(n);
    std::mutex mu;
    const std::exception_ptr error = parallel_for(
        n, threads_,
        [&](size_t t) {
          results[t] = run_task(*tasks[t].design, tasks[t].frequency, tasks[t].replicate, stop);
          if (done) {
            std::lock_guard<std::mutex> lock(mu);
            done(t, results[t]);
          }
        },
        stop);
    // A run the stop flag abandoned throws too; report the stop, not that.
    if (stop && stop->load()) throw StoppedError();
    if (error) std::rethrow_exception(error);
    return results;
  }
  int slots() const override { return threads_; }

 private:
  int threads_;
};

class BorrowedRunner final : public Runner {
 public:
  explicit BorrowedRunner(Runner& inner) : inner_(inner) {}
  std::vector<RunResult> run(const std::vector<RunTask>& tasks, const std::atomic<bool>* stop,
                             const std::function<void(size_t, const RunResult&)>& done) override {
    return inner_.run(tasks, stop, done);
  }
  int slots() const override { return inner_.slots(); }

 private:
  Runner& inner_;
};

class JournalRunner final : public Runner {
 public:
  JournalRunner(std::unique_ptr<Runner> inner, std::string path, const std::string& identity, bool resume,
                JournalInfo* info)
      : inner_(std::move(inner)), path_(std::move(path)), info_(info) {
    const json header = {{"pdamp_checkpoint", 1}, {"version", PDAMP_VERSION}, {"identity", identity}};
    if (resume) read(header);
    // Rewritten whole (header and every run kept), so a torn last line of a killed run goes;
    // written durably, then appended to, each run's line synced before it counts as kept.
    std::string text = header.dump() + '\n';
    for (const auto& [key, line] : lines_) text += line + '\n';
    write_file_atomic(path_, text);
    fd_ = ::open(path_.c_str(), O_WRONLY | O_APPEND | O_CLOEXEC);
    if (fd_ < 0) throw std::runtime_error(fmt::format("{}: cannot write the checkpoint", path_));
  }
  ~JournalRunner() override {
    if (fd_ >= 0) ::close(fd_);
  }
  JournalRunner(const JournalRunner&) = delete;
  JournalRunner& operator=(const JournalRunner&) = delete;

  std::vector<RunResult> run(const std::vector<RunTask>& tasks, const std::atomic<bool>* stop,
                             const std::function<void(size_t, const RunResult&)>& done) override {
    std::vector<RunResult> results(tasks.size());
    std::vector<RunTask> todo;
    std::vector<size_t> where;
    std::vector<std::string> keys;
    {
      std::lock_guard<std::mutex> lock(mu_);
      for (size_t i = 0; i < tasks.size(); ++i) {
        const std::string key = task_key(tasks[i]);
        if (auto it = found_.find(key); it != found_.end()) {
          results[i] = it->second;
          if (info_) ++info_->reused;
          if (done) done(i, results[i]);
        } else {
          todo.push_back(tasks[i]);
          where.push_back(i);
          keys.push_back(key);
        }
      }
    }
    if (todo.empty()) return results;
    auto record = [&](size_t k, const RunResult& r) {
      const json line = {{"key", keys[k]}, {"result", result_to_json(r)}};
      std::lock_guard<std::mutex> lock(mu_);
      append(line.dump() + '\n');
      found_[keys[k]] = r;
      if (info_) ++info_->appended;
      if (done) done(where[k], r);
    };
    std::vector<RunResult> got = inner_->run(todo, stop, record);
    for (size_t k = 0; k < got.size(); ++k) results[where[k]] = std::move(got[k]);
    return results;
  }
  int slots() const override { return inner_->slots(); }

 private:
  void read(const json& header) {
    std::ifstream in(path_);
    if (!in) return;  // nothing to resume from: start afresh
    std::string line;
    if (!std::getline(in, line)) return;
    json h = json::parse(line, nullptr, false);
    if (h.is_discarded() || !h.is_object() || !h.contains("pdamp_checkpoint"))
      throw std::runtime_error(fmt::format("{}: --resume: not a pdamp checkpoint", path_));
    if (h.value("version", std::string()) != header["version"].get<std::string>())
      throw std::runtime_error(
          fmt::format("{}: --resume: the checkpoint was written by pdamp {} (this is {})", path_,
                      h.value("version", std::string("?")), header["version"].get<std::string>()));
    if (h.value("identity", std::string()) != header["identity"].get<std::string>())
      throw std::runtime_error(
          fmt::format("{}: --resume: the checkpoint is from another design or other settings", path_));
    while (std::getline(in, line)) {
      json j = json::parse(line, nullptr, false);
      // A line cut short by a kill is the run that was being written: run it again.
      if (j.is_discarded() || !j.contains("key") || !j.contains("result")) continue;
      const std::string key = j["key"].get<std::string>();
      if (found_.count(key)) continue;
      found_[key] = result_from_json(j["result"]);
      lines_.emplace_back(key, line);
      if (info_) ++info_->held;
    }
  }

  // One record, written whole and fdatasync'ed: a run is kept once this returns, even across a
  // power cut. A failed write throws (the run is not counted as kept).
  void append(const std::string& text) {
    for (size_t done = 0; done < text.size();) {
      const ssize_t n = ::write(fd_, text.data() + done, text.size() - done);
      if (n < 0 && errno == EINTR) continue;
      if (n <= 0) throw std::runtime_error(fmt::format("{}: cannot append to the checkpoint", path_));
      done += static_cast<size_t>(n);
    }
    if (::fdatasync(fd_) != 0) throw std::runtime_error(fmt::format("{}: cannot sync the checkpoint", path_));
  }

  std::unique_ptr<Runner> inner_;
  std::string path_;
  JournalInfo* info_;
  std::mutex mu_;
  int fd_ = -1;
  std::map<std::string, RunResult> found_;
  std::vector<std::pair<std::string, std::string>> lines_;
};

}  // namespace

std::unique_ptr<Runner> local_runner(int threads) {
  return std::make_unique<LocalRunner>(threads);
}

std::unique_ptr<Runner> borrowed_runner(Runner& inner) {
  return std::make_unique<BorrowedRunner>(inner);
}

RunResult run_task(const Design& d, double frequency, int replicate, const std::atomic<bool>* stop) {
  const Model m = compile_model(d, frequency);
  RunControl ctl;
  ctl.stop = stop;
  return run_one(m, replicate_seed(d.simulation.seed, replicate), ctl);
}

std::string task_key(const RunTask& t) {
  json j = design_to_json(*t.design);
  // What does not change one run's numbers: names, how many replicates and points the command
  // asks for.
  j.erase("name");
  j.erase("description");
  j["simulation"].erase("replicates");
  j["simulation"].erase("points");
  j["simulation"].erase("seed");
  std::uint64_t h = fnv1a(j.dump());
  h = fnv1a(fmt::format("|{:a}|{}", t.frequency, t.seed()), h);
  return fmt::format("{:016x}", h);
}

json tally_json(const ImpactTally& t) {
  return {{"useful", t.useful},     {"harmful", t.harmful},   {"other_wall", t.other_wall},
          {"particle", t.particle}, {"j_useful", t.j_useful}, {"j_harmful", t.j_harmful}};
}

json result_to_json(const RunResult& r) {
  const EnergyLedger& e = r.energy;
  return {{"frequency", r.frequency},
          {"seed", r.seed},
          {"sigma_x", r.sigma_x},
          {"sigma_x_stderr", r.sigma_x_stderr},
          {"batch_sigma", r.batch_sigma},
          {"eme", r.eme},
          {"impacts", tally_json(r.impacts)},
          {"excitation_momentum", r.excitation_momentum},
          {"energy",
           {{"base_work", e.base_work},
            {"structure_damping", e.structure_damping},
            {"contact_damping", e.contact_damping},
            {"friction", e.friction},
            {"stored_change", e.stored_change}}},
          {"max_overlap", r.max_overlap},
          {"dt", r.dt},
          {"steps", r.steps},
          {"window_periods", r.window_periods},
          {"wall_seconds", r.wall_seconds}};
}

RunResult result_from_json(const json& j) {
  RunResult r;
  r.frequency = j.at("frequency").get<double>();
  r.seed = j.at("seed").get<std::uint64_t>();
  r.sigma_x = j.at("sigma_x").get<double>();
  r.sigma_x_stderr = j.at("sigma_x_stderr").get<double>();
  r.batch_sigma = j.at("batch_sigma").get<std::vector<double>>();
  r.eme = j.at("eme").get<double>();
  const json& t = j.at("impacts");
  r.impacts.useful = t.at("useful").get<std::int64_t>();
  r.impacts.harmful = t.at("harmful").get<std::int64_t>();
  r.impacts.other_wall = t.at("other_wall").get<std::int64_t>();
  r.impacts.particle = t.at("particle").get<std::int64_t>();
  r.impacts.j_useful = t.at("j_useful").get<double>();
  r.impacts.j_harmful = t.at("j_harmful").get<double>();
  r.excitation_momentum = j.at("excitation_momentum").get<double>();
  const json& e = j.at("energy");
  r.energy.base_work = e.at("base_work").get<double>();
  r.energy.structure_damping = e.at("structure_damping").get<double>();
  r.energy.contact_damping = e.at("contact_damping").get<double>();
  r.energy.friction = e.at("friction").get<double>();
  r.energy.stored_change = e.at("stored_change").get<double>();
  r.max_overlap = j.at("max_overlap").get<double>();
  r.dt = j.at("dt").get<double>();
  r.steps = j.at("steps").get<std::int64_t>();
  r.window_periods = j.at("window_periods").get<double>();
  r.wall_seconds = j.at("wall_seconds").get<double>();
  return r;
}

std::unique_ptr<Runner> with_journal(std::unique_ptr<Runner> inner, const std::string& path,
                                     const std::string& identity, bool resume, JournalInfo* info) {
  return std::make_unique<JournalRunner>(std::move(inner), path, identity, resume, info);
}

}  // namespace pdamp::opt
