#pragma once
/// The one inference back-end: OpenCV DNN on the CPU, loading ONNX, Darknet and Torch7 models.
///
/// Threads: OpenCV's thread pool is process-wide (cv::setNumThreads). The back-end never changes
/// it; front-ends set it once at start-up (`semfuse --threads`, benchmarks use 1). Stages that run
/// on their own threads each run their network on the calling thread when it is 1.

#include <opencv2/core.hpp>
#include <opencv2/dnn.hpp>
#include <string>
#include <utility>
#include <vector>

#include "semfuse/perception/model_config.hpp"

namespace semfuse::perception {

/// A loaded network. Not thread-safe: one instance per thread of inference.
class InferenceBackend {
 public:
  /// Loads the network; throws InputError naming the manifest, the file and what went wrong.
  explicit InferenceBackend(const ModelFiles& files);

  /// Runs one forward pass on an NCHW float blob; returns the outputs in output_names() order.
  /// The returned Mats stay valid until the next call.
  const std::vector<cv::Mat>& forward(const cv::Mat& blob);
  /// Same for a network with several named inputs.
  const std::vector<cv::Mat>& forward(
      const std::vector<std::pair<std::string, const cv::Mat*>>& inputs);

  /// Names of the unconnected output layers, in the order forward() returns them.
  [[nodiscard]] const std::vector<std::string>& output_names() const { return output_names_; }
  [[nodiscard]] const ModelFiles& files() const { return files_; }
  /// "model 'name' (manifest)" for messages.
  [[nodiscard]] std::string describe() const;

 private:
  ModelFiles files_;
  cv::dnn::Net net_;
  std::vector<std::string> output_names_;
  std::vector<cv::Mat> outputs_;
};

/// Shape of a blob as "1x3x320x320".
[[nodiscard]] std::string shape_string(const cv::Mat& m);

/// Image → NCHW float blob per `spec` (resize, channel order, scale, mean, std). A 1-channel image
/// is replicated to 3 channels; 4 channels drop alpha. Returns the scale factors used so that
/// network-input pixels map back to image pixels.
struct BlobGeometry {
  double scale_x = 1.0;  ///< image px per network px (x)
  double scale_y = 1.0;
  int image_width = 0, image_height = 0;
};
[[nodiscard]] BlobGeometry make_image_blob(const cv::Mat& image, const ImageInputSpec& spec,
                                           cv::Mat* blob);

/// Converts any 8-bit image (gray, BGR, BGRA) to 3-channel BGR; throws InputError otherwise.
[[nodiscard]] cv::Mat to_bgr8(const cv::Mat& image, const std::string& what);

}  // namespace semfuse::perception
