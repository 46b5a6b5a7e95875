#include "core/capture/sensor_noise.h"

#include <cmath>
#include <vector>

namespace facerig {

namespace {

// The standard normal's quantile at p, by bisection on erfc (to float precision).
double normal_quantile(double p) {
  double lo = -9, hi = 9;
  for (int it = 0; it < 60; ++it) {
    const double mid = 0.5 * (lo + hi);
    (0.5 * std::erfc(-mid / std::sqrt(2.0)) < p ? lo : hi) = mid;
  }
  return 0.5 * (lo + hi);
}

// The quantiles at (i + 0.5) / 65536; the table is symmetric, so half is computed.
const std::vector<float>& quantile_table() {
  static const std::vector<float> table = [] {
    std::vector<float> t(65536);
    for (int i = 0; i < 32768; ++i) {
      const auto q = static_cast<float>(normal_quantile((i + 0.5) / 65536.0));
      t[i] = q;
      t[65535 - i] = -q;
    }
    return t;
  }();
  return table;
}

}  // namespace

SensorNoise::SensorNoise(uint64_t seed, float sigma) : table_(quantile_table().data()), sigma_(sigma), state_(seed) {}

}  // namespace facerig
