#pragma once
/// Naive reference of ImageFusion (paper eq. 4–5): one pixel at a time, double-precision
/// geometry through PinholeCamera / Pose, float state, detection_weight() per pixel and box.
/// The fast path in src/semfuse/fusion/image_fusion.cpp is checked against it.

#include <vector>

#include "semfuse/fusion/image_fusion.hpp"

namespace semfuse::fusion::testing {

/// Output of NaiveImageFusion::fuse().
struct NaiveImageFusionResult {
  ProbabilityImage probabilities;
  std::vector<Label> labels;
  ImageFusionCounters counters;
  TemporalReset reset = TemporalReset::kNone;
  bool warp_applied = false;
};

/// Same rules as ImageFusion (config.storage and config.threads are ignored: state is float).
class NaiveImageFusion {
 public:
  NaiveImageFusion(ImageFusionConfig config, std::size_t num_classes);
  [[nodiscard]] NaiveImageFusionResult fuse(const ImageFusionInput& input);

 private:
  ImageFusionConfig config_;
  std::size_t classes_;
  bool has_state_ = false;
  bool prev_has_depth_ = false;
  Stamp prev_stamp_ = 0;
  ProbabilityImage state_;
  std::vector<float> prev_depth_;
  PinholeCamera prev_camera_;
  Pose prev_T_B_C_;
};

}  // namespace semfuse::fusion::testing
