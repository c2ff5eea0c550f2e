#include "exec/mpi.h"

#include <mpi.h>
#include <sched.h>

#include <chrono>
#include <condition_variable>
#include <cstring>
#include <deque>
#include <list>
#include <map>
#include <mutex>
#include <optional>
#include <stdexcept>
#include <thread>
#include <type_traits>
#include <unordered_map>
#include <unordered_set>

#include "exec/hash.h"

namespace pdamp::opt {
namespace {

using Bytes = std::vector<std::uint8_t>;
using nlohmann::json;

// Messages, all on MPI_COMM_WORLD. Coordinator to worker: config (threads per rank), task,
// cancel (a task id), exit. Worker to coordinator: hello (its threads), result, bye (the last
// message it sends, after every result it will ever send).
enum Tag : int { tag_config = 1, tag_hello, tag_task, tag_cancel, tag_exit, tag_result, tag_bye };

// Idle wait of a communication loop between polls. Open MPI's blocking receive spins a core,
// which would take it from the simulations; 1 ms is nothing beside a run (tens of ms at least).
constexpr auto poll_interval = std::chrono::milliseconds(1);
// How often a caller waiting in run() looks at its stop flag.
constexpr auto stop_interval = std::chrono::milliseconds(20);

// Designs a worker keeps. The coordinator mirrors the same first-in-first-out list per worker
// (both apply the same insertions in the same order: messages from one rank arrive in order),
// so it knows which designs it need not send again without the worker telling it.
constexpr size_t design_cache = 64;

// Every rank runs the same binary on the same kind of machine, so numbers travel as their bytes.
struct Writer {
  Bytes b;
  template <class T>
  void put(const T& v) {
    static_assert(std::is_trivially_copyable_v<T>);
    const auto* p = reinterpret_cast<const std::uint8_t*>(&v);
    b.insert(b.end(), p, p + sizeof v);
  }
  void put_bytes(const void* data, size_t n) {
    put<std::uint64_t>(n);
    const auto* p = static_cast<const std::uint8_t*>(data);
    b.insert(b.end(), p, p + n);
  }
  void put_bytes(const Bytes& v) { put_bytes(v.data(), v.size()); }
  void put_string(const std::string& s) { put_bytes(s.data(), s.size()); }
};

struct Reader {
  const Bytes& b;
  size_t at = 0;
  void need(size_t n) const {
    if (b.size() - at < n) throw std::runtime_error("MPI message shorter than its contents");
  }
  template <class T>
  T get() {
    need(sizeof(T));
    T v;
    std::memcpy(&v, b.data() + at, sizeof v);
    at += sizeof v;
    return v;
  }
  Bytes get_bytes() {
    const auto n = get<std::uint64_t>();
    need(n);
    Bytes v(b.begin() + static_cast<std::ptrdiff_t>(at), b.begin() + static_cast<std::ptrdiff_t>(at + n));
    at += n;
    return v;
  }
  std::string get_string() {
    const Bytes v = get_bytes();
    return std::string(v.begin(), v.end());
  }
};

// The identity of a design on the wire (exec/hash.h). A collision between two designs of one
// command (about 2^-64 per pair) would run a task on the wrong design.
std::uint64_t wire_hash(const void* data, size_t n, std::uint64_t h = kFnvOffset) {
  return fnv1a(std::string_view(static_cast<const char*>(data), n), h);
}

// What became of one task: its result, or the error it threw as kind, message and path, so a
// worker's failure is rethrown on the coordinator as the same type with the same message.
enum class Status : std::uint8_t { ok, design_error, simulation_error, stopped, other_error };

struct Outcome {
  std::uint64_t id = 0;
  Status status = Status::ok;
  RunResult result;
  std::string message, path;
};

// The outcome of the exception being handled.
Outcome failure(std::uint64_t id) {
  Outcome o;
  o.id = id;
  try {
    throw;
  } catch (const StoppedError& e) {
    o.status = Status::stopped;
    o.message = e.what();
  } catch (const DesignError& e) {
    o.status = Status::design_error;
    o.message = e.what();
    o.path = e.path();
  } catch (const SimulationError& e) {
    o.status = Status::simulation_error;
    o.message = e.what();
  } catch (const std::exception& e) {
    o.status = Status::other_error;
    o.message = e.what();
  } catch (...) {
    o.status = Status::other_error;
    o.message = "unknown error";
  }
  return o;
}

[[noreturn]] void rethrow(const Outcome& o) {
  switch (o.status) {
    case Status::stopped:
      throw StoppedError();
    case Status::design_error:
      throw DesignError(o.message, o.path);
    case Status::simulation_error:
      throw SimulationError(o.message);
    default:
      throw std::runtime_error(o.message);
  }
}

Bytes encode(const Outcome& o) {
  Writer w;
  w.put(o.id);
  w.put(o.status);
  if (o.status == Status::ok) {
    // CBOR keeps every double's bits, and result_to_json writes every field of RunResult.
    w.put_bytes(json::to_cbor(result_to_json(o.result)));
  } else {
    w.put_string(o.message);
    w.put_string(o.path);
  }
  return std::move(w.b);
}

Outcome decode_outcome(const Bytes& b) {
  Reader r{b};
  Outcome o;
  o.id = r.get<std::uint64_t>();
  o.status = r.get<Status>();
  if (o.status == Status::ok) {
    o.result = result_from_json(json::from_cbor(r.get_bytes()));
  } else {
    o.message = r.get_string();
    o.path = r.get_string();
  }
  return o;
}

// Receives the message `status` announced.
Bytes receive(const MPI_Status& status) {
  int n = 0;
  MPI_Get_count(&status, MPI_BYTE, &n);
  Bytes b(static_cast<size_t>(n));
  MPI_Recv(b.data(), n, MPI_BYTE, status.MPI_SOURCE, status.MPI_TAG, MPI_COMM_WORLD, MPI_STATUS_IGNORE);
  return b;
}

// The next message from `source` (MPI_ANY_SOURCE too) with `tag` (or MPI_ANY_TAG), polling
// rather than blocking so that a waiting rank does not spin a core.
MPI_Status wait_probe(int source, int tag) {
  for (;;) {
    int flag = 0;
    MPI_Status status;
    MPI_Iprobe(source, tag, MPI_COMM_WORLD, &flag, &status);
    if (flag) return status;
    std::this_thread::sleep_for(poll_interval);
  }
}

// Sends without blocking: two ranks that both sent a large message with MPI_Send at once would
// wait for each other for ever. Buffers live until their send completed.
class Outbox {
 public:
  void post(int dest, int tag, Bytes b) {
    sends_.push_back({std::move(b), MPI_REQUEST_NULL});
    Send& s = sends_.back();
    MPI_Isend(s.bytes.data(), static_cast<int>(s.bytes.size()), MPI_BYTE, dest, tag, MPI_COMM_WORLD,
              &s.request);
  }
  void progress() {
    for (auto it = sends_.begin(); it != sends_.end();) {
      int flag = 0;
      MPI_Test(&it->request, &flag, MPI_STATUS_IGNORE);
      it = flag ? sends_.erase(it) : std::next(it);
    }
  }
  bool empty() const { return sends_.empty(); }

