#include "exec/runner.h"

#include <fcntl.h>
#include <fmt/format.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <initializer_list>
#include <map>
#include <mutex>
#include <set>
#include <sstream>
#include <stdexcept>
#include <thread>

#include "exec/hash.h"
#include "exec/output.h"

namespace pdamp::opt {
namespace {

using nlohmann::json;

// The checkpoint's format, in its header: a file of another format is refused, not misread.
// 2: results with the steps flown and coarse and the settling (format 1 lacked them).
constexpr int kJournalFormat = 2;

// Readers of a result's JSON that refuse what a run cannot produce, naming the key: a checkpoint
// is a file a user can edit, and a number read from it is taken as a simulation's answer.
void expect_keys(const json& j, const std::string& what, std::initializer_list<const char*> keys) {
  if (!j.is_object()) throw std::invalid_argument(fmt::format("{} is not a JSON object", what));
  for (const char* k : keys)
    if (!j.contains(k)) throw std::invalid_argument(fmt::format("{} has no \"{}\"", what, k));
  for (auto it = j.begin(); it != j.end(); ++it)
    if (std::find_if(keys.begin(), keys.end(), [&](const char* x) { return it.key() == x; }) == keys.end())
      throw std::invalid_argument(fmt::format("{} has an unknown key {}", what, json(it.key()).dump()));
}

enum class Range { any, at_least_0, above_0 };

double real(const json& j, const char* key, Range range) {
  const json& x = j.at(key);
  const double v = x.is_number() ? x.get<double>() : NAN;
  const bool ok = std::isfinite(v) && (range == Range::any || (range == Range::at_least_0 ? v >= 0 : v > 0));
  if (!ok)
    throw std::invalid_argument(fmt::format("\"{}\" is {}, not a finite number{}", key, x.dump(),
                                            range == Range::any          ? ""
                                            : range == Range::at_least_0 ? " >= 0"
                                                                         : " > 0"));
  return v;
}

std::int64_t count(const json& j, const char* key, std::int64_t lo = 0) {
  const json& x = j.at(key);
  if (!x.is_number_integer() || (x.is_number_unsigned() && x.get<std::uint64_t>() > INT64_MAX) ||
      x.get<std::int64_t>() < lo)
    throw std::invalid_argument(fmt::format("\"{}\" is {}, not a whole number >= {}", key, x.dump(), lo));
  return x.get<std::int64_t>();
}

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
      : inner_(std::move(inner)), path_(std::move(path)), identity_(identity), info_(info) {
    if (resume) read();
    // Rewritten whole (header and every run kept), so a torn last line of a killed run goes;
    // written durably, then appended to, each run's line synced before it counts as kept.
    std::string text = journal_header(PDAMP_VERSION, identity_) + '\n';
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
          // The key is a hash of the task; a record under it for another frequency or seed is
          // an edited file, whose other records cannot be trusted either.
          if (it->second.frequency != tasks[i].frequency || it->second.seed != tasks[i].seed())
            throw std::runtime_error(fmt::format(
                "{}: --resume: the run under key {} is at {} Hz with seed {}, its task at {} Hz with "
                "seed {}: the checkpoint was edited; delete it to start over",
                path_, key, it->second.frequency, it->second.seed, tasks[i].frequency, tasks[i].seed()));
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
  void read() {
    if (!std::filesystem::exists(path_)) return;  // nothing to resume from: start afresh
    std::ifstream in(path_, std::ios::binary);
    std::ostringstream text;
    text << in.rdbuf();
    if (!in || in.bad())
      throw std::runtime_error(fmt::format("{}: --resume: cannot read the checkpoint", path_));
    const JournalContents got = read_journal(text.str(), path_, PDAMP_VERSION, identity_);
    if (got.torn)
      fmt::print(stderr,
                 "pdamp: {}: --resume: its last line is cut short (a run stopped while writing it): "
                 "dropped, that simulation runs again\n",
                 path_);
    for (const JournalRecord& r : got.records) {
      found_[r.key] = r.result;
      lines_.emplace_back(r.key, r.line);
    }
    if (info_) info_->held = static_cast<int>(lines_.size());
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
  std::string identity_;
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
          {"flown_steps", r.flown_steps},
          {"coarse_steps", r.coarse_steps},
          {"coarse_rejected", r.coarse_rejected},
          {"window_periods", r.window_periods},
          {"settled", r.settled},
          {"settle_periods", r.settle_periods},
          {"wall_seconds", r.wall_seconds}};
}

RunResult result_from_json(const json& j) {
  expect_keys(j, "the result",
              {"frequency", "seed", "sigma_x", "sigma_x_stderr", "batch_sigma", "eme", "impacts",
               "excitation_momentum", "energy", "max_overlap", "dt", "steps", "flown_steps", "coarse_steps",
               "coarse_rejected", "window_periods", "settled", "settle_periods", "wall_seconds"});
  RunResult r;
  r.frequency = real(j, "frequency", Range::above_0);
  if (!j.at("seed").is_number_unsigned())
    throw std::invalid_argument(fmt::format("\"seed\" is {}, not a whole number >= 0", j.at("seed").dump()));
  r.seed = j.at("seed").get<std::uint64_t>();
  r.sigma_x = real(j, "sigma_x", Range::at_least_0);
  r.sigma_x_stderr = real(j, "sigma_x_stderr", Range::at_least_0);
  const json& batches = j.at("batch_sigma");
  if (!batches.is_array()) throw std::invalid_argument("\"batch_sigma\" is not an array");
  for (const json& b : batches) {
    if (!b.is_number() || !std::isfinite(b.get<double>()) || b.get<double>() < 0)
      throw std::invalid_argument(
          fmt::format("\"batch_sigma\" holds {}, not a finite number >= 0", b.dump()));
    r.batch_sigma.push_back(b.get<double>());
  }
  r.eme = real(j, "eme", Range::any);
  const json& t = j.at("impacts");
  expect_keys(t, "\"impacts\"", {"useful", "harmful", "other_wall", "particle", "j_useful", "j_harmful"});
  r.impacts.useful = count(t, "useful");
  r.impacts.harmful = count(t, "harmful");
  r.impacts.other_wall = count(t, "other_wall");
  r.impacts.particle = count(t, "particle");
  r.impacts.j_useful = real(t, "j_useful", Range::at_least_0);
  r.impacts.j_harmful = real(t, "j_harmful", Range::at_least_0);
  r.excitation_momentum = real(j, "excitation_momentum", Range::at_least_0);
  const json& e = j.at("energy");
  expect_keys(e, "\"energy\"",
              {"base_work", "structure_damping", "contact_damping", "friction", "stored_change"});
  r.energy.base_work = real(e, "base_work", Range::any);
  r.energy.structure_damping = real(e, "structure_damping", Range::any);
  r.energy.contact_damping = real(e, "contact_damping", Range::any);
  r.energy.friction = real(e, "friction", Range::any);
  r.energy.stored_change = real(e, "stored_change", Range::any);
  r.max_overlap = real(j, "max_overlap", Range::at_least_0);
  r.dt = real(j, "dt", Range::above_0);
  // A run measures at least one step over a window longer than 0 (else sigma_x = 0 would read
  // as a perfect damper).
  r.steps = count(j, "steps", 1);
  r.flown_steps = count(j, "flown_steps");
  r.coarse_steps = count(j, "coarse_steps");
  if (r.flown_steps > r.steps || r.coarse_steps > r.steps)
    throw std::invalid_argument(
        fmt::format("\"flown_steps\" {} or \"coarse_steps\" {} is more than \"steps\" {}", r.flown_steps,
                    r.coarse_steps, r.steps));
  r.coarse_rejected = count(j, "coarse_rejected");
  r.window_periods = real(j, "window_periods", Range::above_0);
  if (!j.at("settled").is_boolean())
    throw std::invalid_argument(fmt::format("\"settled\" is {}, not true or false", j.at("settled").dump()));
  r.settled = j.at("settled").get<bool>();
  r.settle_periods = real(j, "settle_periods", Range::at_least_0);
  r.wall_seconds = real(j, "wall_seconds", Range::at_least_0);
  return r;
}

std::string journal_header(const std::string& version, const std::string& identity) {
  return json{{"pdamp_checkpoint", kJournalFormat}, {"version", version}, {"identity", identity}}.dump();
}

JournalContents read_journal(const std::string& text, const std::string& path, const std::string& version,
                             const std::string& identity) {
  const auto refuse = [&](const std::string& why) {
    return std::runtime_error(fmt::format("{}: --resume: {}", path, why));
  };
  JournalContents out;
  if (text.empty()) return out;
  // Lines as the journal writes them: each ends in '\n', except a last one cut short by a kill.
  std::vector<std::string_view> lines;
  for (size_t at = 0; at < text.size();) {
    const size_t end = std::min(text.find('\n', at), text.size());
    lines.emplace_back(text.data() + at, end - at);
    at = end + 1;
  }
  const bool last_ends = text.back() == '\n';
  std::set<std::string> keys;
  const json h = json::parse(lines[0], nullptr, false);
  if (h.is_discarded() || !h.is_object() || !h.contains("pdamp_checkpoint"))
    throw refuse("not a pdamp checkpoint (its first line is not a checkpoint's header)");
  const json no;
  const json& v = h.contains("version") ? h["version"] : no;
  if (!v.is_string() || v.get<std::string>() != version)
    throw refuse(fmt::format("the checkpoint was written by pdamp {} (this is {})",
                             v.is_string() && v.get<std::string>().find_first_of("\n\r") == std::string::npos
                                 ? v.get<std::string>()
                                 : v.dump(),
                             version));
  if (h["pdamp_checkpoint"] != kJournalFormat)
    throw refuse(fmt::format("the checkpoint is in format {}, this pdamp reads format {}",
                             h["pdamp_checkpoint"].dump(), kJournalFormat));
  const json& id = h.contains("identity") ? h["identity"] : no;
  if (!id.is_string() || id.get<std::string>() != identity)
    throw refuse("the checkpoint is from another design or other settings");
  try {
    expect_keys(h, "its header", {"pdamp_checkpoint", "version", "identity"});
  } catch (const std::invalid_argument& e) {
    throw refuse(e.what());
  }
  for (size_t n = 1; n < lines.size(); ++n) {
    const std::string_view line = lines[n];
    if (line.find_first_not_of(" \t\r") == std::string_view::npos) continue;
    const json j = json::parse(line, nullptr, false);
    if (j.is_discarded()) {
      // The run that was being written when the command was killed: dropped, run again.
      if (n + 1 == lines.size() && !last_ends) {
        out.torn = true;
        break;
      }
      throw refuse(fmt::format("line {} is not JSON: the checkpoint is damaged or was edited", n + 1));
    }
    try {
      expect_keys(j, "the line", {"key", "result"});
      const json& k = j["key"];
      if (!k.is_string() || k.get<std::string>().size() != 16 ||
          k.get<std::string>().find_first_not_of("0123456789abcdef") != std::string::npos)
        throw std::invalid_argument(fmt::format("\"key\" is {}, not a task key of 16 hex digits", k.dump()));
      JournalRecord r{k.get<std::string>(), result_from_json(j["result"]), std::string(line)};
      // A task listed twice in one run is written twice, the same run: the first one stands.
      if (keys.insert(r.key).second) out.records.push_back(std::move(r));
    } catch (const std::exception& e) {
      throw refuse(fmt::format("line {}: {}: the checkpoint is damaged or was edited", n + 1, e.what()));
    }
  }
  return out;
}

std::unique_ptr<Runner> with_journal(std::unique_ptr<Runner> inner, const std::string& path,
                                     const std::string& identity, bool resume, JournalInfo* info) {
  return std::make_unique<JournalRunner>(std::move(inner), path, identity, resume, info);
}

}  // namespace pdamp::opt
