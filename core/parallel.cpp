#include "core/parallel.h"

#include <algorithm>
#include <exception>
#include <mutex>
#include <thread>
#include <vector>

#include "core/error.h"

namespace facerig {

void throw_if_cancelled(const std::atomic<bool>* cancel, const char* what) {
  if (cancel && cancel->load()) throw Error("", what, "cancelled");
}

void parallel_for(int n, int threads, const std::function<void(int)>& fn, const std::atomic<bool>* cancel) {
  std::atomic<int> next{0};
  std::atomic<bool> failed{false};
  std::exception_ptr first;  // the first error on any thread, rethrown on the caller's
  std::mutex mu;
  auto worker = [&] {
    for (int k; !failed && (k = next++) < n;) {
      if (cancel && *cancel) return;
      try {
        fn(k);
      } catch (...) {
        std::lock_guard<std::mutex> lock(mu);
        if (!first) first = std::current_exception();
        failed = true;
      }
    }
  };
  const int t = std::max(1, std::min(n, threads > 0 ? threads : static_cast<int>(std::thread::hardware_concurrency())));
  std::vector<std::thread> pool;
  for (int i = 1; i < t; ++i) pool.emplace_back(worker);
  worker();
  for (auto& th : pool) th.join();
  if (first) std::rethrow_exception(first);
}

}  // namespace facerig
