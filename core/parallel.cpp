#include "core/parallel.h"

#include <algorithm>
#include <thread>
#include <vector>

namespace facerig {

void parallel_for(int n, int threads, const std::function<void(int)>& fn, const std::atomic<bool>* cancel) {
  std::atomic<int> next{0};
  auto worker = [&] {
    for (int k; (k = next++) < n;) {
      if (cancel && *cancel) return;
      fn(k);
    }
  };
  const int t = std::max(1, std::min(n, threads > 0 ? threads : static_cast<int>(std::thread::hardware_concurrency())));
  std::vector<std::thread> pool;
  for (int i = 1; i < t; ++i) pool.emplace_back(worker);
  worker();
  for (auto& th : pool) th.join();
}

}  // namespace facerig
