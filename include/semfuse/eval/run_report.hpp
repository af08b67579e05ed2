#pragma once
/// What a run measured, with named fields: IoU rows of the semantic clouds (against GT points
/// and against the GT voxel map), of the map and of the images, label-flip rates, the stage
/// timing (Table II), counts and warnings. One to_json (metrics.json), one to_markdown
/// (report.md), one to_text (the terminal summary).

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "semfuse/core/taxonomy.hpp"
#include "semfuse/eval/confusion.hpp"
#include "semfuse/eval/report.hpp"
#include "semfuse/eval/timing.hpp"
#include "semfuse/io/json_writer.hpp"

namespace semfuse::eval {

/// Semantic clouds scored per point. `_fov`: only points inside an RGB camera's field of view.
struct CloudScores {
  IouResult lidar_only, lidar_only_fov;  ///< the LiDAR network alone
  IouResult fused, fused_fov;            ///< the fused cloud
  IouResult image_overlay_fov;           ///< image segmentation projected alone (no LiDAR, boxes)
  /// A reference variant of the LiDAR model scored alongside (never fused), e.g.
  /// "lidar_only_unadapted"; empty name = none.
  std::string reference_name;
  IouResult reference, reference_fov;

  /// Rows in table order (lidar_only, lidar_only_fov, fused, fused_fov, image_overlay_fov, and
  /// the reference rows when present).
  [[nodiscard]] std::vector<IouRow> rows() const;
};

/// The semantic map scored per voxel against the GT voxel map.
struct MapScores {
  IouResult infinite, window;
  std::size_t voxels = 0;  ///< voxels in the map at the end
  [[nodiscard]] std::vector<IouRow> rows() const;
};

/// Fused images scored per pixel, and the temporal jitter on static structure.
struct ImageScores {
  IouResult raw, fused;
  double flip_rate_raw = 0.0, flip_rate_fused = 0.0;  ///< NaN when nothing was compared
  std::size_t frames_evaluated = 0;
  [[nodiscard]] std::vector<IouRow> rows() const;
};

/// Whole-run timing.
struct RunTiming {
  std::vector<StageTiming> stages;  ///< enabled stages in pipeline order
  double wall_s = 0.0;
  double data_s = 0.0;               ///< time span of the data processed
  double process_cpu_percent = 0.0;  ///< whole process CPU / wall × 100
  EndToEndTiming scan_to_cloud;      ///< scan arrival → fused cloud at the outputs
  EndToEndTiming scan_to_map;        ///< scan arrival → its map update at the outputs (map on)
};

/// What was read, skipped and written.
struct RunCounts {
  std::size_t scans = 0, images = 0;  ///< messages read
  std::size_t skipped_inputs = 0;     ///< damaged files skipped by the source
  std::size_t failed_messages = 0;    ///< messages whose processing threw (skipped)
  std::size_t points_skipped = 0;     ///< points the map skipped (non-finite, out of range)
  std::size_t clouds_written = 0, images_written = 0;
  /// Points inside the segmented RGB cameras' view and, of those, the ones a camera informed
  /// (counted only when coverage_counted).
  std::size_t fov_points = 0, fov_points_covered = 0;
  bool coverage_counted = false;

  /// fov_points_covered / fov_points; NaN when not counted or no point was in view.
  [[nodiscard]] double fov_camera_coverage() const;
};

/// The report of one run.
struct RunReport {
  std::string perception;  ///< which perception ran
  std::string modules;     ///< enabled modules
  std::string data;        ///< source description
  std::string mode;        ///< "offline" or "realtime"
  int threads = 0;
  bool has_ground_truth = false;
  CloudScores cloud;        ///< against GT point labels
  CloudScores cloud_voxel;  ///< against the GT voxel map (each point takes its voxel's label)
  MapScores map;
  ImageScores image;
  RunTiming timing;
  RunCounts counts;
  std::vector<std::string> warnings;

  /// metrics.json.
  [[nodiscard]] io::Json to_json(const Taxonomy& taxonomy) const;
  /// report.md; `title` heads it, `extra_md` is appended; `map_png`: link map_topdown.png.
  [[nodiscard]] std::string to_markdown(const Taxonomy& taxonomy, const std::string& title,
                                        const std::string& extra_md, bool map_png) const;
  /// The terminal summary.
  [[nodiscard]] std::string to_text() const;
};

}  // namespace semfuse::eval