 private:
  struct Send {
    Bytes bytes;
    MPI_Request request;
  };
  std::list<Send> sends_;  // a list: MPI holds the buffer's address until the send completes
};

// Runs tasks on a fixed set of threads; every submitted task gives exactly one outcome (a
// cancelled one an error), which the owner collects with take().
class TaskPool {
 public:
  struct Job {
    std::uint64_t id = 0;
    std::shared_ptr<const Design> design;
    double frequency = 0;
    int replicate = 0;
  };

  // `wake` is called (no lock held) after each outcome, to rouse the owner's loop.
  TaskPool(int threads, std::function<void()> wake) : wake_(std::move(wake)) {
    for (int i = 0; i < threads; ++i) threads_.emplace_back([this] { work(); });
  }
  // Cancels whatever runs and waits for the threads.
  ~TaskPool() {
    {
      std::lock_guard lock(m_);
      closing_ = true;
      for (auto& [id, flag] : flags_) flag->store(true);
    }
    work_cv_.notify_all();
    for (auto& t : threads_) t.join();
  }

  void submit(Job j) {
    {
      std::lock_guard lock(m_);
      flags_[j.id] = std::make_shared<std::atomic<bool>>(false);
      queue_.push_back(std::move(j));
    }
    work_cv_.notify_one();
  }
  void cancel(std::uint64_t id) {
    std::lock_guard lock(m_);
    if (auto it = flags_.find(id); it != flags_.end()) it->second->store(true);
  }
  std::vector<Outcome> take() {
    std::lock_guard lock(m_);
    std::vector<Outcome> out;
    out.swap(done_);
    return out;
  }
  // Waits until an outcome is there or `d` passed.
  void wait_for(std::chrono::milliseconds d) {
    std::unique_lock lock(m_);
    done_cv_.wait_for(lock, d, [&] { return !done_.empty(); });
  }

