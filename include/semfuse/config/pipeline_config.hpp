#pragma once
/// Configuration of the semfuse pipeline (`semfuse run/demo/bench`) and its YAML reader.
/// configs/default.yaml documents every field. Plain structs: the stage configs are the stages'
/// own structs, filled here from YAML (io may include plain structs from the stage headers).

#include <filesystem>
#include <string>
#include <vector>

#include "semfuse/fusion/cloud_fusion_config.hpp"
#include "semfuse/fusion/image_fusion_config.hpp"
#include "semfuse/map/map_config.hpp"

namespace semfuse::config {

/// Which stages of the pipeline run (Table II combinations).
struct PipelineModules {
  bool lidar_segmentation = true;  ///< LiDAR network; off: clouds from images only
  bool image_segmentation = true;  ///< RGB segmentation network
  bool rgb_detection = true;       ///< RGB object detector
  bool thermal_detection = true;   ///< thermal object detector
  bool cloud_fusion = true;        ///< eq. 1–3 per LiDAR scan
  bool image_fusion = true;        ///< eq. 4–5 per RGB frame
  bool map = true;                 ///< semantic voxel map

  /// Comma-separated names of the enabled modules (for tables).
  [[nodiscard]] std::string names() const;
};

/// Parses "lidar,image,detect,thermal,cloud,imagefusion,map" style lists (also "all", "none" and
/// the full names above); InputError naming the unknown entry.
[[nodiscard]] PipelineModules parse_modules(const std::string& list);

/// Where perception outputs come from.
enum class PerceptionKind {
  kSimulated,  ///< the simulator's error models applied to ground truth (sequences with GT only)
  kModels,     ///< the real networks from model manifests
};

/// Real-network settings (manifests under models/, files under the models root).
struct ModelsConfig {
  std::string models_root;      ///< empty: --models-root, $SEMFUSE_MODELS_ROOT, ../shared/data
  std::string lidar_segmenter;  ///< manifest path (relative to the config file or repo)
  std::string image_segmenter;
  std::string rgb_detector;
  std::string thermal_detector;  ///< empty: the RGB detector runs on thermal images too
  int threads = 1;               ///< inference threads per network
};

/// Pipeline runtime behaviour.
struct RuntimeConfig {
  bool realtime = false;        ///< paced by data timestamps, drop-oldest queues (else offline)
  double realtime_speed = 1.0;  ///< replay speed factor in real-time mode
  /// Queue length in front of each perception stage (offline: back-pressure; real-time: a
  /// longer queue adds latency instead of drops, so 1 keeps the freshest input).
  int queue_capacity = 4;
  int realtime_queue_capacity = 1;
  /// Worker threads: 1 runs every stage in turn on one thread (same results as offline
  /// pipelining); ≥ 2 runs each stage on its own thread (pipelining), stage-internal threads =
  /// stage_threads.
  int threads = 2;
  int stage_threads = 1;  ///< threads inside cloud fusion / image fusion / map
  /// Largest |image stamp − scan mid-time| for an image to be fused with a scan (and thermal boxes
  /// with an RGB frame). 0.1 s = one LiDAR sweep.
  double image_tolerance_s = 0.1;
  /// A camera silent for longer than this is reported once as dropped out (LiDAR-only fusion).
  double sensor_timeout_s = 1.0;
  /// Cameras to use (names); empty = all in the calibration.
  std::vector<std::string> cameras;
  /// Process at most this many LiDAR scans (0 = all) — frames after the last one are skipped.
  int max_scans = 0;
};

/// What is written to the output folder.
struct OutputConfig {
  bool clouds = true;                ///< clouds/<frame>.ply per fused scan
  int clouds_every = 1;              ///< write every n-th scan
  bool cloud_probabilities = false;  ///< add prob_<class> properties
  bool images = true;                ///< images/<camera>/<frame>_{overlay,labels}.png
  int images_every = 1;
  bool map = true;     ///< map.ply, map.semfuse-map, map_topdown.png
  bool report = true;  ///< report.md, metrics.json, timing.png
};

/// Evaluation against ground truth (when the data has it).
struct EvalConfig {
  bool enabled = true;
  int flip_pixel_stride = 2;  ///< label-flip rate on every n-th pixel
  int image_every = 1;        ///< evaluate every n-th fused image
  /// Voxel size of a GT voxel map built from the data's labelled scans (when it has none).
  double gt_voxel_size_m = 0.25;
};

/// The whole pipeline configuration.
struct PipelineConfig {
  std::string source;    ///< file it was read from (for messages)
  std::string taxonomy;  ///< taxonomy YAML (empty: built-in uav15)
  std::string format;    ///< dataset format name; empty: detected from the folder
  PerceptionKind perception = PerceptionKind::kSimulated;
  std::string sim_perception_config;  ///< simulated perception parameters YAML (empty: defaults)
  ModelsConfig models;
  PipelineModules modules;
  RuntimeConfig runtime;
  fusion::CloudFusionConfig cloud_fusion;
  fusion::ImageFusionConfig image_fusion;
  /// Both horizons by default: the window for change, the infinite estimate for the full map.
  map::MapConfig map = [] {
    map::MapConfig m;
    m.mode = map::HorizonMode::both;
    return m;
  }();
  /// How far each fused point moves the map (map.observation_weight; tempered Bayes, on by
  /// default: chosen on the validation seeds, docs/map.md).
  map::ObservationWeighting map_weighting{.enabled = true};
  OutputConfig output;
  EvalConfig eval;
};

/// Reads a pipeline config file; unknown keys, wrong types and out-of-range values are
/// InputErrors naming file, line and key. Relative paths inside are resolved against the file's
/// folder (manifests also against the repository root). `base: FILE` (resolved the same way)
/// starts from that config instead of the built-in defaults; the file's own fields go on top.
[[nodiscard]] PipelineConfig load_pipeline_config(const std::filesystem::path& path);
/// Parses YAML text (`source` names it in errors; relative paths resolve against `base_dir`).
[[nodiscard]] PipelineConfig parse_pipeline_config(const std::string& text,
                                                   const std::string& source,
                                                   const std::filesystem::path& base_dir = {});

}  // namespace semfuse::config
