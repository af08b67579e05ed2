#include "semfuse/config/pipeline_config.hpp"

#include <fmt/format.h>

#include <cmath>
#include <limits>
#include <sstream>

#include "semfuse/config/detail/path_check.hpp"
#include "semfuse/core/error.hpp"
#include "semfuse/core/yaml_util.hpp"

namespace semfuse::config {

using namespace semfuse::yaml;  // strict YAML helpers (core/yaml_util.hpp)
namespace fs = std::filesystem;

std::string PipelineModules::names() const {
  std::vector<std::string> n;
  if (lidar_segmentation) n.emplace_back("lidar");
  if (image_segmentation) n.emplace_back("image");
  if (rgb_detection) n.emplace_back("detect");
  if (thermal_detection) n.emplace_back("thermal");
  if (cloud_fusion) n.emplace_back("cloud");
  if (image_fusion) n.emplace_back("imagefusion");
  if (map) n.emplace_back("map");
  std::string out;
  for (std::size_t i = 0; i < n.size(); ++i) out += (i ? "," : "") + n[i];
  return out.empty() ? "none" : out;
}

PipelineModules parse_modules(const std::string& list) {
  PipelineModules m{false, false, false, false, false, false, false};
  std::stringstream ss(list);
  std::string item;
  bool any = false;
  while (std::getline(ss, item, ',')) {
    item.erase(0, item.find_first_not_of(" \t"));
    item.erase(item.find_last_not_of(" \t") + 1);
    if (item.empty()) continue;
    any = true;
    if (item == "all") {
      m = PipelineModules{};
    } else if (item == "none") {
      m = PipelineModules{false, false, false, false, false, false, false};
    } else if (item == "lidar" || item == "lidar_segmentation") {
      m.lidar_segmentation = true;
    } else if (item == "image" || item == "image_segmentation") {
      m.image_segmentation = true;
    } else if (item == "detect" || item == "rgb_detection") {
      m.rgb_detection = true;
    } else if (item == "thermal" || item == "thermal_detection") {
      m.thermal_detection = true;
    } else if (item == "cloud" || item == "cloud_fusion") {
      m.cloud_fusion = true;
    } else if (item == "imagefusion" || item == "image_fusion") {
      m.image_fusion = true;
    } else if (item == "map") {
      m.map = true;
    } else {
      fail<InputError>(
          "unknown module '{}' (expected a comma-separated list of lidar, image, detect, thermal, "
          "cloud, imagefusion, map, or all / none)",
          item);
    }
  }
  ensure<InputError>(any, "empty module list (expected e.g. 'all' or 'lidar,cloud,map')");
  return m;
}

namespace {

struct Reader {
  const std::string& src;

