// A camera sensor's noise for rendered images: Gaussian samples, deterministic for a seed,
// at a few nanoseconds each (std::normal_distribution over mt19937_64 took half of a
// rendered capture's time). Each draw takes 16 bits of a splitmix64 stream and reads the
// standard normal's inverse CDF at that quantile from a table of 65536 entries: the normal
// distribution to 1/65536 in probability, tails cut at 4.3 sigma.
#pragma once
#include <cmath>
#include <cstdint>

namespace facerig {

class SensorNoise {
 public:
  SensorNoise(uint64_t seed, float sigma);
  float operator()() {
    if (left_ == 0) {
      bits_ = next();
      left_ = 4;
    }
    const auto q = static_cast<uint16_t>(bits_);
    bits_ >>= 16;
    --left_;
    return sigma_ * table_[q];
  }

 private:
  uint64_t next() {
    uint64_t z = (state_ += 0x9E3779B97F4A7C15ull);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    return z ^ (z >> 31);
  }
  const float* table_;
  float sigma_;
  uint64_t state_, bits_ = 0;
  int left_ = 0;
};

// An 8-bit sample from a light value: clamped to 0-255, rounded to nearest.
inline uint8_t to_8bit(float v) {
  v = v < 0.f ? 0.f : v > 255.f ? 255.f : v;
  return static_cast<uint8_t>(std::lround(v));
}

}  // namespace facerig
