#pragma once
/// Scoring a LiDAR segmenter on SqueezeSeg's labelled KITTI range images (Wu et al., ICRA 2018):
/// NumPy .npy files of float32 (64, 512, 6) = front 90°, one row per laser, channels
/// [x, y, z, intensity, range, label] with label 0 background, 1 car, 2 pedestrian, 3 cyclist.
/// Every pixel with range > 0 is one point; the segmenter labels the cloud of those points (with
/// its own projection) and each point's label is compared with the pixel's.

#include <array>
#include <filesystem>
#include <string>
#include <vector>

#include "semfuse/core/point_cloud.hpp"
#include "semfuse/core/taxonomy.hpp"

namespace semfuse::perception {

/// One SqueezeSeg sample as a point cloud with per-point labels.
struct SqueezeSegSample {
  std::string name;
  int height = 0, width = 0;
  PointCloud points;       ///< the pixels with range > 0, row-major (LiDAR frame, intensity)
  std::vector<int> label;  ///< per point: 0 background, 1 car, 2 pedestrian, 3 cyclist
  std::vector<int> pixel;  ///< per point: row · width + column in the sample's image
};

/// Reads a SqueezeSeg .npy sample; InputError naming the file for any other layout.
[[nodiscard]] SqueezeSegSample read_squeezeseg_sample(const std::filesystem::path& path);

/// Intersection-over-union counts of one class.
struct IouCounts {
  std::size_t tp = 0, fp = 0, fn = 0;
  [[nodiscard]] double iou() const {
    const std::size_t d = tp + fp + fn;
    return d ? static_cast<double>(tp) / static_cast<double>(d) : 0.0;
  }
  IouCounts& operator+=(const IouCounts& o) {
    tp += o.tp;
    fp += o.fp;
    fn += o.fn;
    return *this;
  }
};

/// Scores of a labelling against SqueezeSeg's classes.
struct SqueezeSegScore {
  IouCounts car;         ///< label 1 vs taxonomy car
  IouCounts vehicle;     ///< label 1 vs taxonomy car or truck (SemanticKITTI truck / other-vehicle)
  IouCounts pedestrian;  ///< label 2 vs taxonomy person (cyclists excluded from both sides)
  std::size_t points = 0;
  SqueezeSegScore& operator+=(const SqueezeSegScore& o);
};

/// Compares per-point taxonomy labels with the sample's labels. Cyclist points (label 3) are left
/// out of the pedestrian counts (the taxonomy calls a bicyclist "person").
[[nodiscard]] SqueezeSegScore score_squeezeseg(const SqueezeSegSample& sample,
                                               const std::vector<Label>& labels,
                                               const Taxonomy& taxonomy);

}  // namespace semfuse::perception
