#pragma once
/// Sources of timestamped sensor messages for the runtime: sequence folders (the simulator's
/// format), KITTI object / odometry / SemanticKITTI folders. A source delivers messages in stamp
/// order; a damaged frame is reported, counted and skipped, never the end of the run.

#include <filesystem>
#include <memory>
#include <optional>
#include <string>

#include "semfuse/core/taxonomy.hpp"
#include "semfuse/core/trajectory.hpp"
#include "semfuse/io/kitti.hpp"
#include "semfuse/sim/sequence_types.hpp"

namespace semfuse::sim {
class Simulator;
}

namespace semfuse::pipeline {

/// One message: a scan or a camera image, with the calibration valid for it.
struct SourceMessage {
  Stamp stamp = 0;
  std::string frame_id;  ///< file stem used for output names (e.g. "000042")
  std::shared_ptr<SequenceScan> scan;
  std::shared_ptr<SequenceImage> image;
  /// Calibration for this message (KITTI object frames each have their own).
  std::shared_ptr<const SequenceCalibration> calibration;
};

/// A stream of messages in stamp order.
class Source {
 public:
  virtual ~Source() = default;
  /// Next message, or nullopt at the end.
  [[nodiscard]] virtual std::optional<SourceMessage> next() = 0;
  /// The calibration shared by all messages (the first frame's for per-frame calibrations).
  [[nodiscard]] virtual std::shared_ptr<const SequenceCalibration> calibration() const = 0;
  /// T_W_B(t) over the whole sequence.
  [[nodiscard]] virtual const Trajectory& trajectory() const = 0;
  /// Ground-truth voxel map, if the data has one. A source that builds it from the scans it
  /// delivers (the in-process simulator) returns it only once exhausted.
  [[nodiscard]] virtual const GtVoxelMap* gt_map() const { return nullptr; }
  /// Total messages (for progress), 0 when unknown.
  [[nodiscard]] virtual std::size_t size_hint() const { return 0; }
  /// Damaged frames skipped so far.
  [[nodiscard]] virtual std::size_t skipped() const { return skipped_; }
  /// True when the data carries per-point / per-pixel ground truth.
  [[nodiscard]] virtual bool has_ground_truth() const { return false; }
  /// One-line description ("KITTI object folder X, 3 frames").
  [[nodiscard]] virtual std::string description() const = 0;

 protected:
  std::size_t skipped_ = 0;
};

/// Options of the in-process simulator source.
struct SimulatorSourceOptions {
  int render_threads =
      1;  ///< frames rendered ahead in parallel (1 = on the pipeline's source thread)
  double seconds = 0.0;  ///< stop after this much data time (0 = the whole simulation)
  /// Build the GT voxel map from every scan before the first message (renders each sweep once
  /// more, ≈ 10 ms a scan), so that scans can be scored against it while the run goes on, as the
  /// paper evaluates. false: the map is built from the delivered scans and known only at the end.
  bool precompute_gt_map = true;
};

/// Renders the simulator's frames in stamp order (scans delivered at the end of their sweep, as
/// a real LiDAR sends them); the GT voxel map comes from the same scans (see precompute_gt_map).
[[nodiscard]] std::unique_ptr<Source> make_simulator_source(const sim::Simulator& simulator,
                                                            SimulatorSourceOptions options = {});

/// KITTI object layout: frame i = one scan + camera image_2 at stamp i × 1 s, identity trajectory,
/// base frame = velodyne frame; each frame carries its own calibration.
[[nodiscard]] std::unique_ptr<Source> make_kitti_object_source(const std::filesystem::path& dir);
/// KITTI odometry / SemanticKITTI sequence (labels → GT point labels with the learning map in
/// `semantic_kitti_yaml`, if given).
[[nodiscard]] std::unique_ptr<Source> make_kitti_sequence_source(
    const std::filesystem::path& dir, const Taxonomy& taxonomy,
    const std::filesystem::path& semantic_kitti_yaml = {});

}  // namespace semfuse::pipeline

namespace semfuse::pipeline {

/// Opens a data folder in the named format ("" = detected from the layout): semfuse sequence
/// folders, KITTI object, KITTI odometry, SemanticKITTI (labels remapped with
/// `semantic_kitti_yaml`; empty = the copy under the models root, if any).
[[nodiscard]] std::unique_ptr<Source> open_source(
    const std::filesystem::path& dir, const std::string& format, const Taxonomy& taxonomy,
    const std::filesystem::path& semantic_kitti_yaml = {});

}  // namespace semfuse::pipeline

namespace semfuse::pipeline {

/// Replays messages held in memory (benchmarks: no rendering or decoding in the timed run).
[[nodiscard]] std::unique_ptr<Source> make_memory_source(
    std::shared_ptr<const std::vector<SourceMessage>> messages,
    std::shared_ptr<const SequenceCalibration> calibration, Trajectory trajectory,
    std::string description, bool has_ground_truth,
    std::shared_ptr<const GtVoxelMap> gt_map = nullptr);

/// Reads every message of `source` into memory.
[[nodiscard]] std::shared_ptr<const std::vector<SourceMessage>> read_all(Source& source);

}  // namespace semfuse::pipeline
