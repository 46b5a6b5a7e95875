// The one worker pool of core/: fn(k) for k in [0, n) on `threads` threads (0 = all
// cores), taking indices in order; stops handing out work once *cancel is set. An
// exception thrown by fn on any thread stops the rest and is rethrown to the caller.
#pragma once
#include <atomic>
#include <functional>

namespace facerig {

void parallel_for(int n, int threads, const std::function<void(int)>& fn, const std::atomic<bool>* cancel = nullptr);

// Throws Error("", what, "cancelled") once *cancel is set (a null cancel never is).
void throw_if_cancelled(const std::atomic<bool>* cancel, const char* what);

}  // namespace facerig
