#pragma once
/// The topic and frame names semfuse-export-bag writes and semfuse_node subscribes to by default,
/// in one place so that a bag from the one plays into the other without remapping. They follow
/// common drivers: RealSense (color/, aligned_depth_to_color/), Ouster / Velodyne (points).

#include <string>

namespace semfuse::ros1 {

inline const std::string kLidarTopic = "/lidar/points";
/// The trajectory as nav_msgs/Odometry (the same poses as tf odom→base_link).
inline const std::string kOdomTopic = "/odom";
inline const std::string kWorldFrame = "odom";
inline const std::string kBaseFrame = "base_link";
inline const std::string kLidarFrame = "lidar";

/// The optical frame of camera `name` (x right, y down, z forward).
[[nodiscard]] inline std::string camera_frame(const std::string& name) {
  return name + "_optical_frame";
}
/// The namespace of camera `name`'s topics (the node's `~<name>_ns` parameter overrides it).
[[nodiscard]] inline std::string camera_namespace(const std::string& name) { return "/" + name; }
/// RGB cameras: colour image (bgr8).
[[nodiscard]] inline std::string color_topic(const std::string& ns) {
  return ns + "/color/image_raw";
}
/// CameraInfo of an RGB or thermal camera.
[[nodiscard]] inline std::string camera_info_topic(const std::string& ns, bool thermal) {
  return thermal ? ns + "/camera_info" : ns + "/color/camera_info";
}
/// Depth aligned to the colour image (16UC1 mm, or 32FC1 m).
[[nodiscard]] inline std::string depth_topic(const std::string& ns) {
  return ns + "/aligned_depth_to_color/image_raw";
}
/// Thermal cameras: the 8-bit image after automatic gain control (mono8).
[[nodiscard]] inline std::string thermal_topic(const std::string& ns) { return ns + "/image"; }
/// Thermal cameras: raw centi-Kelvin (mono16, T[K] = raw / 100).
[[nodiscard]] inline std::string thermal_raw_topic(const std::string& ns) {
  return ns + "/image_raw16";
}
/// Simulated data only: the ground-truth label image (mono8 taxonomy indices) that simulated
/// perception needs; a real UAV records no such topic.
[[nodiscard]] inline std::string label_gt_topic(const std::string& ns) {
  return ns + "/semantic_gt";
}

}  // namespace semfuse::ros1
