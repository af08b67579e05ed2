#pragma once
/// Scores a run against ground truth as its results arrive (semantic clouds per point and per GT
/// voxel, the map per voxel, fused images per pixel, label flips), into an eval::RunReport.
/// Works for any labelled data: the simulator, sequence folders, SemanticKITTI.

#include <cstdint>
#include <memory>
#include <optional>
#include <unordered_map>
#include <vector>

#include "semfuse/core/camera.hpp"
#include "semfuse/core/point_cloud.hpp"
#include "semfuse/core/probabilities.hpp"
#include "semfuse/core/semantic_cloud.hpp"
#include "semfuse/core/taxonomy.hpp"
#include "semfuse/core/trajectory.hpp"
#include "semfuse/data/models.hpp"
#include "semfuse/data/sensor_data.hpp"
#include "semfuse/eval/confusion.hpp"
#include "semfuse/eval/gt_voxel_map.hpp"
#include "semfuse/eval/label_flip.hpp"
#include "semfuse/eval/run_report.hpp"

namespace semfuse::eval {

/// Options of the Evaluator.
struct EvaluatorConfig {
  int flip_pixel_stride = 2;  ///< label-flip rate on every n-th pixel
  int image_every = 1;        ///< evaluate every n-th fused image
};

/// One fused scan as the evaluator sees it.
struct ScanResult {
  const data::LidarScan* scan = nullptr;  ///< the input, with GT labels when known
  const data::RigCalibration* calibration = nullptr;
  const ClassProbabilities* lidar = nullptr;  ///< LiDAR network output (null: none)
  const std::vector<Label>* fused = nullptr;  ///< fused labels, one per point
  /// The cloud labelled from the RGB images alone (null: no RGB camera saw the scan); its
  /// camera source bits define the field of view of the *_fov rows.
  const SemanticCloud* image_overlay = nullptr;
  const PointCloud* points_W = nullptr;  ///< the points in the world frame (null: unknown)
  const Trajectory* trajectory = nullptr;
};

/// One fused RGB frame as the evaluator sees it.
struct FrameResult {
  std::size_t camera = 0;  ///< index into the rig's cameras
  const data::CameraCalibration* calibration = nullptr;
  const data::CameraFrame* frame = nullptr;   ///< the input, with GT labels when known
  const ProbabilityImage* raw = nullptr;      ///< segmentation output
  const std::vector<Label>* fused = nullptr;  ///< fused labels at raw's resolution
  const Trajectory* trajectory = nullptr;
};

/// Accumulates scores; one call at a time.
class Evaluator {
 public:
  /// `cameras`: cameras of the rig (for per-camera flip state). `reference`: a variant of the
  /// LiDAR model scored alongside (borrowed, may be null). `gt_map`: the GT voxel map when known
  /// before the run; otherwise it is accumulated from the scores' scans and used for the map rows.
  Evaluator(const Taxonomy& taxonomy, EvaluatorConfig config, std::size_t cameras,
            data::LidarSegmentationModel* reference, const data::GtVoxelMap* gt_map,
            double gt_voxel_size_m);
  ~Evaluator();
  Evaluator(const Evaluator&) = delete;
  Evaluator& operator=(const Evaluator&) = delete;

  void add_scan(const ScanResult& r);
  void add_frame(const FrameResult& r);
  /// Scores the map horizons (null = not kept) and fills the score fields of `report`.
  void finish(const SemanticCloud* map_infinite, const SemanticCloud* map_window,
              RunReport* report);

 private:
  void score_voxels(const ScanResult& r, const std::vector<Label>* lidar_labels,
                    const std::vector<std::uint8_t>& fov);
  void use_gt_map(const data::GtVoxelMap& map);
  [[nodiscard]] IouResult score_map(const SemanticCloud* map) const;

  const Taxonomy& tax_;
  EvaluatorConfig config_;
  data::LidarSegmentationModel* reference_ = nullptr;  ///< borrowed
  std::size_t C_;
  ConfusionMatrix cm_ref_, cm_ref_fov_, cm_lidar_, cm_lidar_fov_, cm_fused_, cm_fused_fov_,
      cm_overlay_fov_;
  ConfusionMatrix vx_lidar_, vx_lidar_fov_, vx_fused_, vx_fused_fov_, vx_overlay_fov_;
  ConfusionMatrix cm_img_raw_, cm_img_fused_;
  std::vector<std::unique_ptr<LabelFlipRate>> flip_raw_, flip_fused_;
  std::unordered_map<std::uint64_t, Label> gt_voxels_;
  double gt_voxel_size_m_ = 0.25;
  std::unique_ptr<GtVoxelAccumulator> on_the_way_;  ///< GT map built from the scans seen
  bool reference_scored_ = false;
  std::size_t image_results_ = 0, frames_evaluated_ = 0;
};

}  // namespace semfuse::eval
