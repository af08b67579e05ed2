#pragma once
/// A plain data folder a person writes by hand (docs/own-data.md): `rig.yaml` (cameras'
/// intrinsics, distortion, size and extrinsic; the LiDAR's beam table or preset and, for `.bin`
/// scans, the declared point layout), `lidar/` with one scan per sweep (`.bin`, `.pcd` or
/// `.ply`), one folder per camera with PNG / JPEG images named like the scans, and optional
/// poses (TUM or KITTI). Without poses the sensor is static and the map is built in its frame.

#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "semfuse/core/point_cloud.hpp"
#include "semfuse/core/trajectory.hpp"
#include "semfuse/data/sensor_data.hpp"

namespace semfuse::io {

/// Type of one field of a `.bin` point.
enum class FieldType { kFloat32, kFloat64, kUint8, kUint16, kUint32, kInt8, kInt16, kInt32 };

/// Declared layout of a `.bin` point: fields in order, each with its type. Known names are x, y,
/// z, intensity, ring and time; any other name (e.g. `_`) is skipped padding.
struct PointLayout {
  std::vector<std::string> fields;
  std::vector<FieldType> types;
  [[nodiscard]] std::size_t point_bytes() const;
  /// "[x:float32, y:float32, ...]" for messages.
  [[nodiscard]] std::string describe() const;
};

/// Everything rig.yaml says.
struct PlainRig {
  data::RigCalibration calibration;
  PointLayout layout;            ///< `.bin` scans (default x y z intensity, float32)
  double intensity_scale = 1.0;  ///< intensity × scale = remission in [0, 1]
  double time_to_ns = 1e9;       ///< time field × this = ns after the sweep start
  std::filesystem::path poses;   ///< poses file ("" = static sensor)
  std::string poses_format;      ///< "tum" or "kitti"
  std::filesystem::path times;   ///< lidar/times.txt when present (sweep starts, seconds)
};

/// Reads rig.yaml; InputError names the file, line and field of any problem.
[[nodiscard]] PlainRig load_plain_rig(const std::filesystem::path& rig_yaml);

/// Reads a `.bin` scan with a declared layout; a size that is not a whole number of points is an
/// InputError naming the file and the layout.
[[nodiscard]] PointCloud read_bin_scan(const std::filesystem::path& path, const PlainRig& rig);
/// Reads a PCD file (ASCII or binary; fields x y z [intensity] [ring] [time|t]).
[[nodiscard]] PointCloud read_pcd_scan(const std::filesystem::path& path, const PlainRig& rig);

/// TUM trajectory ("t tx ty tz qx qy qz qw" per line, t in seconds) as T_W_B.
[[nodiscard]] Trajectory read_tum_poses(const std::filesystem::path& path);
/// KITTI poses (12 numbers per line, 3×4 row-major T_W_B of scan i at `stamps[i]`).
[[nodiscard]] Trajectory read_kitti_poses(const std::filesystem::path& path,
                                          const std::vector<Stamp>& stamps);

}  // namespace semfuse::io
