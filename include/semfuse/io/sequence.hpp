#pragma once
/// The on-disk sequence format (docs/sequence-format.md): a folder with calibration YAML,
/// per-sensor timestamp lists, binary LiDAR scans with per-point time offsets and GT labels,
/// PNG images (8/16-bit), GT poses, GT boxes and a GT voxel map. Written by `semfuse sim`
/// (SequenceWriter), read lazily by SequenceReader (the pipeline, `semfuse run`, evaluation).
///
/// Reading: open() checks the layout, the metadata and the stamp lists; every load_*() reads one
/// frame's files and throws InputError naming the file when one is missing or damaged, so a
/// caller can skip just that frame.

#include <atomic>
#include <cstdint>
#include <filesystem>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <vector>

#include "semfuse/core/trajectory.hpp"
#include "semfuse/data/sensor_data.hpp"

namespace YAML {
class Node;
}

namespace semfuse::io {

/// Format name and version written into sequence.yaml.
inline constexpr const char* kSequenceFormat = "semfuse-sequence";
inline constexpr int kSequenceVersion = 1;

/// What sequence.yaml says about the sequence.
struct SequenceInfo {
  std::string name;        ///< e.g. "sim-seed7"
  std::string source;      ///< who made it, e.g. "semfuse sim (simulated)"
  std::uint64_t seed = 0;  ///< simulator seed (0 for recorded data)
  double duration_s = 0;
  std::string taxonomy;                  ///< taxonomy name the GT labels refer to
  std::vector<std::string> class_names;  ///< taxonomy classes in label order
};

/// Which images load_image() reads (skip what you do not need: PNG decoding is the cost).
struct ImageParts {
  bool image = true;        ///< rgb BGR8 / thermal 8-bit AGC
  bool depth = true;        ///< rgb cameras with depth: CV_16UC1 mm
  bool thermal_raw = true;  ///< thermal: CV_16UC1 centi-Kelvin
  bool gt_labels = true;    ///< CV_8UC1 taxonomy labels
};

/// Reads a sequence folder lazily. Thread-safe for concurrent const calls.
class SequenceReader {
 public:
  /// Opens and validates `dir` (sequence.yaml, calibration.yaml, stamp lists, GT poses); throws
  /// InputError naming the file and field of the first problem.
  explicit SequenceReader(const std::filesystem::path& dir);
  /// Same as the constructor.
  [[nodiscard]] static SequenceReader open(const std::filesystem::path& dir) {
    return SequenceReader(dir);
  }

  [[nodiscard]] const std::filesystem::path& dir() const { return dir_; }
  [[nodiscard]] const SequenceInfo& info() const { return info_; }
  [[nodiscard]] const data::RigCalibration& calibration() const { return calibration_; }
  /// Ground-truth T_W_B(t) (empty when the sequence has none).
  [[nodiscard]] const Trajectory& gt_trajectory() const { return gt_trajectory_; }

  [[nodiscard]] std::size_t num_scans() const { return scan_stamps_.size(); }
  [[nodiscard]] Stamp scan_stamp(std::size_t i) const { return scan_stamps_.at(i); }
  [[nodiscard]] const std::vector<Stamp>& scan_stamps() const { return scan_stamps_; }
  /// Scan i (points in the LiDAR frame, per-point time offsets, GT labels if stored).
  [[nodiscard]] data::LidarScan load_scan(std::size_t i) const;
  [[nodiscard]] std::filesystem::path scan_path(std::size_t i) const;

  [[nodiscard]] std::size_t num_cameras() const { return calibration_.cameras.size(); }
  [[nodiscard]] std::optional<std::size_t> camera_index(const std::string& name) const {
    return calibration_.find_camera(name);
  }
  [[nodiscard]] std::size_t num_images(std::size_t camera) const {
    return image_stamps_.at(camera).size();
  }
  [[nodiscard]] Stamp image_stamp(std::size_t camera, std::size_t i) const {
    return image_stamps_.at(camera).at(i);
  }
  [[nodiscard]] const std::vector<Stamp>& image_stamps(std::size_t camera) const {
    return image_stamps_.at(camera);
  }
  /// Frame i of a camera with the requested parts (GT boxes are always filled when present).
  [[nodiscard]] data::CameraFrame load_image(std::size_t camera, std::size_t i,
                                             const ImageParts& parts = {}) const;
  /// GT boxes of frame i (empty when none).
  [[nodiscard]] const std::vector<data::GtBox>& gt_boxes(std::size_t camera, std::size_t i) const;
  /// Path of one image part: part is "image", "depth", "raw" or "labels".
  [[nodiscard]] std::filesystem::path image_path(std::size_t camera, std::size_t i,
                                                 const std::string& part) const;

