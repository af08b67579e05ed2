#pragma once
/// SIMULATED perception: stand-ins for the paper's CNNs, computed from ground truth through
/// documented, configurable error models (docs/simulator.md, configs/sim/perception.yaml). They
/// let the fusion and mapping be evaluated without models or GPUs and reproduce the paper's
/// observations: the LiDAR net is noisy, confuses people with vegetation / building, misses small
/// objects and mislabels the upper field of view unless its normalisation is adapted; the image
/// net gets large structures right and people / bicycles only partially; detectors find most
/// people and vehicles with scores falling with size, jittered boxes, misses and false
/// positives; the thermal detector finds people regardless of lighting.
///
/// Every output is a pure function of (config seed, input stamp, GT): deterministic per frame.
/// Errors are spatially correlated (blobs in the range image / image), as real CNN errors are.

#include <opencv2/core.hpp>

#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "semfuse/core/detection.hpp"
#include "semfuse/core/point_cloud.hpp"
#include "semfuse/core/probabilities.hpp"
#include "semfuse/core/taxonomy.hpp"
#include "semfuse/data/sensor_data.hpp"

namespace semfuse::sim {

/// Probability that a true class is predicted as `predicted`.
struct Confusion {
  std::string predicted;
  float probability = 0.f;
};

/// Error model of one true class: P(correct) = accuracy, P(class k) from `confusions`, the rest
/// spread evenly over all other classes.
struct ClassErrorModel {
  std::string true_class;
  float accuracy = 0.9f;
  std::vector<Confusion> confusions;
};

/// Simulated LiDAR segmentation network (SalsaNext-like behaviour on a 90° OS0 scan).
struct SimulatedLidarSegmenterConfig {
  std::uint64_t seed = 1;
  /// The paper's fix: z / intensity normalisation adapted to the sensor. Off → points above
  /// upper_fov_elevation_deg follow upper_fov_unadapted (top halves of buildings → vegetation).
  bool adapted_normalisation = true;
  float default_accuracy = 0.85f;  ///< classes without an entry in `classes`
  std::vector<ClassErrorModel> classes = {
      {"building", 0.90f, {{"vegetation", 0.05f}}},
      {"road", 0.93f, {{"sidewalk", 0.05f}}},
      {"sidewalk", 0.72f, {{"road", 0.15f}, {"terrain", 0.08f}}},
      {"terrain", 0.75f, {{"vegetation", 0.12f}, {"sidewalk", 0.08f}}},
      {"vegetation", 0.86f, {{"terrain", 0.05f}, {"building", 0.05f}}},
      {"person", 0.06f, {{"vegetation", 0.48f}, {"building", 0.38f}}},
      {"bicycle", 0.04f, {{"vegetation", 0.35f}, {"sidewalk", 0.3f}, {"building", 0.2f}}},
      {"car", 0.62f, {{"building", 0.15f}, {"vegetation", 0.1f}, {"truck", 0.08f}}},
      {"truck", 0.3f, {{"car", 0.3f}, {"building", 0.3f}}},
      {"barrier", 0.2f, {{"vegetation", 0.4f}, {"building", 0.3f}}},
      {"pole", 0.15f, {{"vegetation", 0.45f}, {"building", 0.3f}}},
      {"traffic-sign", 0.05f, {{"pole", 0.3f}, {"vegetation", 0.45f}}},
      {"object", 0.08f, {{"vegetation", 0.35f}, {"terrain", 0.3f}, {"building", 0.2f}}},
  };
  /// SemanticKITTI's HDL-64 sees up to ≈ +3°; above that the unadapted net is out of its domain.
  float upper_fov_elevation_deg = 3.0f;
  std::vector<ClassErrorModel> upper_fov_unadapted = {
      {"building", 0.3f, {{"vegetation", 0.65f}}},
      {"vegetation", 0.8f, {{"building", 0.1f}}},
  };
  /// With adapted normalisation the upper field of view is only slightly worse.
  float upper_fov_accuracy_factor_adapted = 0.95f;
  int blob_rings = 4;  ///< error correlation cell in the range image (rings × columns)
  int blob_columns = 16;
  float blob_weight = 0.7f;      ///< share of decisions taken per cell instead of per point
  float confidence_min = 0.45f;  ///< probability of the predicted class, uniform in [min, max]
  float confidence_max = 0.9f;
};

/// LiDAR point probabilities from GT labels (simulation).
class SimulatedLidarSegmenter {
 public:
  /// Resolves class names in the taxonomy (InputError naming unknown ones).
  SimulatedLidarSegmenter(SimulatedLidarSegmenterConfig config, const Taxonomy& taxonomy);
  /// N × C probabilities for the points of `cloud_L` (LiDAR frame; ring/column used for the error
  /// cells when present) with their GT labels. Deterministic in (seed, cloud.stamp).
  [[nodiscard]] ClassProbabilities segment(const PointCloud& cloud_L,
                                           std::span<const Label> gt_labels) const;
  [[nodiscard]] const SimulatedLidarSegmenterConfig& config() const { return config_; }

