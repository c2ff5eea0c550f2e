// The one worker pool: every layer runs its independent tasks through parallel_for.
#pragma once

#include <atomic>
#include <cstddef>
#include <exception>
#include <functional>

namespace pdamp {

// Runs task(i) for every i in [0, n) on up to `threads` threads (0: all cores; the caller's own
// thread among them). Each thread takes the lowest index not yet taken, so a long task never
// holds back the others and results stored by index do not depend on the thread count. Once
// `stop` is set no new index is taken. Exceptions are caught per task; returns the one of the
// lowest index (null when none), for the caller to rethrow after deciding what a stop means.
std::exception_ptr parallel_for(std::size_t n, int threads, const std::function<void(std::size_t)>& task,
                                const std::atomic<bool>* stop = nullptr);

// Threads the machine offers (at least 1).
int default_threads();

}  // namespace pdamp
