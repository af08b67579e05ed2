#pragma once
/// The Source interface: a stream of timestamped sensor messages (LiDAR scans and camera frames)
/// with the rig calibration and the platform trajectory. Producers: the simulator
/// (sim::make_simulator_source), the dataset readers in io (sequence folder, KITTI object /
/// odometry, SemanticKITTI) and the memory replay. A source delivers messages in stamp order; a
/// damaged frame is reported, counted and skipped, never the end of the run.

#include <memory>
#include <optional>
#include <string>

#include "semfuse/core/trajectory.hpp"
#include "semfuse/data/sensor_data.hpp"

namespace semfuse::data {

/// One message: a scan or a camera frame, with the calibration valid for it.
struct SourceMessage {
  Stamp stamp = 0;
  std::string frame_id;  ///< file stem used for output names (e.g. "000042")
  std::shared_ptr<LidarScan> scan;
  std::shared_ptr<CameraFrame> image;
  /// Calibration for this message (KITTI object frames each have their own).
  std::shared_ptr<const RigCalibration> calibration;
};

/// A stream of messages in stamp order.
class Source {
 public:
  virtual ~Source() = default;
  /// Next message, or nullopt at the end.
  [[nodiscard]] virtual std::optional<SourceMessage> next() = 0;
  /// The calibration shared by all messages (the first frame's for per-frame calibrations).
  [[nodiscard]] virtual std::shared_ptr<const RigCalibration> calibration() const = 0;
  /// T_W_B(t) over the whole sequence.
  [[nodiscard]] virtual const Trajectory& trajectory() const = 0;
  /// A ground-truth voxel map stored with the data (e.g. a sequence folder's gt_voxels.bin).
  [[nodiscard]] virtual const GtVoxelMap* gt_map() const { return nullptr; }
  /// A fresh pass over the same data that delivers only the LiDAR scans (with their GT labels),
  /// from the start; used to build a GT voxel map before the run. Null when the source cannot
  /// replay (live data).
  [[nodiscard]] virtual std::unique_ptr<Source> scan_pass() const { return nullptr; }
  /// Total messages (for progress), 0 when unknown.
  [[nodiscard]] virtual std::size_t size_hint() const { return 0; }
  /// Damaged frames skipped so far.
  [[nodiscard]] virtual std::size_t skipped() const { return skipped_; }
  /// True when the data carries per-point / per-pixel ground truth.
  [[nodiscard]] virtual bool has_ground_truth() const { return false; }
  /// True when the data comes from the simulator (simulated perception needs its ground truth).
  [[nodiscard]] virtual bool simulated() const { return false; }
  /// One-line description ("KITTI object folder X, 3 frames").
  [[nodiscard]] virtual std::string description() const = 0;

 protected:
  std::size_t skipped_ = 0;
};

}  // namespace semfuse::data
