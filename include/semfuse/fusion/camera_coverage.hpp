#pragma once
/// How much of a scan the cameras should have informed, and did. A real-time run whose image
/// segmentation falls behind (frames dropped, cameras silent) still fuses every scan, but part of
/// the field of view gets LiDAR-only labels; this counts that share so that a report can say so.

#include <cstddef>
#include <vector>

#include "semfuse/core/semantic_cloud.hpp"
#include "semfuse/data/sensor_data.hpp"

namespace semfuse::fusion {

/// Points inside the field of view of at least one of the given cameras, and of those the ones a
/// camera contributed to (a camera bit in SemanticCloud::sources).
struct CameraCoverage {
  std::size_t in_fov = 0;
  std::size_t covered = 0;

  /// covered / in_fov; NaN when no point was in view (no camera, or none facing the scan).
  [[nodiscard]] double share() const;
  CameraCoverage& operator+=(const CameraCoverage& other) {
    in_fov += other.in_fov;
    covered += other.covered;
    return *this;
  }
};

/// Counts the fused cloud's points (frame L) that project into the image of one of `cameras`
/// (indices into calibration.cameras) with the static extrinsics — in front of the camera by more
/// than min_depth_m, inside the image, with a range in [min_range_m, max_range_m] — and how many
/// of them carry a camera source bit. The test ignores motion during the sweep (a field-of-view
/// count, not a fusion) and occlusion: an occluded point in view counts as not covered.
[[nodiscard]] CameraCoverage camera_coverage(const SemanticCloud& cloud,
                                             const data::RigCalibration& calibration,
                                             const std::vector<std::size_t>& cameras,
                                             float min_range_m, float max_range_m,
                                             float min_depth_m);

}  // namespace semfuse::fusion
