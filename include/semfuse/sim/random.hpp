#pragma once
/// Deterministic random numbers for the simulator. Everything random is a pure function of a seed
/// and a key (frame stamp, pixel index, ...), so results do not depend on thread scheduling and
/// are identical across runs. No standard-library distributions: their output differs between
/// library implementations.

#include <cmath>
#include <cstdint>

#include "semfuse/core/hash.hpp"

namespace semfuse::sim {

using semfuse::mix64;

/// Hash of two keys.
[[nodiscard]] constexpr std::uint64_t hash2(std::uint64_t a, std::uint64_t b) {
  return mix64(a ^ (mix64(b) + 0x632be59bd9b4e019ULL));
}

/// Hash of three keys.
[[nodiscard]] constexpr std::uint64_t hash3(std::uint64_t a, std::uint64_t b, std::uint64_t c) {
  return hash2(hash2(a, b), c);
}

/// Uniform float in [0, 1) from the top 24 bits of a hash.
[[nodiscard]] constexpr float unit_float(std::uint64_t h) {
  return static_cast<float>(h >> 40) * (1.0f / 16777216.0f);
}

/// Approximately standard-normal float from one hash: the sum of four 16-bit uniforms (Irwin-Hall,
/// variance 1/3) rescaled to unit variance. Tails end at ±3.46σ, which is fine for sensor noise and
/// costs a fraction of Box-Muller.
[[nodiscard]] constexpr float normal_float(std::uint64_t h) {
  const float s = static_cast<float>(h & 0xffff) + static_cast<float>((h >> 16) & 0xffff) +
                  static_cast<float>((h >> 32) & 0xffff) + static_cast<float>(h >> 48);
  constexpr float kScale = 1.7320508f / 65536.0f;  // sqrt(3) / 2^16
  return (s - 2.0f * 65535.0f) * kScale;
}

/// A small sequential generator (SplitMix64) for scene and trajectory generation.
class Rng {
 public:
  explicit Rng(std::uint64_t seed) : state_(mix64(seed)) {}
  /// Next 64 random bits.
  std::uint64_t next() {
    state_ += 0x9e3779b97f4a7c15ULL;
    return mix64(state_);
  }
  /// Uniform double in [0, 1).
  double uniform() { return static_cast<double>(next() >> 11) * (1.0 / 9007199254740992.0); }
  /// Uniform double in [lo, hi).
  double uniform(double lo, double hi) { return lo + (hi - lo) * uniform(); }
  /// Uniform integer in [lo, hi] (inclusive).
  int uniform_int(int lo, int hi) {
    const auto span = static_cast<std::uint64_t>(hi - lo + 1);
    return lo + static_cast<int>(next() % span);
  }
  /// Standard normal (Box-Muller, one value per call).
  double normal() {
    const double u1 = 1.0 - uniform();  // (0, 1]
    const double u2 = uniform();
    return std::sqrt(-2.0 * std::log(u1)) * std::cos(6.283185307179586 * u2);
  }
  /// True with probability p.
  bool bernoulli(double p) { return uniform() < p; }

 private:
  std::uint64_t state_;
};

}  // namespace semfuse::sim