  /// Rows of boxes_gt.csv files skipped so far (each logged with file and line).
  [[nodiscard]] std::size_t skipped_box_rows() const {
    std::lock_guard<std::mutex> lock(boxes_mutex_);
    return skipped_box_rows_;
  }

  [[nodiscard]] bool has_gt_voxel_map() const;
  /// The GT voxel map (InputError when missing or damaged).
  [[nodiscard]] data::GtVoxelMap load_gt_voxel_map() const;

 private:
  void load_boxes(std::size_t camera) const;
  /// The camera stamp lists, checked against the frame counts of sequence.yaml.
  void read_image_stamps(const YAML::Node& sequence_yaml, const std::string& source);
  void warn_non_finite(const PointCloud& cloud, const std::filesystem::path& path) const;

  std::filesystem::path dir_;
  SequenceInfo info_;
  data::RigCalibration calibration_;
  Trajectory gt_trajectory_;
  std::vector<Stamp> scan_stamps_;
  std::vector<std::vector<Stamp>> image_stamps_;
  // GT boxes are read on first use (one CSV per camera).
  mutable std::mutex boxes_mutex_;
  mutable std::vector<std::unique_ptr<std::vector<std::vector<data::GtBox>>>> boxes_;
  mutable std::size_t skipped_box_rows_ = 0;
  mutable std::atomic<bool> warned_non_finite_{false};
};

/// Writes a sequence folder. write_scan / write_image are thread-safe (one file set per frame,
/// every file written atomically); finish() writes the GT boxes, the voxel map and, last,
/// sequence.yaml — a folder without it is incomplete and SequenceReader refuses it.
class SequenceWriter {
 public:
  /// Creates `dir` (Error naming it when that fails), removes an old sequence.yaml, and writes
  /// calibration.yaml, the stamp lists and poses_gt.csv (when `gt` is not empty).
  SequenceWriter(const std::filesystem::path& dir, SequenceInfo info,
                 const data::RigCalibration& calibration, const Trajectory& gt,
                 std::vector<Stamp> scan_stamps, std::vector<std::vector<Stamp>> image_stamps);

  void write_scan(const data::LidarScan& scan) const;
  /// Writes the parts of `image` that are filled and records its GT boxes.
  void write_image(std::size_t camera, const data::CameraFrame& image);
  /// Writes boxes_gt.csv per camera, gt/voxel_map.bin (when given) and sequence.yaml.
  void finish(const data::GtVoxelMap* gt_voxel_map);

  [[nodiscard]] const std::filesystem::path& dir() const { return dir_; }

 private:
  std::filesystem::path dir_;
  SequenceInfo info_;
  data::RigCalibration calibration_;
  std::vector<Stamp> scan_stamps_;
  std::vector<std::vector<Stamp>> image_stamps_;
  std::mutex boxes_mutex_;
  std::vector<std::vector<std::vector<data::GtBox>>> boxes_;  // [camera][frame]
  bool has_gt_ = false;
};

/// One scan file (format in docs/sequence-format.md), written atomically.
void write_scan_file(const std::filesystem::path& path, const data::LidarScan& scan);
/// Reads a scan file; InputError naming the file when missing, truncated or corrupt.
[[nodiscard]] data::LidarScan read_scan_file(const std::filesystem::path& path);
/// The GT voxel map file, written atomically.
void write_gt_voxel_map(const std::filesystem::path& path, const data::GtVoxelMap& map);
/// Reads a GT voxel map file; InputError naming the file when missing or corrupt.
[[nodiscard]] data::GtVoxelMap read_gt_voxel_map(const std::filesystem::path& path);
/// 64-bit checksum that ends scan and GT voxel map files (over every byte before it).
[[nodiscard]] std::uint64_t sequence_file_checksum(const char* data, std::size_t n);

/// A stamp list (lidar/stamps.csv, CAMERA/stamps.csv: index,stamp_ns with increasing stamps);
/// InputError naming the file and data row of the first bad row.
[[nodiscard]] std::vector<Stamp> read_stamps_csv(const std::filesystem::path& path);
/// poses_gt.csv (stamp_ns, tx, ty, tz, qx, qy, qz, qw; finite values, unit quaternions).
[[nodiscard]] Trajectory read_gt_poses_csv(const std::filesystem::path& path);

/// The GT boxes of one camera read from boxes_gt.csv.
struct GtBoxTable {
  std::vector<std::vector<data::GtBox>> frames;  ///< [frame] boxes
  std::vector<std::string> warnings;             ///< one per skipped row: "FILE:LINE: what"
};
/// Reads boxes_gt.csv for a camera with `num_frames` frames. A malformed row is skipped with a
/// warning naming file and line; the other rows are kept. InputError when the file is unreadable.
[[nodiscard]] GtBoxTable read_boxes_csv(const std::filesystem::path& path, std::size_t num_frames);

}  // namespace semfuse::io
