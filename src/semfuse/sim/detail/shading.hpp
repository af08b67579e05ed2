#pragma once
/// Procedural textures and lighting of the simulator (internal).

#include <Eigen/Core>
#include <array>
#include <cmath>
#include <cstdint>

#include "semfuse/sim/random.hpp"
#include "semfuse/sim/scene.hpp"

namespace semfuse::sim::detail {

/// Lattice of random values for value noise: 256×256 bytes, periodic. Looking values up
/// is several times cheaper than hashing each lattice corner.
class NoiseTable {
 public:
  explicit NoiseTable(std::uint64_t seed) {
    for (std::size_t i = 0; i < values_.size(); ++i) {
      values_[i] = static_cast<std::uint8_t>(mix64(seed + i) >> 56);
    }
  }
  /// Smooth value noise in [0, 1) on a lattice of unit spacing; `salt` decorrelates uses.
  [[nodiscard]] float noise(float x, float y, unsigned salt) const {
    const float fx = std::floor(x), fy = std::floor(y);
    const auto ix = static_cast<unsigned>(static_cast<int>(fx)) + salt * 97u;
    const auto iy = static_cast<unsigned>(static_cast<int>(fy)) + salt * 59u;
    float tx = x - fx, ty = y - fy;
    tx = tx * tx * (3.f - 2.f * tx);
    ty = ty * ty * (3.f - 2.f * ty);
    auto at = [&](unsigned a, unsigned b) {
      return static_cast<float>(values_[((b & 255u) << 8) | (a & 255u)]) * (1.f / 256.f);
    };
    const float v00 = at(ix, iy), v10 = at(ix + 1, iy), v01 = at(ix, iy + 1),
                v11 = at(ix + 1, iy + 1);
    return (v00 * (1 - tx) + v10 * tx) * (1 - ty) + (v01 * (1 - tx) + v11 * tx) * ty;
  }

 private:
  std::array<std::uint8_t, 65536> values_{};  // 64 KB: stays in L1/L2 next to the frame data
};

/// Brightness factor (≈ 1 ± contrast) of a material's pattern at p_O with unit normal n_O.
[[nodiscard]] inline float pattern_factor(const NoiseTable& nt, const Material& m,
                                          const Eigen::Vector3f& p, const Eigen::Vector3f& n) {
  // Project onto the plane most perpendicular to the normal.
  const float ax = std::abs(n.x()), ay = std::abs(n.y()), az = std::abs(n.z());
  float u, v;
  if (az >= ax && az >= ay) {
    u = p.x();
    v = p.y();
  } else if (ax >= ay) {
    u = p.y();
    v = p.z();
  } else {
    u = p.x();
    v = p.z();
  }
  const float inv = 1.f / m.texture_scale_m;
  switch (m.pattern) {
    case TexturePattern::kWindows: {
      if (az < 0.5f) {  // walls: a grid of windows, 3 m floors
        const float fu = u * (1.f / 3.1f) - std::floor(u * (1.f / 3.1f));
        const float fz =
            (p.z() - 0.15f) * (1.f / 3.0f) - std::floor((p.z() - 0.15f) * (1.f / 3.0f));
        if (fu > 0.22f && fu < 0.78f && fz > 0.32f && fz < 0.8f && p.z() > 1.0f) {
          return 0.28f + 0.1f * nt.noise(u * 0.7f, p.z() * 0.7f, 17);
        }
      }
      return 1.f + m.texture_contrast * 0.4f * (nt.noise(u * 2.f, v * 2.f, 3) - 0.5f);
    }
    case TexturePattern::kTiles: {
      const float fu = u * inv - std::floor(u * inv), fv = v * inv - std::floor(v * inv);
      if (fu < 0.05f || fv < 0.05f) return 0.78f;
      return 1.f + m.texture_contrast * 2.f * (nt.noise(u * inv, v * inv, 5) - 0.5f);
    }
    case TexturePattern::kFoliage: {
      const float a = nt.noise(u * inv, v * inv, 7);
      const float b = nt.noise(u * inv * 3.1f, v * inv * 3.1f, 11);
      return 1.f + m.texture_contrast * 2.f * (0.55f * a + 0.45f * b - 0.5f);
    }
    case TexturePattern::kNoise:
    default: {
      const float a = nt.noise(u * inv, v * inv, 13);
      const float b = nt.noise(u * inv * 4.3f, v * inv * 4.3f, 19);
      return 1.f + m.texture_contrast * 2.f * (0.65f * a + 0.35f * b - 0.5f);
    }
  }
}

}  // namespace semfuse::sim::detail
