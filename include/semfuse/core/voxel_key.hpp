#pragma once
/// The one voxel key of the project: integer voxel coordinates packed into 63 bits (21 bits per
/// axis, signed coordinates in [-2^20, 2^20)). Used by the semantic map (voxel and block keys),
/// the GT voxel map and the evaluation.

#include <Eigen/Core>

#include <cmath>
#include <cstdint>
#include <optional>

namespace semfuse {

using VoxelIndex = Eigen::Vector3i;

inline constexpr int kVoxelKeyBits = 21;  ///< per axis
inline constexpr std::int64_t kVoxelKeyOffset = std::int64_t{1} << (kVoxelKeyBits - 1);
inline constexpr std::uint64_t kVoxelKeyMask = (std::uint64_t{1} << kVoxelKeyBits) - 1;

/// True when every coordinate fits the key.
[[nodiscard]] constexpr bool voxel_in_key_range(std::int64_t x, std::int64_t y, std::int64_t z) {
  const auto in = [](std::int64_t v) { return v >= -kVoxelKeyOffset && v < kVoxelKeyOffset; };
  return in(x) && in(y) && in(z);
}

/// Packs voxel (or block) coordinates; they must be within range (voxel_in_key_range).
[[nodiscard]] constexpr std::uint64_t pack_voxel_key(std::int64_t x, std::int64_t y,
                                                     std::int64_t z) {
  return (static_cast<std::uint64_t>(x + kVoxelKeyOffset) << (2 * kVoxelKeyBits)) |
         (static_cast<std::uint64_t>(y + kVoxelKeyOffset) << kVoxelKeyBits) |
         static_cast<std::uint64_t>(z + kVoxelKeyOffset);
}

/// Inverse of pack_voxel_key.
[[nodiscard]] inline VoxelIndex unpack_voxel_key(std::uint64_t key) {
  const auto axis = [](std::uint64_t bits) {
    return static_cast<int>(static_cast<std::int64_t>(bits & kVoxelKeyMask) - kVoxelKeyOffset);
  };
  return {axis(key >> (2 * kVoxelKeyBits)), axis(key >> kVoxelKeyBits), axis(key)};
}

/// Key of the voxel of edge 1 / inv_voxel_size_m that holds p (floor), or nullopt when p is
/// outside the key's range or not finite.
template <typename Scalar>
[[nodiscard]] std::optional<std::uint64_t> voxel_key_of(const Eigen::Matrix<Scalar, 3, 1>& p,
                                                        double inv_voxel_size_m) {
  const double fx = std::floor(static_cast<double>(p.x()) * inv_voxel_size_m);
  const double fy = std::floor(static_cast<double>(p.y()) * inv_voxel_size_m);
  const double fz = std::floor(static_cast<double>(p.z()) * inv_voxel_size_m);
  const double lim = static_cast<double>(kVoxelKeyOffset);
  if (!(fx >= -lim && fx < lim && fy >= -lim && fy < lim && fz >= -lim && fz < lim)) {
    return std::nullopt;
  }
  return pack_voxel_key(static_cast<std::int64_t>(fx), static_cast<std::int64_t>(fy),
                        static_cast<std::int64_t>(fz));
}

}  // namespace semfuse
