#pragma once
/// Image fusion (paper §III-C, eq. 4–5): temporal smoothing of the RGB segmentation with a depth
/// warp of the previous fused image, RGB detections and thermal detections carried into the RGB
/// image through depth. See docs/image-fusion.md for the rules (warp direction, invalid depth,
/// resets, compact storage and its accuracy cost).

#include <cstdint>
#include <memory>
#include <opencv2/core.hpp>
#include <optional>
#include <string>
#include <vector>

#include "semfuse/core/camera.hpp"
#include "semfuse/core/detection.hpp"
#include "semfuse/core/pose.hpp"
#include "semfuse/core/probabilities.hpp"
#include "semfuse/core/stamp.hpp"
#include "semfuse/core/trajectory.hpp"
#include "semfuse/fusion/image_fusion_config.hpp"

namespace semfuse::fusion {

/// One RGB frame and what goes with it. Pointers are borrowed for the duration of fuse().
struct ImageFusionInput {
  Stamp stamp = 0;
  /// Calibration of the RGB camera at its native resolution (boxes and depth live there).
  PinholeCamera rgb_camera;
  /// Extrinsic of the RGB camera in the base frame.
  Pose T_B_Crgb;
  /// Required. Post-softmax, taxonomy order; may be at a lower resolution than the camera (the
  /// camera model is scaled to it and the fused image has this resolution).
  const ProbabilityImage* rgb_probabilities = nullptr;
  /// Optional depth aligned to the RGB image, at the camera's or the probability image's size:
  /// CV_32FC1 metres along z, or CV_16UC1 millimetres. Absent: no warp, no thermal transfer.
  const cv::Mat* depth = nullptr;
  /// Optional RGB detections in RGB camera pixels.
  const std::vector<Detection>* rgb_detections = nullptr;
  /// A thermal camera with its detections.
  struct Thermal {
    PinholeCamera camera;
    Pose T_B_Ct;
    Stamp stamp = 0;
    const std::vector<Detection>* detections = nullptr;
  };
  std::optional<Thermal> thermal;
  /// Platform trajectory T_W_B(t) for the ego-motion; absent: the camera is assumed static.
  const Trajectory* trajectory = nullptr;
};

/// What happened during one fuse() call.
struct ImageFusionCounters {
  std::size_t pixels = 0;                      ///< pixels of the fused image
  std::size_t pixels_with_depth = 0;           ///< pixels with valid depth
  std::size_t pixels_with_history = 0;         ///< pixels blended with the previous frame (eq. 4)
  std::size_t pixels_warped = 0;               ///< of those, found through the depth warp
  std::size_t rgb_detection_pixels = 0;        ///< pixels changed by at least one RGB box
  std::size_t thermal_pixels_transferred = 0;  ///< pixels changed by at least one thermal box
};

/// Output of ImageFusion::fuse(). The colour overlay (labels blended over RGB, boxes drawn) is
/// made by the caller with io::overlay_labels(io::labels_to_mat(labels, w, h)) and
/// io::draw_detections, which keeps colours at the edges of the system.
struct ImageFusionResult {
  Stamp stamp = 0;
  int width = 0, height = 0;  ///< the probability input's resolution
  /// Fused probabilities (float, rows sum to 1); empty when output_probabilities is off.
  ProbabilityImage probabilities;
  /// Arg-max label per pixel, row-major, width × height.
  std::vector<Label> labels;
  ImageFusionCounters counters;
  bool warp_applied = false;     ///< the depth warp was used for the history
  bool thermal_applied = false;  ///< thermal boxes were transferred through depth
  TemporalReset reset = TemporalReset::kNone;
  /// New warnings of this frame (each distinct warning is reported once until reset()).
  std::vector<std::string> warnings;
  /// True when the temporal state was dropped before this frame.
  [[nodiscard]] bool temporal_reset() const { return reset != TemporalReset::kNone; }
};

/// Human-readable name of a reset reason ("time jump", ...).
[[nodiscard]] const char* to_string(TemporalReset reset);

/// Fuses each RGB frame's segmentation with the previous fused frame (eq. 4) and with RGB and
/// thermal detections (eq. 5). Keeps its buffers between frames (no allocation in steady state).
class ImageFusion {
 public:
  /// Throws InputError for an α vector of the wrong size or values outside [0, 1], a bad depth
  /// range or a thread count < 1.
  explicit ImageFusion(ImageFusionConfig config, std::size_t num_classes);
  ~ImageFusion();
  ImageFusion(ImageFusion&&) noexcept;
  ImageFusion& operator=(ImageFusion&&) noexcept;

  /// Fuses one frame. Throws InputError for missing calibration, mismatching sizes or class
  /// counts, bad depth types and detection labels / scores out of range.
  [[nodiscard]] ImageFusionResult fuse(const ImageFusionInput& input);
  /// As fuse(), reusing the buffers of `result` (the allocation-free form for a pipeline loop).
  void fuse(const ImageFusionInput& input, ImageFusionResult* result);
  /// Drops the temporal state (and re-arms the once-only warnings).
  void reset();

  /// The last fused image decoded from the temporal state (its compact precision), or empty.
  [[nodiscard]] ProbabilityImage fused_probabilities() const;
  [[nodiscard]] const ImageFusionConfig& config() const;
  [[nodiscard]] std::size_t num_classes() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace semfuse::fusion