 private:
  void work() {
    for (;;) {
      Job j;
      std::shared_ptr<std::atomic<bool>> stop;
      {
        std::unique_lock lock(m_);
        work_cv_.wait(lock, [&] { return closing_ || !queue_.empty(); });
        if (closing_) return;
        j = std::move(queue_.front());
        queue_.pop_front();
        stop = flags_.at(j.id);
      }
      Outcome o;
      try {
        if (stop->load()) throw StoppedError();
        o.result = run_task(*j.design, j.frequency, j.replicate, stop.get());
        o.id = j.id;
      } catch (...) {
        o = failure(j.id);
      }
      {
        std::lock_guard lock(m_);
        flags_.erase(j.id);
        done_.push_back(std::move(o));
      }
      done_cv_.notify_all();
      if (wake_) wake_();
    }
  }

  std::function<void()> wake_;
  std::mutex m_;
  std::condition_variable work_cv_, done_cv_;
  bool closing_ = false;
  std::deque<Job> queue_;
  std::unordered_map<std::uint64_t, std::shared_ptr<std::atomic<bool>>> flags_;  // per task, for cancel
  std::vector<Outcome> done_;
  std::vector<std::thread> threads_;
};

// A design as the tasks of one run() call carry it.
struct Shipped {
  std::shared_ptr<const Design> design;  // a copy: a local run may outlive a stopped run()
  Bytes wire;                            // CBOR of design_to_json
  std::uint64_t hash = 0;                // of the wire form and the source name
};

std::shared_ptr<const Shipped> ship(const Design& d) {
  auto s = std::make_shared<Shipped>();
  s->design = std::make_shared<const Design>(d);
  s->wire = json::to_cbor(design_to_json(d));
  s->hash = wire_hash(d.source.data(), d.source.size(), wire_hash(s->wire.data(), s->wire.size()));
  return s;
}

// One run() call in flight: what the communication thread fills in and its caller waits for.
struct Call {
  explicit Call(size_t n) : results(n), errors(n), remaining(n) {}
  std::atomic<bool> cancelled{false};  // by its caller (stopped, or `done` threw)
  std::mutex m;
  std::condition_variable cv;
  std::vector<RunResult> results;
  std::vector<std::optional<Outcome>> errors;
  std::deque<size_t> finished;  // succeeded, not yet handed to `done`
  size_t remaining;
};

struct Item {
  std::shared_ptr<Call> call;
  size_t index = 0;
  std::shared_ptr<const Shipped> design;
  double frequency = 0;
  int replicate = 0;
};

}  // namespace

// The coordinator's side: a queue of tasks in submission order and one communication thread
// that gives each to the rank with the most free slots (rank 0's own threads included), sends
// results back to their calls and cancels the tasks of calls that gave up.
struct MpiContext::Coordinator {
  Coordinator(int size, int threads) {
    // Hand-shake before the communication thread starts: this thread is the only one calling MPI.
    ranks_ = std::vector<Rank>(static_cast<size_t>(size));
    ranks_[0].capacity = threads > 0 ? threads : affinity_cores();
    for (int r = 1; r < size; ++r) MPI_Send(&threads, 1, MPI_INT, r, tag_config, MPI_COMM_WORLD);
    for (int r = 1; r < size; ++r)
      MPI_Recv(&ranks_[static_cast<size_t>(r)].capacity, 1, MPI_INT, r, tag_hello, MPI_COMM_WORLD,
               MPI_STATUS_IGNORE);
    for (const Rank& r : ranks_) slots += r.capacity;
    pool_ = std::make_unique<TaskPool>(ranks_[0].capacity, [this] { poke(); });
    thread_ = std::thread([this] { loop(); });
  }

  // Cancels everything in flight, stops the workers (each says bye after its last result) and
  // the thread. Calls still waiting are left waiting: shut down only once no command runs.
  void shutdown() {
    {
      std::lock_guard lock(m_);
      if (closing_) return;
      closing_ = true;
    }
    wake_.notify_all();
    thread_.join();
  }
  ~Coordinator() { shutdown(); }

