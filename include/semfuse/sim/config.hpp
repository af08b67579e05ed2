#pragma once
/// Configuration of the simulator: scene, UAV flight, sensors. Plain structs with defaults that
/// reproduce the paper's platform (Ouster OS0-128, two stacked RealSense D455, FLIR ADK).
/// io/sim_config.hpp reads them from YAML (configs/sim/default.yaml documents every field).

#include <cstdint>
#include <string>
#include <vector>

#include "semfuse/core/camera.hpp"
#include "semfuse/core/detection.hpp"
#include "semfuse/core/lidar_model.hpp"
#include "semfuse/core/stamp.hpp"

namespace semfuse::sim {

/// The procedural town: a grid of blocks separated by streets.
struct SceneConfig {
  int blocks_x = 4;                    ///< blocks along x
  int blocks_y = 3;                    ///< blocks along y
  double block_size_m = 34.0;          ///< side of a block between the sidewalks' outer edges
  double road_width_m = 10.0;          ///< two driving lanes + a parking lane on each side
  double sidewalk_width_m = 3.0;       ///< on each side of a road
  double park_fraction = 0.25;         ///< share of blocks that are parks (grass, trees, paths)
  double building_height_min_m = 6.0;  ///< building heights are uniform in [min, max]
  double building_height_max_m = 24.0;
  double street_tree_spacing_m = 14.0;  ///< mean distance of trees along a sidewalk (0: none)
  double street_pole_spacing_m = 25.0;  ///< mean distance of street lights along a sidewalk
  int people_standing = 14;             ///< people standing on sidewalks and in parks
  int people_walking = 16;              ///< people walking along sidewalks
  int cars_parked = 22;                 ///< cars parked along the curbs
  int cars_driving = 6;                 ///< cars driving around blocks
  int trucks = 3;                       ///< trucks (some parked, some driving)
  int bicycles_parked = 6;              ///< bicycles parked on sidewalks
  int bicycles_riding = 4;              ///< cyclists (bicycle + rider) riding along sidewalks
  int traffic_signs = 14;               ///< signs on posts at street corners
  int small_objects = 30;               ///< bins, benches, boxes
  double daylight = 1.0;                ///< 1 = sunny day, 0 = night (scales RGB brightness)
  double sun_elevation_deg = 50.0;
  double sun_azimuth_deg = 135.0;       ///< from +x towards +y
  double ambient_temperature_c = 18.0;  ///< thermal: air temperature
  double sky_temperature_c = -25.0;     ///< thermal: apparent temperature of clear sky
};

/// The UAV flight: it follows the streets (so it never flies into buildings), with smooth speed,
/// altitude, yaw sway and the roll/pitch a multicopter needs for its accelerations.
struct UavTrajectoryConfig {
  double altitude_min_m = 4.0;  ///< above the road (trucks are 3.2 m tall)
  double altitude_max_m = 15.0;
  double speed_min_mps = 1.5;
  double speed_max_mps = 5.0;
  double lateral_max_m = 2.0;  ///< sway off the street centre line
  double yaw_sway_deg = 35.0;  ///< amplitude of yaw oscillation around the flight direction
  double lateral_accel_max_mps2 = 1.5;  ///< limits the speed in turns
  double pose_rate_hz = 200.0;          ///< rate of the ground-truth poses
  double vibration_deg = 0.15;          ///< small attitude jitter (frame vibration)
};

/// The rotating LiDAR and its error model.
struct LidarSimConfig {
  LidarModel model = LidarModel::ouster_os0_128();
  double mount_x_m = 0.0, mount_y_m = 0.0, mount_z_m = 0.12;  ///< T_B_L translation (no rotation)
  double range_noise_sigma_m = 0.015;   ///< Gaussian range noise (OS0 spec ±1.5–5 cm)
  double dropout_probability = 0.01;    ///< random missing returns
  double grazing_dropout_cos = 0.08;    ///< returns with |cos(incidence)| below this are dropped
  double intensity_noise_sigma = 0.02;  ///< additive noise on remission in [0, 1]
  /// Moving objects are updated this many times per sweep (the platform pose is exact per
  /// column). 16 → 6 ms steps: a walker moves < 1 cm between updates.
  int dynamic_updates_per_sweep = 16;
  double time_offset_s = 0.0;  ///< first sweep starts this long after the sequence start
};

/// One camera of the rig and its error model.
struct CameraSimConfig {
  std::string name = "rgb0";
  SensorKind kind = SensorKind::kRgb;  ///< kRgb or kThermal
  bool depth = true;                   ///< render an aligned depth image (rgb cameras)
  int width = 848, height = 480;
  double horizontal_fov_deg = 90.0;  ///< square pixels: 848×480 at 90° gives 59° vertical
  Distortion distortion{-0.05, 0.03, 0.0, 0.0, 0.0};
  double mount_x_m = 0.10, mount_y_m = 0.0, mount_z_m = 0.0;
  double mount_yaw_deg = 0.0;     ///< left positive
  double mount_pitch_deg = 15.0;  ///< down positive
  double rate_hz = 15.0;
  double time_offset_s = 0.003;    ///< first frame after the sequence start
  double stamp_jitter_s = 0.0005;  ///< uniform ± jitter of frame stamps around the nominal rate
  // rgb
  double rgb_noise_sigma = 2.5;  ///< 8-bit units, Gaussian
  // depth (RealSense-like: σ_z = depth_noise_coeff · z²)
  double depth_noise_coeff = 0.0025;
  double depth_max_m = 20.0;
  double depth_hole_probability = 0.01;  ///< random invalid pixels
  double depth_edge_threshold = 0.06;    ///< relative depth jump marking an edge hole
  // thermal
  double thermal_noise_sigma_k = 0.06;  ///< NETD-like Gaussian noise in Kelvin
  double agc_low_percentile = 0.5;      ///< automatic gain control: percentiles mapped to 0/255
  double agc_high_percentile = 99.5;
  double agc_equalization = 0.5;  ///< share of plateau histogram equalisation (FLIR-like)
};

/// The default rig: rgb0 (forward, 15° down), rgb1 (stacked below, 70° down), thermal
/// (640×512, 50° horizontal, 25° down, 8.7 Hz).
/// (Header-only plain data, so config front-ends can use it without linking the simulator.)
[[nodiscard]] inline std::vector<CameraSimConfig> default_cameras() {
  CameraSimConfig rgb0;  // upper D455: forward, 15° down
  rgb0.name = "rgb0";
  rgb0.mount_x_m = 0.12;
  rgb0.mount_z_m = -0.05;
  rgb0.mount_pitch_deg = 15.0;
  rgb0.time_offset_s = 0.003;
  CameraSimConfig rgb1 = rgb0;  // lower D455, stacked below and tilted down to extend the FoV
  rgb1.name = "rgb1";
  rgb1.mount_z_m = -0.10;
  rgb1.mount_pitch_deg = 70.0;
  rgb1.time_offset_s = 0.0365;
  CameraSimConfig thermal;  // FLIR ADK: 640×512, 50° HFoV, 8.7 Hz
  thermal.name = "thermal";
  thermal.kind = SensorKind::kThermal;
  thermal.depth = false;
  thermal.width = 640;
  thermal.height = 512;
  thermal.horizontal_fov_deg = 50.0;
  thermal.distortion = {-0.12, 0.06, 0.0, 0.0, 0.0};
  thermal.mount_x_m = 0.14;
  thermal.mount_y_m = 0.04;
  thermal.mount_z_m = -0.02;
  thermal.mount_pitch_deg = 25.0;
  thermal.rate_hz = 8.7;
  thermal.time_offset_s = 0.021;
  return {rgb0, rgb1, thermal};
}

/// Everything the simulator needs. `seed` drives the scene, the flight and all noise.
struct SimConfig {
  std::uint64_t seed = 7;
  double seconds = 20.0;                          ///< sequence duration
  Stamp start_stamp = 1'600'000'000'000'000'000;  ///< first stamp (ns; Sep 2020)
  SceneConfig scene;
  UavTrajectoryConfig trajectory;
  LidarSimConfig lidar;
  std::vector<CameraSimConfig> cameras = default_cameras();
  double gt_voxel_size_m = 0.25;  ///< ground-truth voxel map resolution
  std::vector<std::string> box_classes = {"person", "bicycle", "car", "truck"};  ///< GT 2D boxes
  int min_box_pixels = 25;  ///< smaller visible parts get no GT box
};

/// Throws InputError naming the field when a value is unusable (negative duration, no beams...).
void validate(const SimConfig& config);

}  // namespace semfuse::sim
