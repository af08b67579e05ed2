#pragma once
/// Cloud fusion (paper §III-C, eq. 1–3): LiDAR points are projected, motion-compensated, into
/// any number of cameras; image class probabilities and detection boxes are fused into each
/// point's probabilities. Extensions over the paper: occlusion test, multi-camera rule, skip
/// counters for bad input. The exact rules are in docs/cloud-fusion.md.

#include <Eigen/Geometry>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include "semfuse/core/camera.hpp"
#include "semfuse/core/detection.hpp"
#include "semfuse/core/point_cloud.hpp"
#include "semfuse/core/pose.hpp"
#include "semfuse/core/probabilities.hpp"
#include "semfuse/core/scan_poses.hpp"
#include "semfuse/core/semantic_cloud.hpp"
#include "semfuse/core/stamp.hpp"
#include "semfuse/core/trajectory.hpp"
#include "semfuse/fusion/cloud_compact_image.hpp"
#include "semfuse/fusion/cloud_fusion_config.hpp"

namespace semfuse::fusion {

/// One camera's input for one scan.
struct CameraObservation {
  std::string name;
  PinholeCamera camera;  ///< at the resolution of the detection boxes
  Pose T_B_C;            ///< camera pose in the base frame
  Stamp stamp = 0;       ///< image capture time
  /// H×W×C class probabilities; may be at a lower resolution than `camera` (sampled with
  /// camera.scaled()). nullptr = none.
  const ProbabilityImage* probabilities = nullptr;
  /// Detection boxes in `camera` pixels; nullptr = none.
  const std::vector<Detection>* detections = nullptr;
  /// Alternative to `probabilities` (used when that is null): 8-bit probabilities, a quarter of
  /// the memory traffic; sampled rows are renormalised.
  const CompactProbabilityImage* compact_probabilities = nullptr;
};

/// Why a camera contributed nothing.
enum class CameraSkip : std::uint8_t {
  kNone,                    ///< used
  kNoInput,                 ///< neither probabilities nor (usable) detections
  kBadCamera,               ///< camera model without a valid image size
  kWrongClassCount,         ///< probability image class count != fusion class count
  kBadProbabilityImage,     ///< empty / inconsistent image, or invalid values when validated
  kStampOutsideTrajectory,  ///< image stamp not covered by the trajectory
};

/// Readable name of a CameraSkip value.
[[nodiscard]] const char* to_string(CameraSkip reason);

/// Counters of one camera for one scan.
struct CameraFusionStats {
  std::string name;
  CameraSkip skipped = CameraSkip::kNone;
  /// Points projecting into the image (in range, in front); for a camera with boxes only, into
  /// the occlusion cells of its boxes' bounding rectangle (the rest is not projected).
  std::size_t in_view = 0;
  std::size_t occluded = 0;             ///< of those, hidden behind closer points
  std::size_t sampled = 0;              ///< points that took image probabilities
  std::size_t detections_used = 0;      ///< boxes fused
  std::size_t detections_rejected = 0;  ///< boxes with bad geometry, label or score
  std::size_t detection_points = 0;     ///< points that took a detection (eq. 3)
};

/// Wall time of the stages of one fuse() call.
struct CloudFusionTimings {
  double prepare_ms = 0;  ///< validity, time bins, bin poses
  double cameras_ms = 0;  ///< projection, occlusion, sampling, foreground selection (+ copy)
  double combine_ms = 0;  ///< eq. 2, eq. 3, output rows and labels
  double copy_ms = 0;     ///< copy of the points into the result (a task of the camera stage)
};

/// Counters of one fuse() call.
struct CloudFusionStats {
  std::size_t points = 0;
  std::size_t skipped_non_finite = 0;         ///< NaN / Inf coordinates: no camera fusion
  std::size_t skipped_out_of_range = 0;       ///< outside [min_range_m, max_range_m]
  std::size_t skipped_out_of_trajectory = 0;  ///< capture time not covered by the trajectory
  std::size_t seen_by_camera = 0;             ///< points at least one camera contributed to
  std::vector<CameraFusionStats> cameras;     ///< one per camera, in input order
  CloudFusionTimings timings;
};

/// The fused scan and what happened.
struct CloudFusionResult {
  /// Points as given (frame L), fused probabilities, labels; sources: kSourceLidar when LiDAR
  /// probabilities were given, camera_source_bit(k) when camera k contributed.
  SemanticCloud cloud;
  CloudFusionStats stats;
};

/// Eq. 1: T_C_L = T_C_B · T_B(t_camera)_B(t_point) · T_B_L, with T_B(tc)_B(ts) =
/// T_W_B(tc)⁻¹ · T_W_B(ts). Throws RangeError when the trajectory does not cover a time.
[[nodiscard]] Pose motion_compensated_T_C_L(const Trajectory& T_W_B, const Pose& T_B_C,
                                            const Pose& T_B_L, Stamp t_camera, Stamp t_point);

/// Fuses LiDAR probabilities with camera probabilities and detections (paper §III-C). Holds
/// reusable buffers: one call at a time per object.
class CloudFusion {
 public:
  /// Throws InputError for an invalid config or num_classes outside [1, 255].
  explicit CloudFusion(CloudFusionConfig config, std::size_t num_classes);
  ~CloudFusion();
  CloudFusion(CloudFusion&&) noexcept;
  CloudFusion& operator=(CloudFusion&&) noexcept;
  CloudFusion(const CloudFusion&) = delete;
  CloudFusion& operator=(const CloudFusion&) = delete;

