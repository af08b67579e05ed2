#pragma once
/// Writes a data::Source (semfuse sequence, plain folder, KITTI, SemanticKITTI) as a rosbag with
/// the topics a real UAV records (topics.hpp): the LiDAR PointCloud2 (x y z intensity t ring
/// column [label]), Image + CameraInfo per camera, aligned depth, thermal (8-bit and raw), tf
/// odom→base_link and nav_msgs/Odometry on /odom at every trajectory pose and the static extrinsics
/// on /tf_static.

#include <cstddef>
#include <filesystem>
#include <string>

#include "semfuse/core/taxonomy.hpp"
#include "semfuse/data/source.hpp"

namespace semfuse::ros1 {

/// What to export.
struct BagExportOptions {
  std::filesystem::path out;  ///< the bag (written to OUT.tmp, renamed when complete)
  bool lz4 = true;            ///< LZ4 chunks (rosbag play reads them at full speed)
  /// Also write each camera's ground-truth label image (simulated data), which simulated
  /// perception in semfuse_node needs.
  bool label_images = true;
  /// Stop after this many seconds of data after the first message (0 = everything).
  double max_seconds = 0.0;
};

/// What was written.
struct BagExportSummary {
  std::size_t scans = 0, images = 0, poses = 0;
  std::size_t labelled_scans = 0;  ///< scans with a `label` field
  double seconds = 0.0;            ///< data span
};

/// Writes every message of `source`; an InputError names the file or message that failed, and
/// no partial bag is left behind.
[[nodiscard]] BagExportSummary export_bag(data::Source& source, const BagExportOptions& options);

}  // namespace semfuse::ros1
