#pragma once
/// Configuration of ImageFusion (configs/default.yaml, section image_fusion).

#include <cstdint>

#include <vector>
#include "semfuse/core/stamp.hpp"

namespace semfuse::fusion {

/// How the previous fused image is brought into the current frame for eq. 4.
enum class WarpMode {
  kNone,   ///< pixel (u, v) at t−1 is pixel (u, v) at t (static camera)
  kDepth,  ///< backward warp: current depth + ego-motion → pixel in the previous frame
};

/// Element type of the fused image kept between frames (the temporal state).
enum class ImageStateStorage {
  kUint8,    ///< p·255 rounded: 16 B per pixel for ≤ 16 classes (default, fastest)
  kUint16,   ///< p·65535 rounded: 32 B per pixel for ≤ 16 classes
  kFloat32,  ///< exact: 64 B per pixel for ≤ 16 classes (reference / accuracy checks)
};

/// Why the temporal state was dropped before fusing a frame.
enum class TemporalReset {
  kNone,              ///< history was available
  kFirstFrame,        ///< first frame since construction or reset()
  kTimeJump,          ///< stamp − previous stamp > max_time_gap_ns
  kNonMonotonic,      ///< stamp ≤ previous stamp (replayed or reordered frames)
  kResolutionChange,  ///< probability image size or class count changed
  kNoPose,            ///< the trajectory does not cover the previous or the current stamp
};

/// Configuration of ImageFusion.
struct ImageFusionConfig {
  /// Eq. 4 on/off; off: the fused image is the current segmentation plus detections.
  bool temporal_smoothing = true;
  /// Per-class α of eq. 4 (taxonomy order, Taxonomy::smoothing_alphas()); empty = 0.5 for all.
  std::vector<float> smoothing_alpha;
  /// Warp of the previous fused image into the current frame.
  WarpMode warp = WarpMode::kDepth;
  /// A larger gap between frames drops the history: 0.5 s is 5 frames at 10 Hz, beyond that the
  /// warp extrapolates too far and dynamic objects have moved on.
  Stamp max_time_gap_ns = 500'000'000;
  /// Depth values outside [min_depth_m, max_depth_m] (and NaN, 0) are invalid. RealSense D455
  /// depth is unreliable below ~0.4 m and beyond ~20 m at its 95 mm baseline.
  float min_depth_m = 0.3f;
  float max_depth_m = 40.f;
  /// Occlusion test of the warp: history is kept only when the depth predicted for the previous
  /// frame agrees with the depth the previous frame measured there within this fraction.
  float depth_consistency_rel = 0.1f;
  /// Pixels without valid depth (sky, beyond range) are warped as points at infinity (rotation
  /// only), and keep history only where the previous frame had no valid depth either.
  bool warp_invalid_depth_at_infinity = true;
  /// Eq. 5 on/off (RGB and thermal boxes).
  bool detection_fusion = true;
  /// Eq. 5 only on a box's foreground (needs depth): the pixels of a box, an RGB box or the RGB
  /// pixels a thermal box covers, are split into clusters at gaps in depth, and only the cluster
  /// that holds the box's depth quantile takes the detection — cloud fusion's Fig. 7 selection
  /// (depth_cluster.hpp) on the depth image. Off = the paper's eq. 5: the box's Gaussian paints
  /// whatever lies behind the object as well. Pixels without valid depth take no detection.
  bool foreground_clustering = false;
  /// Depth quantile whose cluster is the foreground.
  float foreground_quantile = 0.25f;
  /// Depth gap that splits clusters (m).
  float depth_gap_m = 0.5f;
  /// Temporal state element type (compact storage: see docs/image-fusion.md for the error bound).
  ImageStateStorage storage = ImageStateStorage::kUint8;
  /// Write the float fused probabilities into the result (24 MB per 848×480×15 frame, the largest
  /// cost of a frame); off: labels only, probabilities via ImageFusion::fused_probabilities().
  bool output_probabilities = true;
  /// Worker threads (rows are split into this many blocks); 1 = run on the calling thread.
  int threads = 1;
};

}  // namespace semfuse::fusion
