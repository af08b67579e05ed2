#pragma once
/// A point cloud with per-point class probabilities, arg-max labels and contributing sources.

#include <cstdint>
#include <vector>

#include "semfuse/core/point_cloud.hpp"
#include "semfuse/core/probabilities.hpp"

namespace semfuse {

/// Bits of SemanticCloud::sources: which inputs contributed to a point's probabilities.
enum SourceBit : std::uint16_t {
  kSourceLidar = 1u << 0,       ///< the LiDAR segmentation network
  kSourceCameraFirst = 1u << 1  ///< camera k sets bit (1 + k); up to 14 cameras
};

/// Bit of camera k in SemanticCloud::sources.
[[nodiscard]] constexpr std::uint16_t camera_source_bit(int k) {
  return static_cast<std::uint16_t>(1u << (1 + k));
}

/// Points (in points.frame_id) with N×C probabilities, labels and source bits.
struct SemanticCloud {
  PointCloud points;
  ClassProbabilities probabilities;    ///< N×C, rows sum to 1
  std::vector<Label> labels;           ///< arg-max of each row
  std::vector<std::uint16_t> sources;  ///< SourceBit mask per point (empty when unknown)

  [[nodiscard]] std::size_t size() const { return points.size(); }
  /// Recomputes labels from probabilities.
  void update_labels() { labels = probabilities.argmax(); }
};

}  // namespace semfuse
