#pragma once
/// What the runtime delivers: fused scans, fused frames, map updates and stage statistics, to any
/// number of sinks (output files, evaluation, terminal, ROS topics, a viewer). Every call of every
/// sink happens on one thread (the runtime's sink stage), in delivery order, so sinks need no
/// locks; a sink must not block for long (it delays every later result).

#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "semfuse/core/detection.hpp"
#include "semfuse/core/point_cloud.hpp"
#include "semfuse/core/probabilities.hpp"
#include "semfuse/core/semantic_cloud.hpp"
#include "semfuse/core/trajectory.hpp"
#include "semfuse/data/sensor_data.hpp"
#include "semfuse/eval/timing.hpp"
#include "semfuse/fusion/camera_coverage.hpp"
#include "semfuse/fusion/cloud_fusion.hpp"
#include "semfuse/fusion/image_fusion.hpp"
#include "semfuse/map/semantic_map.hpp"

namespace semfuse::pipeline {

/// One LiDAR scan after cloud fusion. It reaches the sinks before the map integrates it (the
/// scan's MapUpdate follows), so the map never delays the fused cloud.
struct FusedScan {
  std::size_t seq = 0;  ///< scan number in the run
  std::string id;       ///< output name ("000042")
  const data::RigCalibration* calibration = nullptr;
  const data::LidarScan* scan = nullptr;      ///< the input (with GT labels when the data has them)
  const ClassProbabilities* lidar = nullptr;  ///< LiDAR segmentation output (null: none)
  const SemanticCloud* cloud = nullptr;       ///< fused cloud (LiDAR frame)
  const fusion::CloudFusionStats* stats = nullptr;  ///< null when cloud fusion is off
  const std::vector<fusion::CameraObservation>* observations = nullptr;  ///< camera inputs used
  /// The cloud labelled from the RGB segmentation alone (RuntimeOptions::image_overlay; null when
  /// off or no RGB camera saw the scan).
  const SemanticCloud* image_overlay = nullptr;
  /// Points in the world frame (null when not computed: map and RuntimeOptions::world_points off,
  /// or the trajectory does not cover the sweep).
  const PointCloud* points_W = nullptr;
  const Trajectory* trajectory = nullptr;
  /// Wall time from Runtime::push of the scan to this delivery: the scan-to-cloud latency
  /// (perception, fusion, queues; not the map).
  double latency_ms = 0.0;
  /// The share of the segmented cameras' view that a camera informed (null when not counted).
  const fusion::CameraCoverage* coverage = nullptr;
};

/// One RGB frame after segmentation and image fusion.
struct FusedFrame {
  std::size_t camera = 0;  ///< index into the rig's cameras
  std::string id;
  const data::RigCalibration* calibration = nullptr;
  const data::CameraFrame* frame = nullptr;          ///< the input
  const ProbabilityImage* raw = nullptr;             ///< segmentation (null: none)
  const fusion::ImageFusionResult* fused = nullptr;  ///< null when image fusion is off or failed
  const std::vector<Label>* labels = nullptr;  ///< fused labels (else raw arg-max; null: no raw)
  const std::vector<Detection>* detections = nullptr;          ///< RGB detector output (null: none)
  const std::vector<Detection>* thermal_detections = nullptr;  ///< thermal boxes fused (or null)
  const Trajectory* trajectory = nullptr;
};

/// The map after integrating one scan (delivered after that scan's on_scan, in scan order; a scan
/// the map skipped or dropped has none). The map itself is not handed out while the run goes on
/// (its thread may be integrating the next scan). Real time, when the outputs' queue dropped
/// updates, later ones also carry the voxels of the dropped ones (current state), and a run
/// ends with one `resend` update holding the rest: a sink that mirrors the map from `changed`
/// ends with every voxel of the map.
struct MapUpdate {
  std::size_t scan_seq = 0;  ///< the scan integrated (resend: the last one)
  Stamp stamp = 0;
  /// The scan's points in W: they touched these voxels (null for a resend update).
  const PointCloud* points_W = nullptr;
  /// The touched voxels after integration, then re-sent ones (RuntimeOptions::map_updates; else
  /// null).
  const std::vector<map::VoxelInfo>* changed = nullptr;
  /// A last update that only re-sends voxels of dropped updates (no scan of its own).
  bool resend = false;
};

/// The stage table (paper Table II) so far.
struct StageTable {
  std::vector<eval::StageTiming> stages;
  double wall_s = 0.0;
};

/// The end of a run: the final map (extracted once for all sinks) and the stage table.
struct RunEnd {
  const map::SemanticMap* map = nullptr;                  ///< null when the map is off
  std::optional<SemanticCloud> map_infinite, map_window;  ///< the horizons the map keeps
  StageTable stats;
};

/// Receives results; override what you need.
class Sink {
 public:
  virtual ~Sink() = default;
  virtual void on_scan(const FusedScan& /*scan*/) {}
  virtual void on_frame(const FusedFrame& /*frame*/) {}
  virtual void on_map(const MapUpdate& /*update*/) {}
  /// Every RuntimeOptions::stats_interval_s of wall time, and once at the end.
  virtual void on_stats(const StageTable& /*table*/) {}
  virtual void on_finish(const RunEnd& /*end*/) {}
};

}  // namespace semfuse::pipeline
