#include "sim/parallel.h"

#include <algorithm>
#include <thread>
#include <vector>

namespace pdamp {

int default_threads() {
  return std::max(1u, std::thread::hardware_concurrency());
}

std::exception_ptr parallel_for(std::size_t n, int threads, const std::function<void(std::size_t)>& task,
                                const std::atomic<bool>* stop) {
  std::vector<std::exception_ptr> errors(n);
  std::atomic<std::size_t> next{0};
  auto worker = [&] {
    for (std::size_t i; (i = next.fetch_add(1)) < n;) {
      if (stop && stop->load()) return;
      try {
        task(i);
      } catch (...) {
        errors[i] = std::current_exception();
      }
    }
  };
  const std::size_t want = static_cast<std::size_t>(threads > 0 ? threads : default_threads());
  const std::size_t count = std::max<std::size_t>(1, std::min(want, n));
  std::vector<std::thread> pool;
  for (std::size_t t = 1; t < count; ++t) pool.emplace_back(worker);
  if (n > 0) worker();
  for (auto& t : pool) t.join();
  for (auto& e : errors)
    if (e) return e;
  return nullptr;
}

}  // namespace pdamp
