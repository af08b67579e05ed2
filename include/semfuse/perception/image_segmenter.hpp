#pragma once
/// Image semantic segmentation: (optional colour-statistics matching), resize / normalise, network,
/// softmax, mapping into the taxonomy, bilinear resize to the camera (or a declared lower)
/// resolution.

#include <memory>
#include <opencv2/core.hpp>

#include "semfuse/core/probabilities.hpp"
#include "semfuse/perception/bilinear_resize.hpp"
#include "semfuse/perception/inference_backend.hpp"
#include "semfuse/perception/model_config.hpp"

namespace semfuse::perception {

/// Runs one segmentation network. Not thread-safe (one instance per thread).
class ImageSegmenter {
 public:
  /// Loads and checks the model (InputError on missing files or a class-count mismatch).
  explicit ImageSegmenter(ImageSegmenterConfig config);

  /// Taxonomy probabilities for a BGR (or gray) image, at output_size() of that image.
  [[nodiscard]] ProbabilityImage segment(const cv::Mat& bgr);
  /// Same, into a caller-owned image (reuses its allocation).
  void segment(const cv::Mat& bgr, ProbabilityImage* out);

  /// Resolution of the output for an image of the given size.
  [[nodiscard]] cv::Size output_size(int image_width, int image_height) const;
  [[nodiscard]] const ImageSegmenterConfig& config() const { return config_; }

 private:
  ImageSegmenterConfig config_;
  std::unique_ptr<InferenceBackend> backend_;
  cv::Mat blob_, matched_, softmax_scratch_, mapped_;
  BilinearResizeScratch resize_scratch_;
};

/// Affine per-channel colour transfer: each channel of `bgr` gets the mean / std of `target`
/// (RGB order). Returns a new 8-bit BGR image.
[[nodiscard]] cv::Mat match_color_statistics(const cv::Mat& bgr, const ColorStatistics& target);

/// Per-channel mean / std (RGB order, 0..255) of an 8-bit BGR image.
[[nodiscard]] ColorStatistics color_statistics(const cv::Mat& bgr);

}  // namespace semfuse::perception