  void keys(const YAML::Node& n, std::initializer_list<std::string_view> allowed,
            std::string_view ctx) const {
    if (!n.IsDefined() || n.IsNull()) return;
    ensure<InputError>(n.IsMap(), "{}: '{}' must be a map", where(src, n), ctx);
    check_keys(n, allowed, src, ctx);
  }
  void flag(const YAML::Node& n, std::string_view key, bool& v) const {
    if (n.IsDefined() && !n.IsNull()) v = optional<bool>(n, key, src, "true or false", v);
  }
  void text(const YAML::Node& n, std::string_view key, std::string& v) const {
    if (n.IsDefined() && !n.IsNull()) v = optional<std::string>(n, key, src, "a string", v);
  }
  /// A path field: text() checked for lengths the filesystem refuses (file, line and key named).
  void path(const YAML::Node& n, std::string_view key, std::string& v) const {
    if (!n.IsDefined() || n.IsNull()) return;
    const YAML::Node x = n[std::string(key)];
    if (!x.IsDefined() || x.IsNull()) return;
    v = as<std::string>(x, src, key, "a path");
    detail::check_config_path(v, where(src, x), key);
  }
  template <typename T>
  void num(const YAML::Node& n, std::string_view key, T& v, T lo, T hi) const {
    if (n.IsDefined() && !n.IsNull()) v = optional_in_range<T>(n, key, src, v, lo, hi);
  }
  template <typename E>
  void choice(const YAML::Node& n, std::string_view key,
              std::initializer_list<std::pair<const char*, E>> options, E& v) const {
    if (!n.IsDefined() || n.IsNull()) return;
    const YAML::Node x = n[std::string(key)];
    if (!x.IsDefined() || x.IsNull()) return;
    const auto s = as<std::string>(x, src, key, "a string");
    std::string names;
    for (const auto& [name, value] : options) {
      if (s == name) {
        v = value;
        return;
      }
      names += (names.empty() ? "" : ", ") + std::string(name);
    }
    fail<InputError>("{}: field '{}' = '{}' is not one of: {}", where(src, x), key, s, names);
  }
};

std::string resolve(const std::string& p, const fs::path& base) {
  if (p.empty()) return p;
  const fs::path path(p);
  if (path.is_absolute() || base.empty()) return p;
  std::error_code ec;  // e.g. ENAMETOOLONG for base / path: then the path is returned as it is
  if (fs::exists(base / path, ec)) return (base / path).lexically_normal().string();
  // Shipped configs name manifests relative to the repository (models/...).
  const fs::path repo = fs::path(SEMFUSE_SOURCE_DIR);
  if (fs::exists(repo / path, ec)) return (repo / path).lexically_normal().string();
  return (base / path).lexically_normal().string();
}

// One reader per section of the pipeline config; each fills the defaults it is given.

void read_models(const Reader& r, const YAML::Node& n, const fs::path& base_dir, ModelsConfig& m) {
  r.keys(n,
         {"models_root", "lidar_segmenter", "image_segmenter", "rgb_detector", "thermal_detector",
          "threads"},
         "models");
  r.path(n, "models_root", m.models_root);
  r.path(n, "lidar_segmenter", m.lidar_segmenter);
  r.path(n, "image_segmenter", m.image_segmenter);
  r.path(n, "rgb_detector", m.rgb_detector);
  r.path(n, "thermal_detector", m.thermal_detector);
  r.num(n, "threads", m.threads, 1, 64);
  for (std::string* p :
       {&m.lidar_segmenter, &m.image_segmenter, &m.rgb_detector, &m.thermal_detector}) {
    *p = resolve(*p, base_dir);
  }
  if (!m.models_root.empty()) m.models_root = resolve(m.models_root, base_dir);
}

void read_modules(const Reader& r, const YAML::Node& n, PipelineModules& m) {
  r.keys(n,
         {"lidar_segmentation", "image_segmentation", "rgb_detection", "thermal_detection",
          "cloud_fusion", "image_fusion", "map"},
         "modules");
  r.flag(n, "lidar_segmentation", m.lidar_segmentation);
  r.flag(n, "image_segmentation", m.image_segmentation);
  r.flag(n, "rgb_detection", m.rgb_detection);
  r.flag(n, "thermal_detection", m.thermal_detection);
  r.flag(n, "cloud_fusion", m.cloud_fusion);
  r.flag(n, "image_fusion", m.image_fusion);
  r.flag(n, "map", m.map);
}

void read_runtime(const Reader& r, const YAML::Node& n, RuntimeConfig& t) {
  r.keys(n,
         {"realtime", "realtime_speed", "queue_capacity", "realtime_queue_capacity", "threads",
          "stage_threads", "image_tolerance_s", "sensor_timeout_s", "cameras", "max_scans"},
         "runtime");
  r.flag(n, "realtime", t.realtime);
  r.num(n, "realtime_speed", t.realtime_speed, 0.01, 100.0);
  r.num(n, "queue_capacity", t.queue_capacity, 1, 1024);
  r.num(n, "realtime_queue_capacity", t.realtime_queue_capacity, 1, 1024);
  r.num(n, "threads", t.threads, 1, 64);
  r.num(n, "stage_threads", t.stage_threads, 1, 64);
  r.num(n, "image_tolerance_s", t.image_tolerance_s, 0.0, 10.0);
  r.num(n, "sensor_timeout_s", t.sensor_timeout_s, 0.01, 3600.0);
  r.num(n, "max_scans", t.max_scans, 0, std::numeric_limits<int>::max());
  if (const YAML::Node cams = n["cameras"]) {
    ensure<InputError>(cams.IsSequence(), "{}: field 'cameras' must be a list of camera names",
                       where(r.src, cams));
    for (const auto& cam : cams) {
      t.cameras.push_back(as<std::string>(cam, r.src, "cameras", "a camera name"));
    }
  }
}

void read_cloud_fusion(const Reader& r, const YAML::Node& n, fusion::CloudFusionConfig& f) {
  r.keys(n,
         {"w_img",
          "class_w_img",
          "pooling",
          "camera_combination",
          "fuse_detections",
          "foreground_clustering",
          "foreground_quantile",
          "depth_gap_m",
          "ground_test",
          "ground_margin_m",
          "occlusion",
          "occlusion_cell_px",
          "occlusion_tolerance_m",
          "occlusion_tolerance_fraction",
          "min_range_m",
          "max_range_m",
          "min_depth_m",
          "motion_compensation",
          "time_bins_per_scan",
          "validate_probabilities"},
         "cloud_fusion");
  r.num(n, "w_img", f.w_img, 0.f, 1.f);
  if (const YAML::Node m = n["class_w_img"]; m && !m.IsNull()) {
    ensure<InputError>(m.IsMap(),
                       "{}: cloud_fusion.class_w_img must be a map class name -> image weight",
                       where(r.src, m));
    f.class_w_img.clear();
    for (const auto& kv : m) {
      const std::string name = as<std::string>(kv.first, r.src, "class_w_img", "a class name");
      const float w = as<float>(kv.second, r.src, "class_w_img", "a number");
      ensure<InputError>(std::isfinite(w) && w >= 0.f && w <= 1.f,
                         "{}: cloud_fusion.class_w_img.{} must be in [0, 1], got {}",
                         where(r.src, kv.second), name, w);
      f.class_w_img.emplace_back(name, w);
    }
  }
  r.choice<fusion::Pooling>(
      n, "pooling",
      {{"linear", fusion::Pooling::kLinear}, {"log_linear", fusion::Pooling::kLogLinear}},
      f.pooling);
  r.choice<fusion::CameraCombination>(n, "camera_combination",
                                      {{"mean", fusion::CameraCombination::kMean},
                                       {"sequential", fusion::CameraCombination::kSequential}},
                                      f.camera_combination);
  r.flag(n, "fuse_detections", f.fuse_detections);
  r.flag(n, "foreground_clustering", f.foreground_clustering);
  r.num(n, "foreground_quantile", f.foreground_quantile, 0.f, 1.f);
  r.num(n, "depth_gap_m", f.depth_gap_m, 0.01f, 100.f);
  r.flag(n, "ground_test", f.ground_test);
  r.num(n, "ground_margin_m", f.ground_margin_m, 0.f, 10.f);
  r.flag(n, "occlusion", f.occlusion);
  r.num(n, "occlusion_cell_px", f.occlusion_cell_px, 1, 256);
  r.num(n, "occlusion_tolerance_m", f.occlusion_tolerance_m, 0.f, 100.f);
  r.num(n, "occlusion_tolerance_fraction", f.occlusion_tolerance_fraction, 0.f, 1.f);
  r.num(n, "min_range_m", f.min_range_m, 0.f, 1000.f);
  r.num(n, "max_range_m", f.max_range_m, 0.f, 10000.f);
  r.num(n, "min_depth_m", f.min_depth_m, 0.f, 100.f);
  r.flag(n, "motion_compensation", f.motion_compensation);
  r.num(n, "time_bins_per_scan", f.time_bins_per_scan, 1, 65535);
  r.flag(n, "validate_probabilities", f.validate_probabilities);
  ensure<InputError>(f.min_range_m < f.max_range_m,
                     "{}: cloud_fusion.min_range_m must be below max_range_m", where(r.src, n));
}

void read_image_fusion(const Reader& r, const YAML::Node& n, fusion::ImageFusionConfig& f) {
  r.keys(n,
         {"temporal_smoothing", "warp", "max_time_gap_s", "min_depth_m", "max_depth_m",
          "depth_consistency_rel", "warp_invalid_depth_at_infinity", "detection_fusion",
          "foreground_clustering", "foreground_quantile", "depth_gap_m", "storage",
          "output_probabilities"},
         "image_fusion");
  r.flag(n, "temporal_smoothing", f.temporal_smoothing);
  r.choice<fusion::WarpMode>(
      n, "warp", {{"none", fusion::WarpMode::kNone}, {"depth", fusion::WarpMode::kDepth}}, f.warp);
  double gap_s = to_seconds(f.max_time_gap_ns);
  r.num(n, "max_time_gap_s", gap_s, 0.0, 3600.0);
  f.max_time_gap_ns = from_seconds(gap_s);
  r.num(n, "min_depth_m", f.min_depth_m, 0.f, 1000.f);
  r.num(n, "max_depth_m", f.max_depth_m, 0.f, 10000.f);
  r.num(n, "depth_consistency_rel", f.depth_consistency_rel, 0.f, 10.f);
  r.flag(n, "warp_invalid_depth_at_infinity", f.warp_invalid_depth_at_infinity);
  r.flag(n, "detection_fusion", f.detection_fusion);
  r.flag(n, "foreground_clustering", f.foreground_clustering);
  r.num(n, "foreground_quantile", f.foreground_quantile, 0.f, 1.f);
  r.num(n, "depth_gap_m", f.depth_gap_m, 0.01f, 100.f);
  r.flag(n, "output_probabilities", f.output_probabilities);
  r.choice<fusion::ImageStateStorage>(n, "storage",
                                      {{"uint8", fusion::ImageStateStorage::kUint8},
                                       {"uint16", fusion::ImageStateStorage::kUint16},
                                       {"float32", fusion::ImageStateStorage::kFloat32}},
                                      f.storage);
  ensure<InputError>(f.min_depth_m < f.max_depth_m,
                     "{}: image_fusion.min_depth_m must be below max_depth_m", where(r.src, n));
}

void read_observation_weight(const Reader& r, const YAML::Node& n, map::ObservationWeighting& w) {
  r.keys(n, {"enabled", "full_range_m", "range_exponent", "without_camera", "min_weight"},
         "map.observation_weight");
  r.flag(n, "enabled", w.enabled);
  r.num(n, "full_range_m", w.full_range_m, 0.01f, 1e4f);
  r.num(n, "range_exponent", w.range_exponent, 0.f, 8.f);
  r.num(n, "without_camera", w.without_camera, 1e-3f, 1.f);
  r.num(n, "min_weight", w.min_weight, 1e-3f, 1.f);
}

void read_map(const Reader& r, const YAML::Node& n, map::MapConfig& m,
              map::ObservationWeighting& w) {
  r.keys(n,
         {"voxel_size_m", "mode", "window_scans", "window_seconds", "outside_horizon", "clamp",
          "clamp_min_probability", "observation_weight"},
         "map");
  if (const YAML::Node ow = n["observation_weight"]) read_observation_weight(r, ow, w);
  r.num(n, "voxel_size_m", m.voxel_size_m, 0.01f, 100.f);
  r.choice<map::HorizonMode>(n, "mode",
                             {{"infinite", map::HorizonMode::infinite},
                              {"window", map::HorizonMode::window},
                              {"both", map::HorizonMode::both}},
                             m.mode);
  r.num(n, "window_scans", m.window_scans, 1u, 255u);
  r.num(n, "window_seconds", m.window_seconds, 0.0, 1e6);
  r.choice<map::OutsideHorizon>(
      n, "outside_horizon",
      {{"free", map::OutsideHorizon::free}, {"report_empty", map::OutsideHorizon::report_empty}},
      m.outside_horizon);
  r.flag(n, "clamp", m.clamp);
  r.num(n, "clamp_min_probability", m.clamp_min_probability, 1e-9f, 0.5f);
}

void read_output(const Reader& r, const YAML::Node& n, OutputConfig& o) {
  r.keys(
      n,
      {"clouds", "clouds_every", "cloud_probabilities", "images", "images_every", "map", "report"},
      "output");
  r.flag(n, "clouds", o.clouds);
  r.num(n, "clouds_every", o.clouds_every, 1, 1'000'000);
  r.flag(n, "cloud_probabilities", o.cloud_probabilities);
  r.flag(n, "images", o.images);
  r.num(n, "images_every", o.images_every, 1, 1'000'000);
  r.flag(n, "map", o.map);
  r.flag(n, "report", o.report);
}

void read_eval(const Reader& r, const YAML::Node& n, EvalConfig& e) {
  r.keys(n, {"enabled", "flip_pixel_stride", "image_every"}, "eval");
  r.flag(n, "enabled", e.enabled);
  r.num(n, "flip_pixel_stride", e.flip_pixel_stride, 1, 64);
  r.num(n, "image_every", e.image_every, 1, 1'000'000);
}

}  // namespace

namespace {

/// How many `base:` files a config may stand on (a longer chain is a cycle).
constexpr int kMaxBaseDepth = 8;

PipelineConfig load_at_depth(const fs::path& path, int depth);

PipelineConfig parse_pipeline_config_checked(const std::string& text, const std::string& source,
                                             const fs::path& base_dir, int depth) {
  const YamlDocument doc = parse_yaml(text, source);
  const YAML::Node& root = doc.root;
  PipelineConfig c;
  c.source = source;
  if (!root.IsDefined() || root.IsNull()) return c;
  const Reader r{doc.source};
  ensure<InputError>(root.IsMap(), "{}: a pipeline config is a map of sections", source);
  check_keys(root,
             {"base", "taxonomy", "format", "perception", "sim_perception", "models", "modules",
              "runtime", "cloud_fusion", "image_fusion", "map", "output", "eval"},
             doc.source, "pipeline config");
  if (const YAML::Node n = root["base"]) {  // the fields below are read on top of the base's
    std::string base;
    r.path(root, "base", base);
    ensure<InputError>(!base.empty(), "{}: field 'base' is empty", where(doc.source, n));
    ensure<InputError>(depth < kMaxBaseDepth,
                       "{}: field 'base' = '{}': more than {} configs deep (a cycle?)",
                       where(doc.source, n), base, kMaxBaseDepth);
    const fs::path file = resolve(base, base_dir);
    ensure<InputError>(fs::is_regular_file(file), "{}: field 'base' = '{}': no such file {}",
                       where(doc.source, n), base, file.string());
    c = load_at_depth(file, depth + 1);
    c.source = source;
  }
  r.path(root, "taxonomy", c.taxonomy);
  c.taxonomy = resolve(c.taxonomy, base_dir);
  r.text(root, "format", c.format);
  if (!c.format.empty()) {
    ensure<InputError>(c.format == "semfuse" || c.format == "kitti-object" ||
                           c.format == "kitti-odometry" || c.format == "semantic-kitti",
                       "{}: field 'format' = '{}' is not one of: semfuse, kitti-object, "
                       "kitti-odometry, semantic-kitti",
                       where(doc.source, root["format"]), c.format);
  }
  r.choice<PerceptionKind>(
      root, "perception",
      {{"simulated", PerceptionKind::kSimulated}, {"models", PerceptionKind::kModels}},
      c.perception);
  r.path(root, "sim_perception", c.sim_perception_config);
  c.sim_perception_config = resolve(c.sim_perception_config, base_dir);

  if (const YAML::Node n = root["models"]) read_models(r, n, base_dir, c.models);
  if (const YAML::Node n = root["modules"]) read_modules(r, n, c.modules);
  if (const YAML::Node n = root["runtime"]) read_runtime(r, n, c.runtime);
  if (const YAML::Node n = root["cloud_fusion"]) read_cloud_fusion(r, n, c.cloud_fusion);
  if (const YAML::Node n = root["image_fusion"]) read_image_fusion(r, n, c.image_fusion);
  if (const YAML::Node n = root["map"]) read_map(r, n, c.map, c.map_weighting);
  if (const YAML::Node n = root["output"]) read_output(r, n, c.output);
  if (const YAML::Node n = root["eval"]) read_eval(r, n, c.eval);
  return c;
}

PipelineConfig parse_at_depth(const std::string& text, const std::string& source,
                              const fs::path& base_dir, int depth) {
  return with_yaml_errors(
      source, [&] { return parse_pipeline_config_checked(text, source, base_dir, depth); });
}

PipelineConfig load_at_depth(const fs::path& path, int depth) {
  const std::string text = read_text_file(path);
  // A bare file name ("my.yaml") lives in the working folder: its paths resolve like those of any
  // other file (an empty base would leave them unresolved, without the repository fallback).
  const fs::path dir = path.parent_path().empty() ? fs::path(".") : path.parent_path();
  return parse_at_depth(text, path.string(), dir, depth);
}

}  // namespace

PipelineConfig parse_pipeline_config(const std::string& text, const std::string& source,
                                     const fs::path& base_dir) {
  return parse_at_depth(text, source, base_dir, 0);
}

PipelineConfig load_pipeline_config(const fs::path& path) { return load_at_depth(path, 0); }

}  // namespace semfuse::config
