#pragma once
/// 2D object detection (RGB or 8-bit thermal) with YOLO (Darknet, Yolo-FastestV2), NanoDet and
/// SSD-style heads: preprocessing, network, decoding and class-aware NMS in C++, native classes
/// mapped into the taxonomy.

#include <memory>
#include <opencv2/core.hpp>
#include <vector>

#include "semfuse/core/detection.hpp"
#include "semfuse/perception/inference_backend.hpp"
#include "semfuse/perception/model_config.hpp"

namespace semfuse::perception {

/// A candidate box before NMS (network-input pixels are already mapped to image pixels).
struct RawDetection {
  Box2f box;
  int native_class = 0;
  float score = 0.f;
};

/// Runs one detection network. Not thread-safe (one instance per thread).
class Detector {
 public:
  /// Loads and checks the model (InputError on missing files or mismatched outputs).
  explicit Detector(DetectorConfig config);

  /// Detections in pixels of `image` (BGR, BGRA or 1-channel 8-bit), taxonomy labels, best first.
  [[nodiscard]] std::vector<Detection> detect(const cv::Mat& image);

  [[nodiscard]] const DetectorConfig& config() const { return config_; }
  /// Fixes the network input size (fully convolutional heads only: Darknet YOLO; turns off
  /// adapt_input_to_aspect); the next detect() uses it. Throws InputError for sizes that are not
  /// positive multiples of 32.
  void set_input_size(int width, int height);

 private:
  void check_outputs(const std::vector<cv::Mat>& outputs) const;
  /// Network input size for an image (adapt_input_to_aspect), else the configured one.
  [[nodiscard]] cv::Size input_size_for(int image_width, int image_height) const;
  void detect_region(const cv::Mat& bgr, const cv::Rect& region, std::vector<RawDetection>* raw);

  DetectorConfig config_;
  ImageInputSpec run_input_;  ///< input spec of the current call (size may adapt per image)
  std::unique_ptr<InferenceBackend> backend_;
  cv::Mat blob_;
};

/// Decodes raw network outputs of `config.head` for a network input `input` (its size may differ
/// from config.input) into candidate boxes in image pixels (via `geometry`), before NMS.
/// Candidates of native classes the mapping drops are not produced. Exposed for tests.
[[nodiscard]] std::vector<RawDetection> decode_detections(const std::vector<cv::Mat>& outputs,
                                                          const DetectorConfig& config,
                                                          const ImageInputSpec& input,
                                                          const BlobGeometry& geometry);

/// Horizontal (or vertical) tiles of `tile_aspect` (w / h) covering an image with the given
/// overlap; a single full-image rectangle when the aspect ratios are close. Exposed for tests.
[[nodiscard]] std::vector<cv::Rect> detection_tiles(int image_width, int image_height,
                                                    double tile_aspect, const DetectorConfig& c);

/// Class-aware NMS over taxonomy labels (cv::dnn::NMSBoxes per label), best score first; keeps at
/// most `max_detections`. Exposed for tests.
[[nodiscard]] std::vector<Detection> nms_by_label(const std::vector<RawDetection>& raw,
                                                  const DetectorConfig& config);

}  // namespace semfuse::perception
