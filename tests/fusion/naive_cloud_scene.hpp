#pragma once
/// Synthetic cloud-fusion workloads shared by the tests and bench_cloud_fusion: a rotating
/// LiDAR scan of a walled yard with objects, a yawing and moving platform, two RGB cameras with
/// probability images and a thermal camera with boxes only.

#include <cstdint>
#include <memory>
#include <vector>

#include "semfuse/fusion/cloud_fusion.hpp"

namespace semfuse::fusion::testing {

/// Size and motion of a synthetic workload.
struct CloudSceneOptions {
  int rings = 128;       ///< OS0-128 beams (uniform over 90°)
  int columns = 1024;    ///< columns per sweep
  double sweep_s = 0.1;  ///< time offsets cover one sweep
  std::size_t classes = 15;
  double yaw_rate_rad_s = 0.5;    ///< platform yaw rate
  double speed_m_s = 2.0;         ///< platform forward speed
  int probability_downscale = 1;  ///< probability images at camera size / this
  int boxes_per_camera = 10;
  bool distortion = true;       ///< plumb-bob lens on the RGB cameras
  bool compact_images = false;  ///< RGB cameras get 8-bit CompactProbabilityImages instead
  std::uint32_t seed = 1;
};

/// One workload; `cameras` point into `images` and `detections` (do not copy the scene).
struct CloudScene {
  PointCloud points_L;
  ClassProbabilities lidar;
  Trajectory T_W_B;
  Pose T_B_L;
  std::vector<ProbabilityImage> images;            ///< rgb0, rgb1
  std::vector<CompactProbabilityImage> compact;    ///< rgb0, rgb1 quantised (compact_images)
  std::vector<std::vector<Detection>> detections;  ///< rgb0, rgb1, thermal
  std::vector<CameraObservation> cameras;          ///< rgb0, rgb1, thermal
};

/// Camera pose in the base frame looking along base yaw / pitch (rad; pitch > 0 looks up).
[[nodiscard]] Pose camera_looking(double yaw, double pitch, const Eigen::Vector3d& t_B);

/// Builds the workload (deterministic for a seed).
[[nodiscard]] std::unique_ptr<CloudScene> make_cloud_scene(const CloudSceneOptions& options);

}  // namespace semfuse::fusion::testing
