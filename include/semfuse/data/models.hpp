#pragma once
/// The perception models as the runtime sees them: one object per model, called on one message.
/// Implementations wrap the real networks (perception::make_network_models) or the simulator's
/// error models (sim::make_simulated_models); the runtime does not know which.

#include <memory>
#include <string>
#include <vector>

#include "semfuse/core/detection.hpp"
#include "semfuse/core/probabilities.hpp"
#include "semfuse/data/sensor_data.hpp"

namespace semfuse::data {

/// LiDAR segmentation: per-point class probabilities of a scan (N×C, taxonomy order).
class LidarSegmentationModel {
 public:
  virtual ~LidarSegmentationModel() = default;
  [[nodiscard]] virtual ClassProbabilities segment(const LidarScan& scan,
                                                   const RigCalibration& calibration) = 0;
  [[nodiscard]] virtual std::string name() const = 0;
};

/// RGB segmentation: a probability image (camera resolution or a declared lower one).
class ImageSegmentationModel {
 public:
  virtual ~ImageSegmentationModel() = default;
  [[nodiscard]] virtual ProbabilityImage segment(const CameraFrame& image,
                                                 const CameraCalibration& camera) = 0;
  [[nodiscard]] virtual std::string name() const = 0;
};

/// Object detection on RGB or thermal images: boxes in the camera's pixels.
class DetectionModel {
 public:
  virtual ~DetectionModel() = default;
  [[nodiscard]] virtual std::vector<Detection> detect(const CameraFrame& image,
                                                      const CameraCalibration& camera) = 0;
  [[nodiscard]] virtual std::string name() const = 0;
};

/// The models of one pipeline (null = that module is off or has no model).
struct PerceptionModels {
  std::unique_ptr<LidarSegmentationModel> lidar;
  std::unique_ptr<ImageSegmentationModel> image;
  std::unique_ptr<DetectionModel> rgb_detector;
  std::unique_ptr<DetectionModel> thermal_detector;
  /// Evaluation only: a variant of the LiDAR model to compare against (the simulated net without
  /// the paper's adapted normalisation); scored as cloud.lidar_only_unadapted*, never fused.
  std::unique_ptr<LidarSegmentationModel> lidar_reference;
  /// "SIMULATED ... (from ground truth)" or the model names.
  std::string description;
};

}  // namespace semfuse::data
