#pragma once
/// ROS 1 messages ↔ semfuse data (data::LidarScan, CameraFrame images, calibration, poses). The
/// only place where a ROS message type meets a semfuse type; the node and the bag writer use it.
/// Bad messages are InputErrors naming the topic and the field.

#include <geometry_msgs/Pose.h>
#include <geometry_msgs/Transform.h>
#include <sensor_msgs/CameraInfo.h>
#include <sensor_msgs/Image.h>
#include <sensor_msgs/PointCloud2.h>

#include <ros/time.h>
#include <opencv2/core.hpp>
#include <string>

#include "semfuse/core/pose.hpp"
#include "semfuse/core/semantic_cloud.hpp"
#include "semfuse/core/stamp.hpp"
#include "semfuse/core/taxonomy.hpp"
#include "semfuse/data/sensor_data.hpp"

namespace semfuse::ros1 {

/// semfuse stamps are int64 ns since the epoch, ROS stamps (sec, nsec): lossless both ways.
[[nodiscard]] ros::Time to_ros_time(Stamp t);
[[nodiscard]] Stamp from_ros_time(const ros::Time& t);

/// How a LiDAR PointCloud2 is read.
struct CloudReadOptions {
  std::string topic;             ///< for messages
  double intensity_scale = 1.0;  ///< intensity × scale = remission in [0, 1]
  /// Per-point time is required (motion compensation on): a cloud without `t` / `time` is an
  /// InputError instead of a scan whose points all share the header stamp.
  bool require_time = true;
};

/// A LiDAR scan from a PointCloud2 in the Ouster (x y z intensity t:uint32 ns ring) or Velodyne
/// (x y z intensity ring time:float32 s) layout; also reads `reflectivity` when there is no
/// `intensity`, `column`, and `label` (ground truth, e.g. SemanticKITTI). Organised clouds give
/// ring = row and column = column when they have no such fields; points without a return (NaN or
/// all-zero) are dropped. Point times are kept relative to the header stamp.
[[nodiscard]] data::LidarScan scan_from_msg(const sensor_msgs::PointCloud2& msg,
                                            const CloudReadOptions& options);

/// The PointCloud2 a real sensor driver would publish for `scan` (Ouster layout: x y z
/// intensity t ring, plus column, plus label when the scan has ground truth).
[[nodiscard]] sensor_msgs::PointCloud2 scan_to_msg(const data::LidarScan& scan,
                                                   const std::string& frame_id);

/// The semantic cloud: x y z label rgb (PCL's packed float) confidence, and prob_<class> for
/// every class when `probabilities` is set.
[[nodiscard]] sensor_msgs::PointCloud2 semantic_cloud_to_msg(const SemanticCloud& cloud,
                                                             const Taxonomy& taxonomy,
                                                             bool probabilities);

/// An image as OpenCV sees it, converted to `encoding` (cv_bridge names: bgr8, mono8, mono16).
/// Depth in 32FC1 metres is converted to 16-bit millimetres when mono16 is asked for.
[[nodiscard]] cv::Mat image_from_msg(const sensor_msgs::Image& msg, const std::string& encoding,
                                     const std::string& topic);
/// A cv::Mat (CV_8UC3 BGR, CV_8UC1, CV_16UC1) as an Image with the matching encoding.
[[nodiscard]] sensor_msgs::Image image_to_msg(const cv::Mat& image, const std::string& frame_id,
                                              Stamp stamp);

/// The CameraInfo of a calibrated camera (plumb_bob model).
[[nodiscard]] sensor_msgs::CameraInfo camera_info_msg(const data::CameraCalibration& camera,
                                                      const std::string& frame_id, Stamp stamp);
/// Empty when `info` agrees with `camera` (size, fx fy cx cy within 1e-3 px); otherwise what
/// differs, for a warning.
[[nodiscard]] std::string camera_info_mismatch(const sensor_msgs::CameraInfo& info,
                                               const data::CameraCalibration& camera);

[[nodiscard]] geometry_msgs::Transform to_transform(const Pose& pose);
[[nodiscard]] Pose from_transform(const geometry_msgs::Transform& transform);
/// The same pose as a geometry_msgs/Pose (nav_msgs/Odometry); a zero quaternion is an InputError.
[[nodiscard]] geometry_msgs::Pose to_pose_msg(const Pose& pose);
[[nodiscard]] Pose from_pose_msg(const geometry_msgs::Pose& pose);

}  // namespace semfuse::ros1