  /// Fuses one scan. lidar_probabilities may be null (images alone then). A camera with bad
  /// input is skipped with its reason in the stats; invalid arguments throw InputError.
  [[nodiscard]] CloudFusionResult fuse(const PointCloud& points_L,
                                       const ClassProbabilities* lidar_probabilities,
                                       const Trajectory& T_W_B, const Pose& T_B_L,
                                       std::span<const CameraObservation> cameras);
  /// As fuse(), writing into `result` and reusing its storage (no allocation in steady state).
  void fuse_into(const PointCloud& points_L, const ClassProbabilities* lidar_probabilities,
                 const Trajectory& T_W_B, const Pose& T_B_L,
                 std::span<const CameraObservation> cameras, CloudFusionResult* result);

  /// As fuse_into(), taking the scan and its LiDAR probabilities over: they move into the result
  /// and only the rows a camera changed are rewritten (no N×C copy; for pipelines that hand
  /// each scan on).
  void fuse_in_place(PointCloud&& points_L, ClassProbabilities&& lidar_probabilities,
                     const Trajectory& T_W_B, const Pose& T_B_L,
                     std::span<const CameraObservation> cameras, CloudFusionResult* result);

  [[nodiscard]] const CloudFusionConfig& config() const { return config_; }
  [[nodiscard]] std::size_t num_classes() const { return classes_; }

 private:
  struct Arena;
  struct Hit;
  struct CameraWork;
  struct DetectionRecord;
  struct Region;