  void submit(std::vector<Item> items) {
    {
      std::lock_guard lock(m_);
      if (closing_) throw std::logic_error("MpiRunner used after MPI was shut down");
      for (Item& i : items) incoming_.push_back(std::move(i));
      dirty_ = true;
    }
    wake_.notify_all();
  }

  void cancel(std::shared_ptr<Call> call) {
    call->cancelled = true;
    {
      std::lock_guard lock(m_);
      cancels_.push_back(std::move(call));
      dirty_ = true;
    }
    wake_.notify_all();
  }

  int slots = 0;

  std::vector<int> given() const {
    std::vector<int> n;
    for (const Rank& r : ranks_) n.push_back(r.given.load());
    return n;
  }

 private:
  struct Rank {
    int capacity = 0, busy = 0;
    std::atomic<int> given{0};       // tasks handed to it (read by other threads)
    std::deque<std::uint64_t> sent;  // designs it holds, oldest first (rank > 0)
    std::unordered_set<std::uint64_t> holds;
  };
  struct InFlight {
    Item item;
    int rank = 0;
  };

  void poke() {
    {
      std::lock_guard lock(m_);
      dirty_ = true;
    }
    wake_.notify_all();
  }

  void loop() {
    for (;;) {
      std::vector<Item> fresh;
      std::vector<std::shared_ptr<Call>> cancels;
      {
        std::unique_lock lock(m_);
        wake_.wait_for(lock, poll_interval, [&] { return dirty_; });
        dirty_ = false;
        if (closing_) break;
        fresh.swap(incoming_);
        cancels.swap(cancels_);
      }
      for (Item& i : fresh) queue_.push_back(std::move(i));
      for (const auto& c : cancels) withdraw(*c);
      for (Outcome& o : pool_->take()) deliver(std::move(o));
      for (int flag = 1; flag;) {
        MPI_Status status;
        MPI_Iprobe(MPI_ANY_SOURCE, tag_result, MPI_COMM_WORLD, &flag, &status);
        if (flag) deliver(decode_outcome(receive(status)));
      }
      dispatch();
      out_.progress();
    }
    finish();
  }

  void dispatch() {
    while (!queue_.empty()) {
      int best = -1, best_free = 0;
      for (int r = 0; r < static_cast<int>(ranks_.size()); ++r) {
        const int free = ranks_[r].capacity - ranks_[r].busy;
        if (free > best_free) best = r, best_free = free;
      }
      if (best < 0) return;
      Item item = std::move(queue_.front());
      queue_.pop_front();
      if (item.call->cancelled) continue;
      const std::uint64_t id = next_id_++;
      if (best == 0) {
        pool_->submit({id, item.design->design, item.frequency, item.replicate});
      } else {
        send_task(best, id, item);
      }
      ++ranks_[best].busy;
      ++ranks_[best].given;
      flight_.emplace(id, InFlight{std::move(item), best});
    }
  }

  void send_task(int rank, std::uint64_t id, const Item& item) {
    Rank& r = ranks_[rank];
    const Shipped& s = *item.design;
    const bool with_design = !r.holds.count(s.hash);
    Writer w;
    w.put(id);
    w.put(s.hash);
    w.put(item.frequency);
    w.put(item.replicate);
    w.put<std::uint8_t>(with_design);
    if (with_design) {
      w.put_string(s.design->source);
      w.put_bytes(s.wire);
      r.sent.push_back(s.hash);
      r.holds.insert(s.hash);
      if (r.sent.size() > design_cache) r.holds.erase(r.sent.front()), r.sent.pop_front();
    }
    out_.post(rank, tag_task, std::move(w.b));
  }

  // Drops a cancelled call's queued tasks and cancels those in flight (their outcomes, which
  // still come back and free the slot, are then dropped).
  void withdraw(const Call& call) {
    std::erase_if(queue_, [&](const Item& i) { return i.call.get() == &call; });
    for (auto& [id, f] : flight_) {
      if (f.item.call.get() != &call) continue;
      if (f.rank == 0) {
        pool_->cancel(id);
      } else {
        Writer w;
        w.put(id);
        out_.post(f.rank, tag_cancel, std::move(w.b));
      }
    }
  }

