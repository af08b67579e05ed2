#pragma once
/// Temporal jitter of image segmentation: the fraction of pixels on static structure whose label
/// changes between consecutive frames (the paper's motivation for temporal smoothing, eq. 4).

#include <cstdint>
#include <vector>

#include "semfuse/core/camera.hpp"
#include "semfuse/core/pose.hpp"
#include "semfuse/core/probabilities.hpp"
#include "semfuse/core/taxonomy.hpp"

namespace semfuse::eval {

/// Options of LabelFlipRate.
struct LabelFlipConfig {
  int pixel_stride = 2;  ///< evaluate every n-th pixel in both directions (speed)
  /// A warped pixel counts only when the previous frame's depth there agrees with the warped depth
  /// within this fraction (rejects pixels that were occluded in the previous frame).
  double depth_tolerance_ratio = 0.05;
};

/// One frame for LabelFlipRate: predicted and GT labels (row-major width×height), optional depth.
struct FlipFrame {
  const std::vector<Label>* predicted = nullptr;
  const std::vector<Label>* ground_truth = nullptr;
  const std::vector<float>* depth_m = nullptr;  ///< z-depth per pixel (0 / NaN = invalid), or null
  int width = 0, height = 0;
  PinholeCamera camera;  ///< intrinsics of the label images
  Pose T_W_C;            ///< camera pose in the world at the frame's time
};

/// Accumulates label flips between consecutive frames of one camera.
/// With depth, each pixel of frame t is unprojected, moved into frame t−1 through the camera
/// poses and compared with the label there (backward warp, nearest pixel); without depth the same
/// pixel is compared (valid for a static camera only). Only pixels whose ground truth is a static,
/// evaluated class and equal in both frames are counted.
class LabelFlipRate {
 public:
  LabelFlipRate(const Taxonomy& taxonomy, LabelFlipConfig config = {});
  /// Adds a frame (compared with the previous one; the first frame only primes the state).
  void add(const FlipFrame& frame);
  /// Forgets the previous frame (e.g. after a time gap).
  void reset() { have_prev_ = false; }
  /// Fraction (0–1) of compared pixels whose label flipped; NaN before two frames.
  [[nodiscard]] double rate() const;
  [[nodiscard]] std::uint64_t compared() const { return compared_; }
  [[nodiscard]] std::uint64_t flips() const { return flips_; }

 private:
  LabelFlipConfig config_;
  std::vector<bool> static_class_;
  bool have_prev_ = false;
  std::vector<Label> prev_pred_, prev_gt_;
  std::vector<float> prev_depth_;
  int prev_w_ = 0, prev_h_ = 0;
  PinholeCamera prev_camera_;
  Pose prev_T_W_C_;
  std::uint64_t compared_ = 0, flips_ = 0;
  // unproject(u, v) of the sampled pixels (every pixel_stride-th), for rays_camera_: the
  // iterative undistortion runs once per camera, not per frame.
  std::vector<Eigen::Vector3d> rays_;
  PinholeCamera rays_camera_;
};

}  // namespace semfuse::eval
