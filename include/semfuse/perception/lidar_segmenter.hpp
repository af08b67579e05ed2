#pragma once
/// LiDAR semantic segmentation with a range-image network (SalsaNext / RangeNet++ contract):
/// spherical projection to H×W, 5 channels (range, x, y, z, intensity) normalised with the
/// manifest's mean / std, network, per-pixel softmax, back-projection to every point of the scan,
/// mapping into the taxonomy.

#include <memory>
#include <vector>

#include "semfuse/core/point_cloud.hpp"
#include "semfuse/core/probabilities.hpp"
#include "semfuse/perception/inference_backend.hpp"
#include "semfuse/perception/model_config.hpp"
#include "semfuse/perception/range_projection.hpp"

namespace semfuse::perception {

/// Runs one range-image segmentation network. Not thread-safe (one instance per thread).
class LidarSegmenter {
 public:
  /// Loads and checks the model: input 1×5×H×W (or 3D-MiniNet's two tensors, see
  /// mininet_input.hpp), output 1×C×H×W with C native classes.
  explicit LidarSegmenter(LidarSegmenterConfig config);

  /// Taxonomy probabilities for every point of `points_L` (rows in point order). Points outside
  /// the projection window or range limits get uniform probabilities over the taxonomy.
  [[nodiscard]] ClassProbabilities segment(const PointCloud& points_L);

  /// The range image of the last call (for visualisation and tests).
  [[nodiscard]] const RangeImage& last_range_image() const { return image_; }
  [[nodiscard]] const LidarSegmenterConfig& config() const { return config_; }

 private:
  LidarSegmenterConfig config_;
  RangeProjection projection_;
  std::unique_ptr<InferenceBackend> backend_;
  /// Builds the network input(s) of image_ for config_.input_encoding and runs the network.
  const cv::Mat& run_network();

  RangeImage image_;
  cv::Mat blob_, points_blob_;
  std::vector<float> pixel_probs_;  // H·W × C native (or taxonomy classes), interleaved
};

/// Builds the normalised 1×5×H×W network input of a range image (empty pixels are 0).
void make_range_blob(const RangeImage& image, const LidarSegmenterConfig& config, cv::Mat* blob);

/// Sends per-pixel native probabilities (H·W × C interleaved) back to every point (N × C):
/// kNearestPixel copies the point's own pixel; kKnnVote averages the k pixels of the
/// knn_window × knn_window neighbourhood whose range is closest to the point's own range (within
/// knn_cutoff_m), as RangeNet++'s post-processing does with label votes — a soft vote here, so the
/// result stays a probability vector. A point whose pixel went to a closer point thus takes the
/// probabilities of the neighbours at its own depth, not those of the occluder.
void back_project(const RangeImage& image, const std::vector<float>& pixel_probs,
                  std::size_t classes, const LidarSegmenterConfig& config,
                  ClassProbabilities* point_probs);

/// Per-pixel class probabilities (H·W × C interleaved) from the network's planar C × H·W scores:
/// a softmax over the classes unless the scores already are probabilities. Only filled pixels
/// (image.point_index ≥ 0) are computed — back_project reads no other — in planar vector loops.
/// With a mapping (it must map every native class: LabelMapping::apply then only adds rows up) the
/// rows are written in the taxonomy (H·W × mapping->taxonomy_size()); then the back-projection's
/// means need no mapping pass. A pixel with a non-finite score gets a uniform row. Rows are
/// normalised only by the softmax: with scores that already are probabilities, map afterwards.
void filled_pixel_probabilities(const RangeImage& image, const float* scores, std::size_t classes,
                                bool scores_are_probabilities, std::vector<float>* pixel_probs,
                                const LabelMapping* mapping = nullptr);

}  // namespace semfuse::perception
