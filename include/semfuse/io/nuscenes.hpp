#pragma once
/// nuScenes v1.0 (the devkit's table layout): reads the JSON tables of one scene into key-frame
/// samples (LIDAR_TOP scan, the six cameras, ego poses, 3D annotations) and imports them into a
/// semfuse sequence folder (docs/sequence-format.md, docs/own-data.md).
///
/// Frames: G = nuScenes global, E = ego (x forward, y left, z up) = our base frame B,
/// N = nuScenes' LIDAR_TOP frame (x right, y forward, z up), L = our LiDAR frame (x forward,
/// y left, z up): p_N = R_z(+90°) p_L. Cameras are OpenCV frames in both. Quaternions in the
/// tables are (w, x, y, z); calibrated_sensor is T_E_S, ego_pose is T_G_E.

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <array>
#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "semfuse/core/point_cloud.hpp"
#include "semfuse/core/pose.hpp"
#include "semfuse/core/taxonomy.hpp"
#include "semfuse/core/trajectory.hpp"

namespace semfuse::io {

/// The six nuScenes cameras, clockwise from the front.
inline constexpr std::array<const char*, 6> kNuScenesCameras = {"CAM_FRONT",      "CAM_FRONT_RIGHT",
                                                                "CAM_BACK_RIGHT", "CAM_BACK",
                                                                "CAM_BACK_LEFT",  "CAM_FRONT_LEFT"};

/// One sample_data record of a key frame, with its calibration and ego pose.
struct NuScenesSensorFrame {
  std::string channel;                          ///< "LIDAR_TOP", "CAM_FRONT", ...
  std::filesystem::path file;                   ///< absolute path of the .pcd.bin / .jpg
  std::int64_t timestamp_us = 0;                ///< sample_data.timestamp (µs)
  Pose T_E_S;                                   ///< calibrated_sensor: sensor → ego
  Pose T_G_E;                                   ///< ego_pose of this record: ego → global
  Eigen::Matrix3d K = Eigen::Matrix3d::Zero();  ///< camera_intrinsic (cameras only)
  int width = 0, height = 0;                    ///< sample_data width / height (cameras only)
};

/// One sample_annotation: a 3D box in the global frame.
struct NuScenesBox {
  std::string category;                                       ///< e.g. "vehicle.car"
  Eigen::Vector3d center_G = Eigen::Vector3d::Zero();         ///< translation
  Eigen::Vector3d size_wlh = Eigen::Vector3d::Zero();         ///< width (y), length (x), height (z)
  Eigen::Quaterniond q_G_O = Eigen::Quaterniond::Identity();  ///< box → global

  /// True when p_G lies inside the box grown by `margin_m` on every side.
  [[nodiscard]] bool contains(const Eigen::Vector3d& p_G, double margin_m = 0.0) const;
};

/// One key frame: the LiDAR sweep, the cameras that fired during it, the annotations.
struct NuScenesSample {
  std::string token;
  std::int64_t timestamp_us = 0;
  NuScenesSensorFrame lidar;                 ///< LIDAR_TOP
  std::vector<NuScenesSensorFrame> cameras;  ///< in kNuScenesCameras order (those present)
  std::vector<NuScenesBox> boxes;            ///< empty without sample_annotation.json
};

/// One scene of a nuScenes root.
struct NuScenesScene {
  std::filesystem::path root;
  std::string version;                  ///< table folder, e.g. "v1.0-mini"
  std::string name;                     ///< e.g. "scene-0061"
  std::vector<std::string> all_scenes;  ///< every scene name of scene.json, in file order
  std::vector<NuScenesSample> samples;  ///< key frames in time order
  /// T_G_E of every sample_data of the scene (key frames and sweeps), by timestamp (µs → ns).
  std::vector<StampedPose> ego_poses;
  bool has_annotations = false;  ///< sample_annotation.json was present
};

/// True when `root` holds a nuScenes table folder (v1.0-*/sample_data.json).
[[nodiscard]] bool is_nuscenes_root(const std::filesystem::path& root);

/// Reads scene `scene` ("" = the first of scene.json) of a nuScenes root. InputError names the
/// table file, record and field of any problem, or lists the scenes for an unknown name.
[[nodiscard]] NuScenesScene read_nuscenes(const std::filesystem::path& root,
                                          const std::string& scene = {});

/// Reads a LIDAR_TOP .pcd.bin (float32 x y z intensity ring per point, the N frame) into our L
/// frame; InputError naming the file when the size is not a multiple of 20 bytes.
[[nodiscard]] PointCloud read_nuscenes_lidar(const std::filesystem::path& path);

/// T_N_L: our LiDAR frame L in nuScenes' LIDAR_TOP frame N (a +90° turn about z).
[[nodiscard]] Pose nuscenes_T_N_L();

/// What `semfuse import nuscenes` does.
struct NuScenesImportOptions {
  std::filesystem::path root;     ///< holds v1.0-*/, samples/, sweeps/
  std::string scene;              ///< "" = the first scene
  std::filesystem::path out;      ///< sequence folder to write
  std::filesystem::path mapping;  ///< nuScenes category → taxonomy mapping YAML
};

/// What an import wrote.
struct NuScenesImportSummary {
  std::string scene;               ///< the imported scene's name
  std::size_t scenes_in_root = 0;  ///< scenes of scene.json
  std::size_t scans = 0;           ///< LiDAR key frames written
  std::size_t images = 0;          ///< camera key frames written (all cameras)
  std::size_t cameras = 0;         ///< cameras in calibration.yaml
  std::size_t boxes = 0;           ///< annotations of the imported samples
  std::size_t unmapped_boxes = 0;  ///< of those, categories the mapping drops
};

/// Imports one scene into a semfuse sequence folder: key-frame LiDAR sweeps as scans (HDL-32E
/// geometry, ring and column from each point's direction, time offsets from its column), the
/// six cameras' key frames as PNG with their intrinsics and extrinsics, ego poses as poses_gt.csv.
[[nodiscard]] NuScenesImportSummary import_nuscenes(const NuScenesImportOptions& options,
                                                    const Taxonomy& taxonomy);

/// The nuScenes category of each annotation mapped to the taxonomy (nullopt = dropped).
[[nodiscard]] std::vector<std::optional<Label>> map_box_classes(
    const std::vector<NuScenesBox>& boxes, const LabelMapping& mapping);

}  // namespace semfuse::io
