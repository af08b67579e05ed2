#pragma once
/// KITTI readers: the object-detection layout (velodyne/*.bin, image_2/*.png, calib/*.txt,
/// label_2/*.txt) and odometry / raw sequences (velodyne/, image_2/, calib.txt, times.txt, poses).
/// KITTI frames: velodyne = LiDAR frame L (x forward, y left, z up); camera 2 = rectified left
/// colour camera (x right, y down, z forward).

#include <Eigen/Core>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "semfuse/core/camera.hpp"
#include "semfuse/core/point_cloud.hpp"
#include "semfuse/core/pose.hpp"
#include "semfuse/core/trajectory.hpp"

namespace semfuse::io {

/// The calibration of one KITTI frame or sequence.
struct KittiCalib {
  Eigen::Matrix<double, 3, 4> P2 = Eigen::Matrix<double, 3, 4>::Zero();  ///< rectified cam 2
  Eigen::Matrix3d R0_rect = Eigen::Matrix3d::Identity();
  Pose T_C0_L;  ///< Tr_velo_to_cam (velodyne → unrectified camera 0)

  /// Pinhole model of camera 2 (no distortion: KITTI images are rectified) for an image size.
  [[nodiscard]] PinholeCamera camera2(int width, int height) const;
  /// T_C2_L: velodyne → rectified camera 2 coordinates (R0_rect and P2's baseline included), so
  /// that camera2().project(T_C2_L * p_L) equals P2 · R0_rect · Tr_velo_to_cam · p_L.
  [[nodiscard]] Pose T_C2_L() const;
  /// T_R_L: velodyne → rectified reference camera (where label_2 boxes live).
  [[nodiscard]] Pose T_R_L() const;
};

/// Reads an object-layout calib file (P0..P3, R0_rect, Tr_velo_to_cam) or an odometry calib.txt
/// (P0..P3, Tr — then R0_rect is the identity). InputError names file, line and key.
[[nodiscard]] KittiCalib read_kitti_calib(const std::filesystem::path& path);

/// Reads a KITTI velodyne .bin (float32 x, y, z, reflectance per point). Non-finite points are
/// kept (callers count them); a size not divisible by 16 bytes is an InputError naming the file.
[[nodiscard]] PointCloud read_kitti_velodyne(const std::filesystem::path& path);

/// One object of a label_2 file.
struct KittiObject {
  std::string type;  ///< Car, Van, Truck, Pedestrian, Person_sitting, Cyclist, Tram, Misc, DontCare
  double truncated = 0;
  int occluded = 0;
  double alpha = 0;
  double x0 = 0, y0 = 0, x1 = 0, y1 = 0;                 ///< 2D box in image 2 (pixels)
  double h = 0, w = 0, l = 0;                            ///< 3D size (m)
  Eigen::Vector3d location_R = Eigen::Vector3d::Zero();  ///< bottom centre, rectified camera
  double rotation_y = 0;                                 ///< yaw around the camera's y axis

  /// True when p_R (rectified camera frame) lies inside the 3D box grown by `margin_m`.
  [[nodiscard]] bool contains(const Eigen::Vector3d& p_R, double margin_m = 0.0) const;
};

/// Reads a label_2 file; InputError names file and line of a malformed entry.
[[nodiscard]] std::vector<KittiObject> read_kitti_labels(const std::filesystem::path& path);

/// One frame of the object layout.
struct KittiObjectFrame {
  std::string id;  ///< e.g. "000042"
  std::filesystem::path velodyne, image, calib;
  std::optional<std::filesystem::path> label;  ///< label_2 file if present
};

/// Lists the frames of a KITTI object folder (the folder holding velodyne/ and calib/, or its
/// parent with training/). Frames are the velodyne/*.bin files in name order; InputError when
/// the image or calib of a frame is missing (naming the file) or the folder has no frames.
[[nodiscard]] std::vector<KittiObjectFrame> list_kitti_object(const std::filesystem::path& dir);

/// One scan of an odometry / raw sequence.
struct KittiSequenceFrame {
  std::string id;
  Stamp stamp = 0;  ///< from times.txt (seconds → ns), else index × 100 ms
  std::filesystem::path velodyne;
  std::optional<std::filesystem::path> image;  ///< image_2 file if present
  std::optional<std::filesystem::path> label;  ///< SemanticKITTI labels/<id>.label if present
};

/// A KITTI odometry / SemanticKITTI sequence folder (velodyne/, calib.txt, optional times.txt,
/// image_2/, labels/, poses.txt or ../../poses/<seq>.txt).
struct KittiSequence {
  std::filesystem::path dir;
  KittiCalib calib;
  bool has_calib = false;
  std::vector<KittiSequenceFrame> frames;
  /// T_W_L(t) from the poses (camera-0 poses converted to the velodyne frame with Tr), or empty.
  Trajectory trajectory;
};

/// Reads times.txt (one time in seconds per line, strictly increasing); InputError names file
/// and line of a malformed, repeated or decreasing time.
[[nodiscard]] std::vector<double> read_kitti_times(const std::filesystem::path& path);
/// Reads a poses file (12 numbers, 3×4 row-major T_W_C0, per line; finite, with a rotation);
/// InputError names file and line.
[[nodiscard]] std::vector<Pose> read_kitti_poses(const std::filesystem::path& path);

/// Reads a sequence folder. InputError names any malformed file (times, poses, calib).
[[nodiscard]] KittiSequence read_kitti_sequence(const std::filesystem::path& dir);

/// Dataset layouts that can be detected from a folder.
enum class DatasetFormat { kSemfuseSequence, kKittiObject, kKittiOdometry, kSemanticKitti };

/// Name of a format ("semfuse", "kitti-object", "kitti-odometry", "semantic-kitti").
[[nodiscard]] std::string format_name(DatasetFormat f);
/// Parses a format name (InputError listing the names otherwise).
[[nodiscard]] DatasetFormat parse_format(const std::string& name);
/// Detects the layout of `dir`; InputError saying what was looked for when nothing matches.
[[nodiscard]] DatasetFormat detect_format(const std::filesystem::path& dir);

}  // namespace semfuse::io
