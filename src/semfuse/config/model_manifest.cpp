#include "semfuse/config/model_manifest.hpp"

#include <cmath>
#include <cstdlib>
#include <fstream>
#include <numbers>

#include "semfuse/config/detail/path_check.hpp"
#include "semfuse/core/lidar_model.hpp"
#include "semfuse/core/yaml_util.hpp"
#include "semfuse/io/taxonomy_yaml.hpp"

namespace semfuse::config {

using namespace semfuse::yaml;  // strict YAML helpers (core/yaml_util.hpp)

namespace fs = std::filesystem;
using namespace semfuse::perception;

namespace {

constexpr double kDegToRad = std::numbers::pi / 180.0;

struct Ctx {
  std::string source;  // manifest path
  fs::path manifest_dir;
  fs::path models_root;
};

template <std::size_t N>
std::array<float, N> float_array(const YAML::Node& map, const char* key, const Ctx& c,
                                 std::array<float, N> fallback) {
  const YAML::Node n = map[key];
  if (!n.IsDefined() || n.IsNull()) return fallback;
  ensure<InputError>(n.IsSequence() && n.size() == N, "{}: field '{}' must be a list of {} numbers",
                     where(c.source, n), key, N);
  std::array<float, N> out{};
  for (std::size_t i = 0; i < N; ++i) {
    out[i] = as<float>(n[i], c.source, key, "a number");
    ensure<InputError>(std::isfinite(out[i]), "{}: field '{}': value {} is not a finite number",
                       where(c.source, n[i]), key, out[i]);
  }
  return out;
}

/// Normalisation divides by std: every value must be > 0 (0 divides by zero later).
template <std::size_t N>
void check_positive(const std::array<float, N>& v, const YAML::Node& parent, const char* field,
                    const Ctx& c) {
  for (float x : v) {
    ensure<InputError>(x > 0.f, "{}: field '{}': values must be > 0, got {}",
                       where(c.source, parent), field, x);
  }
}

fs::path model_file(const YAML::Node& files, const char* key, const Ctx& c, bool needed) {
  const YAML::Node n = files[key];
  if (!needed && (!n.IsDefined() || n.IsNull())) return {};
  const std::string rel = required<std::string>(
      files, key, c.source, "a path relative to the manifest or the models root");
  detail::check_config_path(rel, where(c.source, n), std::string("files.") + key);
  std::error_code ec;
  // A model shipped beside its manifest (models/NAME/NAME.yaml + NAME.onnx) is found there.
  if (const fs::path beside = c.manifest_dir / rel;
      !fs::path(rel).is_absolute() && fs::is_regular_file(beside, ec)) {
    return beside;
  }
  fs::path p = fs::path(rel).is_absolute() ? fs::path(rel) : c.models_root / rel;
  if (fs::is_regular_file(p, ec)) return p;
  // Exports made from the shared weights (scripts/export_*.py, run by the build) live under the
  // generated-models root.
  const fs::path g = generated_models_root() / rel;
  ensure<InputError>(
      !fs::path(rel).is_absolute() && fs::is_regular_file(g, ec),
      "{}: field 'files.{}': model file not found, tried '{}' (beside the manifest), "
      "'{}' (models root '{}': set --models-root or $SEMFUSE_MODELS_ROOT) and "
      "'{}' (generated models)",
      where(c.source, n), key, (c.manifest_dir / rel).string(), p.string(), c.models_root.string(),
      g.string());
  return g;
}

ModelFiles parse_files(const YAML::Node& root, const Ctx& c, const std::string& name) {
  const std::string fmt_s = required<std::string>(root, "format", c.source, "onnx|darknet|torch7");
  ModelFiles f;
  f.manifest = c.source;
  f.name = name;
  if (fmt_s == "onnx")
    f.format = ModelFormat::kOnnx;
  else if (fmt_s == "darknet")
    f.format = ModelFormat::kDarknet;
  else if (fmt_s == "torch7")
    f.format = ModelFormat::kTorch7;
  else
    fail<InputError>("{}: field 'format' = '{}' must be onnx, darknet or torch7",
                     where(c.source, root["format"]), fmt_s);
  const YAML::Node files = root["files"];
  ensure<InputError>(files.IsDefined() && files.IsMap(), "{}: missing map 'files' (model, config)",
                     where(c.source, root));
  check_keys(files, {"model", "config"}, c.source, "files");
  f.model = model_file(files, "model", c, true);
  f.config = model_file(files, "config", c, f.format == ModelFormat::kDarknet);
  return f;
}

ImageInputSpec parse_input(const YAML::Node& root, const Ctx& c) {
  const YAML::Node in = root["input"];
  ensure<InputError>(in.IsDefined() && in.IsMap(), "{}: missing map 'input'",
                     where(c.source, root));
  check_keys(in,
             {"width", "height", "channel_order", "scale", "mean", "std", "resize", "pad_value"},
             c.source, "input");
  ImageInputSpec s;
  s.width = required<int>(in, "width", c.source, "an integer (px)");
  s.height = required<int>(in, "height", c.source, "an integer (px)");
  ensure<InputError>(s.width > 0 && s.height > 0 && s.width <= 8192 && s.height <= 8192,
                     "{}: input size {}x{} must be within 1..8192", where(c.source, in), s.width,
                     s.height);
  const std::string order = optional<std::string>(in, "channel_order", c.source, "rgb|bgr", "rgb");
  ensure<InputError>(order == "rgb" || order == "bgr",
                     "{}: field 'input.channel_order' = '{}' must be rgb or bgr",
                     where(c.source, in), order);
  s.channel_order = order == "rgb" ? ChannelOrder::kRgb : ChannelOrder::kBgr;
  s.scale = optional<double>(in, "scale", c.source, "a number", 1.0 / 255.0);
  ensure<InputError>(std::isfinite(s.scale) && s.scale > 0,
                     "{}: field 'input.scale' = {} (expected a positive number)",
                     where(c.source, in), s.scale);
  s.mean = float_array<3>(in, "mean", c, s.mean);
  s.std = float_array<3>(in, "std", c, s.std);
  check_positive(s.std, in, "input.std", c);
  const std::string resize =
      optional<std::string>(in, "resize", c.source, "stretch|letterbox", "stretch");
  ensure<InputError>(resize == "stretch" || resize == "letterbox",
                     "{}: field 'input.resize' = '{}' must be stretch or letterbox",
                     where(c.source, in), resize);
  s.resize = resize == "stretch" ? ResizeMode::kStretch : ResizeMode::kLetterbox;
  s.pad_value = optional<float>(in, "pad_value", c.source, "a number", s.pad_value);
  return s;
}

std::vector<std::string> read_names_file(const fs::path& p, const Ctx& c, const YAML::Node& n) {
  std::ifstream in(p);
  ensure<InputError>(in.good(), "{}: field 'classes.names_file': cannot read '{}'",
                     where(c.source, n), p.string());
  std::vector<std::string> names;
  std::string line;
  while (std::getline(in, line)) {
    while (!line.empty() && (line.back() == '\r' || line.back() == ' ')) line.pop_back();
    if (!line.empty()) names.push_back(line);
  }
  return names;
}

struct Classes {
  std::vector<std::string> names;
  LabelMapping mapping;
};

/// classes: {mapping: FILE | {native_classes, mapping}, names_file: FILE (checked), ...}
Classes parse_classes(const YAML::Node& root, const Ctx& c, const Taxonomy& taxonomy) {
  const YAML::Node cl = root["classes"];
  ensure<InputError>(cl.IsDefined() && cl.IsMap(),
                     "{}: missing map 'classes' (mapping, optional names_file)",
                     where(c.source, root));
  check_keys(cl, {"mapping", "names_file"}, c.source, "classes");
  const YAML::Node m = cl["mapping"];
  ensure<InputError>(m.IsDefined(), "{}: missing field 'classes.mapping' (a mapping file or map)",
                     where(c.source, cl));
  Classes out;
  if (m.IsScalar()) {
    detail::check_config_path(m.Scalar(), where(c.source, m), "classes.mapping");
    const fs::path p = c.manifest_dir / m.as<std::string>();
    std::error_code ec;
    ensure<InputError>(fs::is_regular_file(p, ec),
                       "{}: field 'classes.mapping': label-mapping file not found, tried '{}'",
                       where(c.source, m), p.string());
    out.mapping = io::load_label_mapping(p, taxonomy);
  } else {
    out.mapping = io::label_mapping_from_node(m, c.source, taxonomy);
  }
  out.names = out.mapping.native_names();
  const YAML::Node nf = cl["names_file"];
  if (nf.IsDefined() && !nf.IsNull()) {
    const std::string rel = as<std::string>(nf, c.source, "names_file", "a path");
    detail::check_config_path(rel, where(c.source, nf), "classes.names_file");
    const fs::path p = c.models_root / rel;
    std::error_code ec;
    ensure<InputError>(fs::is_regular_file(p, ec),
                       "{}: field 'classes.names_file': file not found, tried '{}'",
                       where(c.source, nf), p.string());
    const std::vector<std::string> file_names = read_names_file(p, c, nf);
    ensure<InputError>(file_names.size() == out.names.size(),
                       "{}: field 'classes.names_file': '{}' lists {} classes, the mapping {}",
                       where(c.source, nf), p.string(), file_names.size(), out.names.size());
    for (std::size_t i = 0; i < file_names.size(); ++i) {
      ensure<InputError>(file_names[i] == out.names[i],
                         "{}: field 'classes.names_file': class {} is '{}' in '{}' but '{}' in "
                         "the mapping",
                         where(c.source, nf), i, file_names[i], p.string(), out.names[i]);
    }
  }
  return out;
}

DetectorHead parse_head(const YAML::Node& d, const Ctx& c) {
  const std::string h = required<std::string>(
      d, "head", c.source, "yolo_darknet|yolo_fastestv2|nanodet|ssd|boxes_scores");
  if (h == "yolo_darknet") return DetectorHead::kYoloDarknet;
  if (h == "yolo_fastestv2") return DetectorHead::kYoloFastestV2;
  if (h == "nanodet") return DetectorHead::kNanoDet;
  if (h == "ssd") return DetectorHead::kSsd;
  if (h == "boxes_scores") return DetectorHead::kBoxesScores;
  fail<InputError>(
      "{}: field 'detector.head' = '{}' must be yolo_darknet, yolo_fastestv2, nanodet, ssd or "
      "boxes_scores",
      where(c.source, d["head"]), h);
}

void parse_detector(const YAML::Node& root, const Ctx& c, DetectorConfig* cfg) {
  const YAML::Node d = root["detector"];
  ensure<InputError>(d.IsDefined() && d.IsMap(), "{}: missing map 'detector' (head, thresholds)",
                     where(c.source, root));
  check_keys(d,
             {"head", "score_threshold", "nms_iou_threshold", "max_detections", "min_box_side_px",
              "anchors", "strides", "reg_max", "background_class", "adapt_input_to_aspect",
              "tile_wide_images", "tile_min_aspect_ratio", "tile_overlap", "max_tiles"},
             c.source, "detector");
  cfg->head = parse_head(d, c);
  cfg->score_threshold =
      optional_in_range<float>(d, "score_threshold", c.source, 0.3f, 1e-4f, 0.999f);
  cfg->nms_iou_threshold =
      optional_in_range<float>(d, "nms_iou_threshold", c.source, 0.45f, 0.01f, 1.f);
  cfg->max_detections = optional_in_range<int>(d, "max_detections", c.source, 200, 1, 100000);
  cfg->min_box_side_px = optional_in_range<float>(d, "min_box_side_px", c.source, 2.f, 0.f, 1e4f);
  cfg->reg_max = optional_in_range<int>(d, "reg_max", c.source, 7, 1, 64);
  cfg->background_class = optional_in_range<int>(d, "background_class", c.source, -1, -1, 100000);
  cfg->adapt_input_to_aspect =
      optional<bool>(d, "adapt_input_to_aspect", c.source, "true or false", false);
  cfg->tile_wide_images = optional<bool>(d, "tile_wide_images", c.source, "true or false", true);
  cfg->tile_min_aspect_ratio =
      optional_in_range<float>(d, "tile_min_aspect_ratio", c.source, 1.5f, 1.f, 100.f);
  cfg->tile_overlap = optional_in_range<float>(d, "tile_overlap", c.source, 0.2f, 0.f, 0.9f);
  cfg->max_tiles = optional_in_range<int>(d, "max_tiles", c.source, 4, 1, 64);
  if (const YAML::Node s = d["strides"]; s.IsDefined()) {
    ensure<InputError>(s.IsSequence() && s.size() > 0,
                       "{}: field 'detector.strides' must be a list of integers",
                       where(c.source, s));
    cfg->strides.clear();
    for (const YAML::Node& v : s)
      cfg->strides.push_back(as<int>(v, c.source, "strides", "an integer"));
  }
  // anchors: [{stride: 16, sizes_px: [[w, h], ...]}, ...]
  if (const YAML::Node a = d["anchors"]; a.IsDefined()) {
    ensure<InputError>(a.IsSequence(),
                       "{}: field 'detector.anchors' must be a list of {{stride, sizes_px}}",
                       where(c.source, a));
    for (const YAML::Node& level : a) {
      check_keys(level, {"stride", "sizes_px"}, c.source, "detector.anchors[]");
      AnchorLevel l;
      l.stride = required<int>(level, "stride", c.source, "an integer");
      const YAML::Node sizes = level["sizes_px"];
      ensure<InputError>(is_list(sizes) && sizes.size() > 0,
                         "{}: field 'sizes_px' must be a list of [w, h]", where(c.source, level));
      for (const YAML::Node& wh : sizes) {
        ensure<InputError>(wh.IsSequence() && wh.size() == 2,
                           "{}: each anchor in 'sizes_px' must be [w, h]", where(c.source, wh));
        l.anchors_px.push_back({as<float>(wh[0], c.source, "sizes_px", "a number"),
                                as<float>(wh[1], c.source, "sizes_px", "a number")});
      }
      cfg->anchor_levels.push_back(std::move(l));
    }
  }
}

void parse_image_segmenter(const YAML::Node& root, const Ctx& c, ImageSegmenterConfig* cfg) {
  const YAML::Node s = root["segmenter"];
  if (!s.IsDefined()) return;
  check_keys(s, {"outputs", "output_width_px", "match_color_statistics"}, c.source, "segmenter");
  const std::string outputs =
      optional<std::string>(s, "outputs", c.source, "logits|probabilities", "logits");
  ensure<InputError>(outputs == "logits" || outputs == "probabilities",
                     "{}: field 'segmenter.outputs' = '{}' must be logits or probabilities",
                     where(c.source, s), outputs);
  cfg->outputs_are_probabilities = outputs == "probabilities";
  cfg->output_width_px = optional_in_range<int>(s, "output_width_px", c.source, 0, 0, 16384);
  if (const YAML::Node m = s["match_color_statistics"]; m.IsDefined() && !m.IsNull()) {
    check_keys(m, {"mean_rgb", "std_rgb"}, c.source, "segmenter.match_color_statistics");
    cfg->match_color_statistics = true;
    cfg->target_statistics.mean_rgb = float_array<3>(m, "mean_rgb", c, {0.f, 0.f, 0.f});
    cfg->target_statistics.std_rgb = float_array<3>(m, "std_rgb", c, {1.f, 1.f, 1.f});
    check_positive(cfg->target_statistics.std_rgb, m, "segmenter.match_color_statistics.std_rgb",
                   c);
  }
}

/// input: the range image size, encoding and normalisation.
void parse_lidar_input(const YAML::Node& root, const Ctx& c, ModelManifest* out) {
  LidarSegmenterConfig& cfg = out->lidar_segmenter;
  const YAML::Node in = root["input"];
  ensure<InputError>(in.IsDefined() && in.IsMap(),
                     "{}: missing map 'input' (height, width, mean, std)", where(c.source, root));
  check_keys(in, {"height", "width", "mean", "std", "intensity_scale", "encoding"}, c.source,
             "input");
  const std::string enc =
      optional<std::string>(in, "encoding", c.source, "range5|mininet11", "range5");
  ensure<InputError>(enc == "range5" || enc == "mininet11",
                     "{}: field 'input.encoding' = '{}' must be range5 or mininet11",
                     where(c.source, in), enc);
  cfg.input_encoding =
      enc == "range5" ? LidarInputEncoding::kRange5 : LidarInputEncoding::kMiniNet11;
  out->lidar_input_height = required<int>(in, "height", c.source, "an integer (rows)");
  out->lidar_input_width = required<int>(in, "width", c.source, "an integer (columns)");
  ensure<InputError>(out->lidar_input_height > 0 && out->lidar_input_width > 0,
                     "{}: input size must be positive", where(c.source, in));
  cfg.mean = float_array<5>(in, "mean", c, cfg.mean);
  cfg.std = float_array<5>(in, "std", c, cfg.std);
  check_positive(cfg.std, in, "input.std", c);
  cfg.intensity_scale = optional<float>(in, "intensity_scale", c.source, "a number", 1.f);
  cfg.projection.height = out->lidar_input_height;
  cfg.projection.width = out->lidar_input_width;
}

RangeRowMode parse_row_mode(const YAML::Node& p, const Ctx& c) {
  const std::string mode = optional<std::string>(
      p, "row_mode", c.source, "uniform_elevation|beam_table|ring", "uniform_elevation");
  if (mode == "uniform_elevation") return RangeRowMode::kUniformElevation;
  if (mode == "beam_table") return RangeRowMode::kBeamTable;
  if (mode == "ring") return RangeRowMode::kRingField;
  fail<InputError>(
      "{}: field 'projection.row_mode' = '{}' must be uniform_elevation, beam_table or ring",
      where(c.source, p), mode);
}

/// projection: how the scans were projected in training (rows, azimuth span, ranges).
void parse_lidar_projection(const YAML::Node& p, const Ctx& c, ModelManifest* out) {
  LidarSegmenterConfig& cfg = out->lidar_segmenter;
  check_keys(p,
             {"row_mode", "fov_up_deg", "fov_down_deg", "lidar", "ring_stride", "azimuth_left_deg",
              "azimuth_right_deg", "min_range_m", "max_range_m", "trained_lidar"},
             c.source, "projection");
  if (const YAML::Node t = p["trained_lidar"]; t.IsDefined()) {
    cfg.trained_lidar =
        LidarModel::preset(as<std::string>(t, c.source, "trained_lidar", "a LiDAR preset name"))
            .name;
  }
  out->lidar_projection_given = true;
  RangeProjectionConfig& pr = cfg.projection;
  pr.row_mode = parse_row_mode(p, c);
  pr.fov_up_rad = optional<double>(p, "fov_up_deg", c.source, "degrees", 3.0) * kDegToRad;
  pr.fov_down_rad = optional<double>(p, "fov_down_deg", c.source, "degrees", -25.0) * kDegToRad;
  if (const YAML::Node l = p["lidar"]; l.IsDefined()) {
    pr.beam_elevation_rad =
        LidarModel::preset(as<std::string>(l, c.source, "lidar", "a preset name"))
            .beam_elevation_rad;
  }
  pr.ring_stride = optional_in_range<int>(p, "ring_stride", c.source, 1, 1, 64);
  pr.azimuth_left_rad =
      optional<double>(p, "azimuth_left_deg", c.source, "degrees", 180.0) * kDegToRad;
  pr.azimuth_right_rad =
      optional<double>(p, "azimuth_right_deg", c.source, "degrees", -180.0) * kDegToRad;
  pr.min_range_m = optional<double>(p, "min_range_m", c.source, "metres", pr.min_range_m);
  pr.max_range_m = optional<double>(p, "max_range_m", c.source, "metres", pr.max_range_m);
}

/// segmenter: the output kind and the back-projection of pixels to points.
void parse_lidar_segmenter(const YAML::Node& s, const Ctx& c, LidarSegmenterConfig& cfg) {
  check_keys(s, {"outputs", "back_projection", "knn_k", "knn_window", "knn_cutoff_m"}, c.source,
             "segmenter");
  const std::string outputs =
      optional<std::string>(s, "outputs", c.source, "logits|probabilities", "logits");
  ensure<InputError>(outputs == "logits" || outputs == "probabilities",
                     "{}: field 'segmenter.outputs' = '{}' must be logits or probabilities",
                     where(c.source, s), outputs);
  cfg.outputs_are_probabilities = outputs == "probabilities";
  const std::string bp =
      optional<std::string>(s, "back_projection", c.source, "knn|nearest", "knn");
  ensure<InputError>(bp == "knn" || bp == "nearest",
                     "{}: field 'segmenter.back_projection' = '{}' must be knn or nearest",
                     where(c.source, s), bp);
  cfg.back_projection = bp == "knn" ? BackProjection::kKnnVote : BackProjection::kNearestPixel;
  cfg.knn_k = optional_in_range<int>(s, "knn_k", c.source, cfg.knn_k, 1, 81);
  cfg.knn_window = optional_in_range<int>(s, "knn_window", c.source, cfg.knn_window, 1, 9);
  ensure<InputError>(cfg.knn_window % 2 == 1, "{}: field 'segmenter.knn_window' must be odd",
                     where(c.source, s));
  cfg.knn_cutoff_m =
      optional_in_range<float>(s, "knn_cutoff_m", c.source, cfg.knn_cutoff_m, 0.f, 100.f);
}

void parse_lidar(const YAML::Node& root, const Ctx& c, ModelManifest* out) {
  parse_lidar_input(root, c, out);
  if (const YAML::Node p = root["projection"]; p.IsDefined()) parse_lidar_projection(p, c, out);
  if (const YAML::Node s = root["segmenter"]; s.IsDefined()) {
    parse_lidar_segmenter(s, c, out->lidar_segmenter);
  }
}

}  // namespace

const char* task_name(ModelTask task) {
  switch (task) {
    case ModelTask::kDetection:
      return "detection";
    case ModelTask::kImageSegmentation:
      return "image_segmentation";
    case ModelTask::kLidarSegmentation:
      return "lidar_segmentation";
  }
  return "?";
}

fs::path generated_models_root() {
  if (const char* env = std::getenv("SEMFUSE_GENERATED_MODELS_ROOT"); env && *env) return env;
  return fs::path(SEMFUSE_SOURCE_DIR) / "build" / "models";
}

namespace {

ModelManifest load_model_manifest_checked(const fs::path& path, const fs::path& models_root,
                                          const Taxonomy& taxonomy) {
  const YamlDocument doc = load_yaml_file(path);
  const YAML::Node& root = doc.root;
  Ctx c{doc.source, path.parent_path(), models_root};
  check_keys(root,
             {"name", "description", "task", "format", "files", "input", "classes", "detector",
              "segmenter", "projection", "license"},
             c.source, "model manifest");
  ModelManifest m;
  m.path = doc.source;
  m.name = required<std::string>(root, "name", c.source, "a string");
  m.description = optional<std::string>(root, "description", c.source, "a string", "");
  const std::string task = required<std::string>(root, "task", c.source,
                                                 "detection|image_segmentation|lidar_segmentation");
  if (task == "detection")
    m.task = ModelTask::kDetection;
  else if (task == "image_segmentation")
    m.task = ModelTask::kImageSegmentation;
  else if (task == "lidar_segmentation")
    m.task = ModelTask::kLidarSegmentation;
  else
    fail<InputError>(
        "{}: field 'task' = '{}' must be detection, image_segmentation or lidar_segmentation",
        where(c.source, root["task"]), task);

  const ModelFiles files = parse_files(root, c, m.name);
  Classes classes = parse_classes(root, c, taxonomy);
  switch (m.task) {
    case ModelTask::kDetection: {
      DetectorConfig& d = m.detector;
      d.files = files;
      d.input = parse_input(root, c);
      d.native_names = classes.names;
      d.mapping = std::move(classes.mapping);
      parse_detector(root, c, &d);
      break;
    }
    case ModelTask::kImageSegmentation: {
      ImageSegmenterConfig& s = m.image_segmenter;
      s.files = files;
      s.input = parse_input(root, c);
      s.native_names = classes.names;
      s.mapping = std::move(classes.mapping);
      parse_image_segmenter(root, c, &s);
      break;
    }
    case ModelTask::kLidarSegmentation: {
      LidarSegmenterConfig& l = m.lidar_segmenter;
      l.files = files;
      l.native_names = classes.names;
      l.mapping = std::move(classes.mapping);
      parse_lidar(root, c, &m);
      break;
    }
  }
  return m;
}

}  // namespace

ModelManifest load_model_manifest(const fs::path& path, const fs::path& models_root,
                                  const Taxonomy& taxonomy) {
  return with_yaml_errors(path.string(),
                          [&] { return load_model_manifest_checked(path, models_root, taxonomy); });
}

}  // namespace semfuse::config