 private:
  SimulatedLidarSegmenterConfig config_;
  std::size_t classes_;
  std::vector<float> cdf_;        // C × C cumulative confusion rows (lower FoV)
  std::vector<float> cdf_upper_;  // C × C (upper FoV)
};

/// Simulated image segmentation network (e.g. the paper's DeepLab / MobileNet on the EdgeTPU).
struct SimulatedImageSegmenterConfig {
  std::uint64_t seed = 2;
  int output_width = 0;  ///< network output resolution (0 = input size)
  int output_height = 0;
  float default_accuracy = 0.93f;
  std::vector<ClassErrorModel> classes = {
      {"sidewalk", 0.85f, {{"road", 0.08f}, {"terrain", 0.04f}}},
      {"terrain", 0.85f, {{"vegetation", 0.08f}, {"sidewalk", 0.04f}}},
      {"person",
       0.45f,
       {{"sidewalk", 0.2f}, {"road", 0.15f}, {"building", 0.1f}, {"vegetation", 0.08f}}},
      {"bicycle", 0.3f, {{"sidewalk", 0.3f}, {"road", 0.2f}, {"person", 0.1f}}},
      {"truck", 0.7f, {{"car", 0.2f}, {"building", 0.05f}}},
      {"barrier", 0.65f, {{"vegetation", 0.15f}, {"terrain", 0.1f}}},
      {"pole", 0.55f, {{"building", 0.2f}, {"vegetation", 0.15f}}},
      {"traffic-sign", 0.55f, {{"pole", 0.2f}, {"building", 0.15f}}},
      {"object", 0.45f, {{"sidewalk", 0.25f}, {"terrain", 0.15f}}},
  };
  int blob_px = 12;                 ///< error correlation cell (output pixels)
  float blob_weight = 0.85f;        ///< share of decisions taken per cell
  float boundary_jitter_px = 1.5f;  ///< GT is sampled up to this far off: ragged boundaries
  float confidence_min = 0.5f;
  float confidence_max = 0.95f;
};

/// Per-pixel probabilities from a GT label image (simulation).
class SimulatedImageSegmenter {
 public:
  SimulatedImageSegmenter(SimulatedImageSegmenterConfig config, const Taxonomy& taxonomy);
  /// H×W×C probabilities (at the configured output size) for a CV_8UC1 GT label image.
  /// Deterministic in (seed, stamp).
  [[nodiscard]] ProbabilityImage segment(const cv::Mat& gt_labels, Stamp stamp) const;
  [[nodiscard]] const SimulatedImageSegmenterConfig& config() const { return config_; }

 private:
  SimulatedImageSegmenterConfig config_;
  std::size_t classes_;
  std::vector<float> cdf_;
};

/// Detection behaviour for one class.
struct DetectorClassModel {
  std::string class_name;
  float detection_probability = 0.9f;  ///< for a large, fully visible object in good light
  float score_max = 0.9f;              ///< score of a large object
};

/// Simulated object detector (MobileDet-like on rgb or thermal images).
struct SimulatedDetectorConfig {
  std::uint64_t seed = 3;
  std::vector<DetectorClassModel> classes = {{"person", 0.92f, 0.9f},
                                             {"bicycle", 0.75f, 0.8f},
                                             {"car", 0.95f, 0.92f},
                                             {"truck", 0.9f, 0.88f}};
  /// sqrt(box area) in px at which detection probability and score drop to half their maximum
  /// (score and recall fall with size).
  float size_half_px = 28.f;
  float min_size_px = 6.f;                 ///< smaller objects are never found
  float min_visible_fraction = 0.15f;      ///< GT boxes with less of their area visible are missed
  float box_jitter = 0.06f;                ///< σ of each edge, as a fraction of the box size
  float false_positives_per_image = 0.3f;  ///< mean of a Poisson count
  float false_positive_score_max = 0.55f;
  float min_score = 0.3f;  ///< detections below are not reported
  float lighting = 1.0f;   ///< scene illumination: 1 = day, 0 = night
  /// How much recall needs light: 1 for rgb, 0 for thermal (warm bodies regardless of light).
  float lighting_sensitivity = 1.0f;
};

/// The default thermal detector: people strongly, vehicles less, independent of lighting.
[[nodiscard]] inline SimulatedDetectorConfig default_thermal_detector_config() {
  SimulatedDetectorConfig c;
  c.seed = 4;
  c.classes = {{"person", 0.95f, 0.92f},
               {"bicycle", 0.4f, 0.6f},
               {"car", 0.75f, 0.8f},
               {"truck", 0.65f, 0.75f}};
  c.size_half_px = 20.f;
  c.lighting_sensitivity = 0.f;
  c.false_positives_per_image = 0.15f;
  return c;
}

/// All simulated perception models of a run (configs/sim/perception.yaml).
struct SimPerceptionConfig {
  SimulatedLidarSegmenterConfig lidar_segmenter;
  SimulatedImageSegmenterConfig image_segmenter;
  SimulatedDetectorConfig rgb_detector;
  SimulatedDetectorConfig thermal_detector = default_thermal_detector_config();
};

/// Detections from GT boxes (simulation).
class SimulatedDetector {
 public:
  SimulatedDetector(SimulatedDetectorConfig config, const Taxonomy& taxonomy);
  /// Detections for one image's GT boxes. Deterministic in (seed, stamp, camera).
  [[nodiscard]] DetectionList detect(const std::vector<data::GtBox>& gt, int image_width,
                                     int image_height, Stamp stamp,
                                     const std::string& camera) const;
  [[nodiscard]] const SimulatedDetectorConfig& config() const { return config_; }

 private:
  SimulatedDetectorConfig config_;
  std::vector<int> class_of_label_;  // 256: index into config.classes or -1
  std::vector<Label> labels_;        // per config class
};

}  // namespace semfuse::sim