  void deliver(Outcome o) {
    auto it = flight_.find(o.id);
    if (it == flight_.end()) return;
    InFlight f = std::move(it->second);
    flight_.erase(it);
    --ranks_[f.rank].busy;
    Call& c = *f.item.call;
    {
      std::lock_guard lock(c.m);
      if (c.cancelled) return;
      const size_t i = f.item.index;
      if (o.status == Status::ok) {
        c.results[i] = std::move(o.result);
        c.finished.push_back(i);
      } else {
        c.errors[i] = std::move(o);
      }
      --c.remaining;
    }
    c.cv.notify_all();
  }

  // Stops the local threads, tells every worker to exit and takes in what they still send
  // until each said bye, so that no send of theirs is left waiting when MPI finalises.
  void finish() {
    pool_.reset();
    for (int r = 1; r < static_cast<int>(ranks_.size()); ++r) out_.post(r, tag_exit, {});
    for (int byes = 0; byes + 1 < static_cast<int>(ranks_.size());) {
      const MPI_Status status = wait_probe(MPI_ANY_SOURCE, MPI_ANY_TAG);
      receive(status);
      if (status.MPI_TAG == tag_bye) ++byes;
      out_.progress();
    }
    while (!out_.empty()) out_.progress();
  }

  // Shared with the callers, under m_.
  std::mutex m_;
  std::condition_variable wake_;
  bool dirty_ = false, closing_ = false;
  std::vector<Item> incoming_;
  std::vector<std::shared_ptr<Call>> cancels_;
  // The communication thread's alone.
  std::deque<Item> queue_;
  std::vector<Rank> ranks_;
  std::unordered_map<std::uint64_t, InFlight> flight_;
  std::uint64_t next_id_ = 1;
  Outbox out_;
  std::unique_ptr<TaskPool> pool_;
  std::thread thread_;
};

namespace {

class MpiRunner : public Runner {
 public:
  explicit MpiRunner(std::shared_ptr<MpiContext::Coordinator> c) : c_(std::move(c)) {}

  std::vector<RunResult> run(const std::vector<RunTask>& tasks, const std::atomic<bool>* stop,
                             const std::function<void(size_t index, const RunResult&)>& done) override {
    if (tasks.empty()) return {};
    auto call = std::make_shared<Call>(tasks.size());
    std::map<const Design*, std::shared_ptr<const Shipped>> shipped;
    std::vector<Item> items;
    items.reserve(tasks.size());
    for (size_t i = 0; i < tasks.size(); ++i) {
      auto& s = shipped[tasks[i].design];
      if (!s) s = ship(*tasks[i].design);
      items.push_back({call, i, s, tasks[i].frequency, tasks[i].replicate});
    }
    c_->submit(std::move(items));
    // Whatever ends this call early (stop, or `done` throwing) withdraws its tasks.
    struct Withdraw {
      MpiContext::Coordinator& c;
      std::shared_ptr<Call> call;
      bool armed = true;
      ~Withdraw() {
        if (armed) c.cancel(call);
      }
    } withdraw{*c_, call};
    std::unique_lock lock(call->m);
    for (;;) {
      call->cv.wait_for(lock, stop_interval, [&] { return !call->finished.empty() || call->remaining == 0; });
      std::deque<size_t> now;
      now.swap(call->finished);
      const bool all = call->remaining == 0;
      lock.unlock();
      if (done)
        for (size_t i : now) done(i, call->results[i]);
      if (all) break;
      if (stop && stop->load()) throw StoppedError();
      lock.lock();
    }
    withdraw.armed = false;
    for (const auto& e : call->errors)
      if (e) rethrow(*e);
    return std::move(call->results);
  }

  int slots() const override { return c_->slots; }