  void check_arguments(const PointCloud& points_L, const ClassProbabilities* lidar_probabilities,
                       const Trajectory& T_W_B, std::span<const CameraObservation> cameras,
                       const CloudFusionResult* result) const;
  void run(const PointCloud& points_L, const ClassProbabilities* lidar_probabilities,
           const Trajectory& T_W_B, const Pose& T_B_L, std::span<const CameraObservation> cameras,
           bool in_place, CloudFusionResult* result);
  // Stage 1 (prepare_points): validity, time bins, bin poses, points into the reference frame.
  void prepare_points(const PointCloud& points_L, const Trajectory& T_W_B, const Pose& T_B_L,
                      CloudFusionStats* stats);
  /// Mean capture time and pose T_W_L of each time bin; points of bins the trajectory does not
  /// cover become invalid (motion compensation on).
  void bin_poses(const PointCloud& points_L, const Trajectory& T_W_B, const Pose& T_B_L,
                 const TimeBins& time_bins, CloudFusionStats* stats);
  void points_to_reference(const PointCloud& points_L);
  // Stage 2 (process_camera, per camera): checks, projection, occlusion, sampling, boxes.
  void process_camera(std::size_t k, const CameraObservation& cam, const PointCloud& points_L,
                      const Trajectory& T_W_B, const Pose& T_B_L);
  CameraSkip check_camera(CameraWork& w, const CameraObservation& cam, const Trajectory& T_W_B);
  void camera_from_reference(CameraWork& w, const CameraObservation& cam, const Trajectory& T_W_B,
                             const Pose& T_B_L) const;
  void project_camera(CameraWork& w, const CameraObservation& cam, bool boxes_only);
  static void update_image_bounds(CameraWork& w, const PinholeCamera& camera);
  [[nodiscard]] Region box_region(const CameraWork& w, const CameraObservation& cam) const;
  void project_points(CameraWork& w, const PinholeCamera& camera, const Region& region);
  void apply_occlusion(CameraWork& w, const CameraObservation& cam);
  static void sort_hits_by_row(CameraWork& w, int height);
  void sample_camera(CameraWork& w, const ProbabilityImage& image, const PinholeCamera& camera);
  void sample_camera(CameraWork& w, const CompactProbabilityImage& image,
                     const PinholeCamera& camera);
  void select_detections(CameraWork& w, std::size_t k, const CameraObservation& cam,
                         const PointCloud& points_L);
  // Stage 3 (combine): eq. 2, eq. 3, output rows and labels.
  void combine(const ClassProbabilities* lidar, std::span<const CameraObservation> cameras,
               bool in_place, CloudFusionResult* result);
  void reset_slots();
  std::int32_t new_slot(std::uint32_t p);
  void fuse_camera_rows(const ClassProbabilities* lidar,
                        std::span<const CameraObservation> cameras);
  void fuse_detection_records(const ClassProbabilities* lidar,
                              std::span<const CameraObservation> cameras);
  void write_rows_in_place(const ClassProbabilities* lidar, CloudFusionResult* result);
  void write_rows(const ClassProbabilities* lidar, CloudFusionResult* result);
  template <typename F>
  void parallel_for(std::size_t n, std::size_t grain, F&& f);

  CloudFusionConfig config_;
  std::size_t classes_ = 0;
  std::unique_ptr<Arena> arena_;  ///< worker threads (null: run on the caller)

  // Scan preparation (reused).
  std::vector<std::uint16_t> point_bin_;    ///< time bin of each input point (0xFFFF: skipped)
  std::vector<std::uint32_t> bin_count_;    ///< valid points per bin
  std::vector<std::int64_t> bin_time_sum_;  ///< sum of time offsets per bin
  std::vector<std::uint32_t> chunk_count_;  ///< per-chunk counters of prepare_points
  std::vector<std::int64_t> chunk_time_sum_;
  std::vector<std::size_t> chunk_skipped_;
  ScanPoses scan_poses_;                 ///< time and T_W_B per bin (the shared deskew)
  std::vector<Stamp> bin_stamp_;         ///< mean capture time per bin
  std::vector<std::uint8_t> bin_valid_;  ///< trajectory covers the bin
  std::vector<Eigen::Isometry3d> bin_T_W_L_;
  std::vector<float> bin_T_R_L_;  ///< 3×4 row-major per bin: into the reference frame R
  Eigen::Isometry3d T_W_R_ = Eigen::Isometry3d::Identity();
  std::vector<float> rx_, ry_, rz_;  ///< points in R (NaN: skipped)
  int bins_ = 0;

  std::vector<std::unique_ptr<CameraWork>> work_;

  // Combination (reused).
  std::vector<std::int32_t> slot_;  ///< point → row of acc_ (−1: none)
  std::vector<float> acc_;          ///< per-slot probability rows
  std::vector<std::uint16_t> acc_count_;
  std::vector<std::uint16_t> acc_bits_;
  std::vector<std::uint32_t> acc_point_;
  std::vector<DetectionRecord> records_;  ///< bucketed by slot
  std::vector<std::uint32_t> record_start_, record_cursor_;
};

}  // namespace semfuse::fusion
