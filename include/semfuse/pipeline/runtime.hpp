#pragma once
/// The multi-rate runtime (paper Fig. 3), pushed and telling: a front-end pushes scans, camera
/// frames and poses as they arrive (`push`), the runtime runs perception (one stage per model),
/// cloud fusion per LiDAR scan with the best image outputs of each camera, the semantic map and
/// image fusion per RGB frame, and delivers every result to its sinks. It evaluates nothing and
/// writes no file. Offline mode processes every message deterministically (serial and threaded
/// modes are the same stage graph and give the same results); real-time mode drops the oldest
/// input of a stage that falls behind. Every stage is measured. See docs/pipeline.md.

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "semfuse/config/pipeline_config.hpp"
#include "semfuse/core/taxonomy.hpp"
#include "semfuse/core/trajectory.hpp"
#include "semfuse/data/models.hpp"
#include "semfuse/data/source.hpp"
#include "semfuse/eval/timing.hpp"
#include "semfuse/fusion/camera_coverage.hpp"
#include "semfuse/pipeline/sink.hpp"

namespace semfuse::pipeline {

/// What the runtime produces besides the fused results.
struct RuntimeOptions {
  /// Also label each scan from the RGB segmentation alone (FusedScan::image_overlay), the
  /// PointPainting-style comparison the evaluation scores.
  bool image_overlay = false;
  /// Compute FusedScan::points_W even when the map is off.
  bool world_points = false;
  /// Deliver MapUpdate::changed (the touched voxels' states) with every scan.
  bool map_updates = false;
  /// Sinks get on_stats at most this often (seconds of wall time).
  double stats_interval_s = 1.0;
  /// Poses pushed one at a time (push_pose) are kept this long behind the newest one, so that
  /// a live run's trajectory snapshots stay bounded; messages older than that find no pose.
  /// A trajectory given whole (push_trajectory into an empty runtime) is kept whole.
  double pose_history_s = 30.0;
  /// A real-time run warns when a camera informed less than this share of the points in the
  /// segmented RGB cameras' view (fusion fell back to LiDAR-only labels there).
  double min_camera_coverage = 0.9;
};

/// What the runtime did, at the end of a run.
struct RuntimeTotals {
  std::vector<eval::StageTiming> stages;  ///< enabled stages in pipeline order
  eval::EndToEndTiming scan_to_cloud;     ///< scan pushed → fused cloud at the sinks
  eval::EndToEndTiming scan_to_map;       ///< scan pushed → its map update at the sinks
  /// Points in the segmented RGB cameras' view and those a camera informed (coverage_counted:
  /// cloud fusion and image segmentation on, with at least one RGB camera in use).
  fusion::CameraCoverage camera_coverage;
  bool coverage_counted = false;
  double wall_s = 0.0;
  double process_cpu_percent = 0.0;
  std::size_t scans = 0, images = 0;   ///< messages pushed (images of the cameras in use)
  std::size_t failed_messages = 0;     ///< messages whose processing threw (skipped)
  std::size_t map_points_skipped = 0;  ///< points the map skipped (NaN / Inf, out of range, ...)
  std::vector<std::string> warnings;   ///< degradations (dropouts, failures, ...)
  /// FNV-1a hash of every fused scan's and image's labels in delivery order (determinism).
  std::uint64_t label_digest = 0;
};

/// Owns the stages of one run. Call order: add_sink…, start, push… (any thread, one at a time),
/// finish.
class Runtime {
 public:
  /// Builds the stages; throws InputError for inconsistent configs. `models` are borrowed and
  /// must outlive the runtime.
  Runtime(config::PipelineConfig config, Taxonomy taxonomy, data::PerceptionModels& models,
          RuntimeOptions options = {});
  ~Runtime();
  Runtime(const Runtime&) = delete;
  Runtime& operator=(const Runtime&) = delete;

  /// Adds a sink (not owned; it must outlive finish()).
  void add_sink(Sink& sink);
  /// Starts the stage threads. `calibration` serves messages that carry none.
  void start(std::shared_ptr<const data::RigCalibration> calibration);

  /// Platform poses T_W_B: a whole trajectory, or one pose at a time (stamps increasing). Stages
  /// see the poses pushed before the message they process.
  void push_trajectory(const Trajectory& trajectory);
  void push_pose(Stamp stamp, const Pose& T_W_B);
  /// A LiDAR scan or a camera frame. Messages may arrive out of stamp order within
  /// runtime.image_tolerance_s; images of cameras not in use are ignored.
  void push(const data::SourceMessage& message);
  /// Records a degradation (e.g. a damaged input skipped by the front-end) in the warnings.
  void warn(const std::string& message);

  /// Processes everything pushed, stops the threads, calls every sink's on_stats and on_finish,
  /// and returns the totals.
  RuntimeTotals finish();

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace semfuse::pipeline