 private:
  std::shared_ptr<MpiContext::Coordinator> c_;
};

}  // namespace

int affinity_cores() {
  cpu_set_t set;
  CPU_ZERO(&set);
  if (sched_getaffinity(0, sizeof set, &set) != 0) return default_threads();
  return std::max(1, CPU_COUNT(&set));
}

MpiContext::MpiContext(int* argc, char*** argv) {
  int provided = 0;
  MPI_Init_thread(argc, argv, MPI_THREAD_SERIALIZED, &provided);
  // The default, said here: an MPI error (a dead rank included) ends the whole job rather than
  // leaving a rank waiting for a message that will never come.
  MPI_Comm_set_errhandler(MPI_COMM_WORLD, MPI_ERRORS_ARE_FATAL);
  MPI_Comm_rank(MPI_COMM_WORLD, &rank_);
  MPI_Comm_size(MPI_COMM_WORLD, &size_);
  if (provided < MPI_THREAD_SERIALIZED) {
    MPI_Finalize();
    throw std::runtime_error(
        "the MPI library gives no MPI_THREAD_SERIALIZED, which pdamp's coordinator needs");
  }
}

MpiContext::~MpiContext() {
  if (coordinator()) {
    if (coordinator_) {
      coordinator_->shutdown();
    } else {
      // No command asked for a runner: the workers still wait for their configuration.
      for (int r = 1; r < size_; ++r) MPI_Send(nullptr, 0, MPI_BYTE, r, tag_exit, MPI_COMM_WORLD);
      for (int r = 1; r < size_; ++r)
        MPI_Recv(nullptr, 0, MPI_BYTE, r, tag_bye, MPI_COMM_WORLD, MPI_STATUS_IGNORE);
    }
  }
  coordinator_.reset();
  MPI_Finalize();
}

std::unique_ptr<Runner> MpiContext::runner(int threads) {
  if (!coordinator()) throw std::logic_error("MpiContext::runner on a worker rank");
  if (!coordinator_) {
    coordinator_ = std::make_shared<Coordinator>(size_, threads);
    threads_ = threads;
  } else if (threads != threads_) {
    throw std::logic_error("MpiContext::runner: the ranks already run another thread count");
  }
  return std::make_unique<MpiRunner>(coordinator_);
}

std::vector<int> MpiContext::tasks_per_rank() const {
  return coordinator_ ? coordinator_->given() : std::vector<int>{};
}

void MpiContext::serve() {
  if (coordinator()) throw std::logic_error("MpiContext::serve on the coordinator");
  {
    const MPI_Status first = wait_probe(0, MPI_ANY_TAG);
    const Bytes b = receive(first);
    if (first.MPI_TAG == tag_exit) {
      MPI_Send(nullptr, 0, MPI_BYTE, 0, tag_bye, MPI_COMM_WORLD);
      return;
    }
    int threads = 0;
    std::memcpy(&threads, b.data(), std::min(b.size(), sizeof threads));
    threads = threads > 0 ? threads : affinity_cores();
    MPI_Send(&threads, 1, MPI_INT, 0, tag_hello, MPI_COMM_WORLD);
    struct Held {
      std::shared_ptr<const Design> design;
      Outcome error;  // when the design could not be read back
    };
    std::unordered_map<std::uint64_t, Held> designs;
    std::deque<std::uint64_t> order;  // the coordinator's mirror of it: Coordinator::send_task
    Outbox out;
    {
      TaskPool pool(threads, {});
      for (bool leaving = false; !leaving;) {
        bool busy = false;
        for (const Outcome& o : pool.take()) out.post(0, tag_result, encode(o)), busy = true;
        for (int flag = 1; flag && !leaving;) {
          MPI_Status status;
          MPI_Iprobe(0, MPI_ANY_TAG, MPI_COMM_WORLD, &flag, &status);
          if (!flag) break;
          busy = true;
          const Bytes m = receive(status);
          Reader r{m};
          if (status.MPI_TAG == tag_exit) {
            leaving = true;
          } else if (status.MPI_TAG == tag_cancel) {
            pool.cancel(r.get<std::uint64_t>());
          } else if (status.MPI_TAG == tag_task) {
            TaskPool::Job j;
            j.id = r.get<std::uint64_t>();
            const auto hash = r.get<std::uint64_t>();
            j.frequency = r.get<double>();
            j.replicate = r.get<int>();
            if (r.get<std::uint8_t>()) {
              const std::string source = r.get_string();
              Held h;
              try {
                h.design =
                    std::make_shared<const Design>(design_from_json(json::from_cbor(r.get_bytes()), source));
              } catch (...) {
                h.error = failure(0);
              }
              designs[hash] = std::move(h);
              order.push_back(hash);
              if (order.size() > design_cache) designs.erase(order.front()), order.pop_front();
            }
            const Held& h = designs.at(hash);
            if (h.design) {
              j.design = h.design;
              pool.submit(std::move(j));
            } else {
              Outcome o = h.error;
              o.id = j.id;
              out.post(0, tag_result, encode(o));
            }
          }
        }
        out.progress();
        if (!busy) pool.wait_for(poll_interval);
      }
    }  // the pool cancels what runs and joins; outcomes after exit are not sent
    while (!out.empty()) out.progress();
  }
  MPI_Send(nullptr, 0, MPI_BYTE, 0, tag_bye, MPI_COMM_WORLD);
}

}  // namespace pdamp::opt
