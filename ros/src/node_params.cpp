#include "node_params.hpp"

#include <fmt/format.h>
#include <ros/console.h>

#include <filesystem>

#include "semfuse/core/error.hpp"
#include "semfuse/io/plain_folder.hpp"
#include "semfuse/io/sources.hpp"
#include "semfuse/io/taxonomy_yaml.hpp"
#include "topics.hpp"

namespace semfuse::ros1 {

namespace fs = std::filesystem;

namespace {

template <typename T>
T param(const ros::NodeHandle& pnh, const std::string& name, T fallback) {
  T value = fallback;
  if (pnh.hasParam(name) && !pnh.getParam(name, value)) {
    throw InputError(fmt::format("parameter {}: wrong type (expected a {})", pnh.resolveName(name),
                                 std::is_same_v<T, std::string> ? "string"
                                 : std::is_same_v<T, bool>      ? "bool"
                                                                : "number"));
  }
  return value;
}

/// ~calibration: a data folder (its calibration, as `semfuse run` reads it) or a rig.yaml.
std::shared_ptr<const data::RigCalibration> load_calibration(const std::string& path,
                                                             const config::PipelineConfig& cfg,
                                                             const Taxonomy& taxonomy) {
  ensure<InputError>(!path.empty(),
                     "parameter ~calibration is required: the data folder the bag was exported "
                     "from, or a rig.yaml (docs/own-data.md) with the LiDAR model and cameras");
  ensure<InputError>(fs::exists(path), "parameter ~calibration: {} does not exist", path);
  if (fs::is_directory(path)) return io::open_source(path, cfg.format, taxonomy)->calibration();
  return std::make_shared<const data::RigCalibration>(io::load_plain_rig(path).calibration);
}

/// The cameras of the config (runtime.cameras, else all of the calibration) and their topics.
std::map<std::string, CameraTopics> camera_topics(const ros::NodeHandle& pnh,
                                                  const config::PipelineConfig& cfg,
                                                  const data::RigCalibration& rig) {
  std::map<std::string, CameraTopics> out;
  for (const auto& cam : rig.cameras) {
    const auto& wanted = cfg.runtime.cameras;
    if (!wanted.empty() && std::find(wanted.begin(), wanted.end(), cam.name) == wanted.end()) {
      continue;
    }
    const bool thermal = cam.kind == SensorKind::kThermal;
    const std::string ns = param(pnh, cam.name + "_ns", camera_namespace(cam.name));
    CameraTopics t;
    t.image = thermal ? thermal_topic(ns) : color_topic(ns);
    t.info = camera_info_topic(ns, thermal);
    t.depth = cam.has_depth ? depth_topic(ns) : "";
    t.labels_gt = cfg.perception == config::PerceptionKind::kSimulated ? label_gt_topic(ns) : "";
    out.emplace(cam.name, t);
  }
  return out;
}

/// The shipped config for a node started without ~config, chosen as for `semfuse run` without
/// --config: by the ~calibration folder (a rig.yaml is not the simulator's).
std::string shipped_config_for(const std::string& calibration) {
  const config::PipelineConfig defaults;
  const bool simulated =
      !calibration.empty() && fs::is_directory(calibration) &&
      io::open_source(calibration, defaults.format, io::default_taxonomy())->simulated();
  return io::shipped_config_for(simulated).string();
}

config::PipelineConfig load_pipeline(const ros::NodeHandle& pnh) {
  const std::string file = param<std::string>(pnh, "config", "");
  const std::string perception = param<std::string>(pnh, "perception", "");
  ensure<InputError>(perception.empty() || perception == "simulated" || perception == "models",
                     "parameter ~perception: '{}' (expected simulated or models)", perception);
  config::PipelineConfig cfg;  // ~perception simulated alone: the built-in defaults (the paper's
                               // fusion weights, which the simulated error models were made for)
  if (!file.empty()) {
    cfg = config::load_pipeline_config(file);
  } else if (perception != "simulated") {
    const std::string shipped = shipped_config_for(param<std::string>(pnh, "calibration", ""));
    cfg = config::load_pipeline_config(shipped);
    cfg.perception = config::PerceptionKind::kModels;
    ROS_INFO("semfuse: no ~config: the networks of %s", shipped.c_str());
  }
  if (!perception.empty()) {
    cfg.perception = perception == "models" ? config::PerceptionKind::kModels
                                            : config::PerceptionKind::kSimulated;
  }
  const std::string models_root = param<std::string>(pnh, "models_root", "");
  if (!models_root.empty()) cfg.models.models_root = models_root;
  return cfg;
}

}  // namespace

NodeParams load_node_params(const ros::NodeHandle& pnh) {
  NodeParams p;
  p.pipeline = load_pipeline(pnh);
  const config::PipelineConfig& cfg = p.pipeline;
  p.taxonomy = cfg.taxonomy.empty() ? io::default_taxonomy() : io::load_taxonomy(cfg.taxonomy);
  p.calibration = load_calibration(param<std::string>(pnh, "calibration", ""), cfg, p.taxonomy);
  p.lidar_topic = param(pnh, "lidar_topic", kLidarTopic);
  p.cameras = camera_topics(pnh, cfg, *p.calibration);
  p.odom_topic = param<std::string>(pnh, "odom_topic", "");
  p.world_frame = param(pnh, "world_frame", kWorldFrame);
  p.base_frame = param(pnh, "base_frame", kBaseFrame);
  p.intensity_scale = param(pnh, "intensity_scale", 1.0);
  p.publish_probabilities = param(pnh, "publish_probabilities", false);
  p.map_rate_hz = param(pnh, "map_rate_hz", 1.0);
  p.diagnostics_rate_hz = param(pnh, "diagnostics_rate_hz", 1.0);
  ensure<InputError>(p.map_rate_hz >= 0 && p.diagnostics_rate_hz > 0,
                     "parameters ~map_rate_hz ({}) must be >= 0 and ~diagnostics_rate_hz ({}) > 0",
                     p.map_rate_hz, p.diagnostics_rate_hz);
  p.buffer.stale_after_s = cfg.runtime.sensor_timeout_s;
  p.buffer.max_wait_s = param(pnh, "max_wait_s", 2.0);
  p.buffer.jump_back_s = param(pnh, "time_jump_s", 1.0);
  ensure<InputError>(p.buffer.max_wait_s > 0 && p.buffer.jump_back_s > 0,
                     "parameters ~max_wait_s ({}) and ~time_jump_s ({}) must be > 0",
                     p.buffer.max_wait_s, p.buffer.jump_back_s);
  return p;
}

std::vector<std::string> describe(const NodeParams& p) {
  std::vector<std::string> lines;
  lines.push_back(fmt::format("LiDAR: {} (frame of its header)", p.lidar_topic));
  for (const auto& [name, t] : p.cameras) {
    lines.push_back(fmt::format("camera {}: {} + {}{}{}", name, t.image, t.info,
                                t.depth.empty() ? "" : ", depth " + t.depth,
                                t.labels_gt.empty() ? "" : ", GT labels " + t.labels_gt));
  }
  lines.push_back(p.odom_topic.empty()
                      ? fmt::format("trajectory: tf {} -> {}", p.world_frame, p.base_frame)
                      : fmt::format("trajectory: nav_msgs/Odometry on {}", p.odom_topic));
  lines.push_back(fmt::format("modules: {}; {} mode", p.pipeline.modules.names(),
                              p.pipeline.runtime.realtime ? "real-time" : "offline-equivalent"));
  return lines;
}

}  // namespace semfuse::ros1
