#include "semfuse/sim/config_yaml.hpp"

#include <algorithm>

#include "semfuse/core/error.hpp"
#include "semfuse/core/yaml_util.hpp"

namespace semfuse::sim {

using namespace semfuse::yaml;  // strict YAML helpers (core/yaml_util.hpp)

namespace {

/// Reads optional fields of one YAML map into existing values (which hold the defaults).
class Fields {
 public:
  Fields(const YAML::Node& node, const std::string& src, std::string context)
      : node_(node), src_(src), context_(std::move(context)) {
    // (where() needs a valid node: only build the message when failing.)
    if (node.IsDefined() && !node.IsNull() && !node.IsMap()) {
      fail<InputError>("{}: '{}' must be a map", where(src, node), context_);
    }
  }
  [[nodiscard]] bool defined() const { return node_.IsDefined() && node_.IsMap(); }
  void keys(std::initializer_list<std::string_view> allowed) const {
    if (defined()) check_keys(node_, allowed, src_, context_);
  }
  template <typename T>
  void num(std::string_view key, T& value, T lo, T hi) const {
    if (!defined()) return;
    value = optional_in_range<T>(node_, key, src_, value, lo, hi);
  }
  void flag(std::string_view key, bool& value) const {
    if (defined()) value = optional<bool>(node_, key, src_, "true or false", value);
  }
  void text(std::string_view key, std::string& value) const {
    if (defined()) value = optional<std::string>(node_, key, src_, "a string", value);
  }
  [[nodiscard]] YAML::Node child(std::string_view key) const {
    const YAML::Node& n = node_;  // const access: never inserts keys
    return defined() ? n[std::string(key)] : YAML::Node(YAML::NodeType::Undefined);
  }
  [[nodiscard]] const std::string& src() const { return src_; }

 private:
  YAML::Node node_;
  const std::string& src_;
  std::string context_;
};

constexpr double kBig = 1e9;

void parse_camera(const YAML::Node& n, const std::string& src, sim::CameraSimConfig& c) {
  Fields f(n, src, "camera");
  f.keys({"name",
          "kind",
          "depth",
          "width",
          "height",
          "horizontal_fov_deg",
          "distortion",
          "mount_xyz_m",
          "mount_yaw_deg",
          "mount_pitch_deg",
          "rate_hz",
          "time_offset_s",
          "stamp_jitter_s",
          "rgb_noise_sigma",
          "depth_noise_coeff",
          "depth_max_m",
          "depth_hole_probability",
          "depth_edge_threshold",
          "thermal_noise_sigma_k",
          "agc_low_percentile",
          "agc_high_percentile",
          "agc_equalization"});
  f.text("name", c.name);
  std::string kind = c.kind == SensorKind::kThermal ? "thermal" : "rgb";
  f.text("kind", kind);
  ensure<InputError>(kind == "rgb" || kind == "thermal",
                     "{}: camera '{}': kind '{}' must be rgb or thermal", where(src, n), c.name,
                     kind);
  c.kind = kind == "rgb" ? SensorKind::kRgb : SensorKind::kThermal;
  if (c.kind == SensorKind::kThermal) c.depth = false;
  f.flag("depth", c.depth);
  f.num("width", c.width, 4, 8192);
  f.num("height", c.height, 4, 8192);
  f.num("horizontal_fov_deg", c.horizontal_fov_deg, 1.0, 170.0);
  if (n["distortion"].IsDefined()) {
    const auto d =
        as<std::vector<double>>(n["distortion"], src, "distortion", "[k1, k2, p1, p2, k3]");
    ensure<InputError>(d.size() == 5, "{}: distortion needs 5 numbers [k1, k2, p1, p2, k3]",
                       where(src, n["distortion"]));
    c.distortion = {d[0], d[1], d[2], d[3], d[4]};
  }
  if (n["mount_xyz_m"].IsDefined()) {
    const auto m = as<std::vector<double>>(n["mount_xyz_m"], src, "mount_xyz_m", "[x, y, z]");
    ensure<InputError>(m.size() == 3, "{}: mount_xyz_m needs [x, y, z]",
                       where(src, n["mount_xyz_m"]));
    c.mount_x_m = m[0];
    c.mount_y_m = m[1];
    c.mount_z_m = m[2];
  }
  f.num("mount_yaw_deg", c.mount_yaw_deg, -180.0, 180.0);
  f.num("mount_pitch_deg", c.mount_pitch_deg, -90.0, 90.0);
  f.num("rate_hz", c.rate_hz, 0.01, 200.0);
  f.num("time_offset_s", c.time_offset_s, 0.0, 10.0);
  f.num("stamp_jitter_s", c.stamp_jitter_s, 0.0, 0.1);
  f.num("rgb_noise_sigma", c.rgb_noise_sigma, 0.0, 100.0);
  f.num("depth_noise_coeff", c.depth_noise_coeff, 0.0, 1.0);
  f.num("depth_max_m", c.depth_max_m, 0.1, 65.0);
  f.num("depth_hole_probability", c.depth_hole_probability, 0.0, 1.0);
  f.num("depth_edge_threshold", c.depth_edge_threshold, 0.0, 10.0);
  f.num("thermal_noise_sigma_k", c.thermal_noise_sigma_k, 0.0, 10.0);
  f.num("agc_low_percentile", c.agc_low_percentile, 0.0, 100.0);
  f.num("agc_high_percentile", c.agc_high_percentile, 0.0, 100.0);
  f.num("agc_equalization", c.agc_equalization, 0.0, 1.0);
}

/// `classes: {person: {accuracy: 0.1, confusions: {vegetation: 0.5}}, ...}` merged over defaults.
void parse_error_models(const YAML::Node& n, const std::string& src, const std::string& context,
                        std::vector<sim::ClassErrorModel>& models) {
  if (!n.IsDefined() || n.IsNull()) return;
  ensure<InputError>(n.IsMap(), "{}: '{}' must be a map of class name → {{accuracy, confusions}}",
                     where(src, n), context);
  for (const auto& kv : n) {
    const std::string name = kv.first.as<std::string>();
    const YAML::Node& m = kv.second;
    Fields f(m, src, context + "." + name);
    f.keys({"accuracy", "confusions"});
    sim::ClassErrorModel model;
    model.true_class = name;
    const auto it = std::find_if(models.begin(), models.end(), [&](const sim::ClassErrorModel& x) {
      return x.true_class == name;
    });
    if (it != models.end()) model = *it;
    f.num("accuracy", model.accuracy, 0.f, 1.f);
    const YAML::Node conf = f.child("confusions");
    if (conf.IsDefined() && !conf.IsNull()) {
      ensure<InputError>(conf.IsMap(), "{}: '{}.{}.confusions' must be a map class → probability",
                         where(src, conf), context, name);
      model.confusions.clear();
      for (const auto& c : conf) {
        model.confusions.push_back(
            {c.first.as<std::string>(),
             as<float>(c.second, src, c.first.as<std::string>(), "a number")});
      }
    }
    if (it != models.end()) {
      *it = model;
    } else {
      models.push_back(model);
    }
  }
}

void parse_detector(const YAML::Node& n, const std::string& src, const std::string& context,
                    sim::SimulatedDetectorConfig& c) {
  Fields f(n, src, context);
  f.keys({"seed", "classes", "size_half_px", "min_size_px", "min_visible_fraction", "box_jitter",
          "false_positives_per_image", "false_positive_score_max", "min_score", "lighting",
          "lighting_sensitivity"});
  f.num<std::uint64_t>("seed", c.seed, 0, ~0ULL);
  const YAML::Node cl = f.child("classes");
  if (cl.IsDefined() && !cl.IsNull()) {
    ensure<InputError>(
        cl.IsMap(), "{}: '{}.classes' must be a map class → {{detection_probability, score_max}}",
        where(src, cl), context);
    c.classes.clear();
    for (const auto& kv : cl) {
      sim::DetectorClassModel m;
      m.class_name = kv.first.as<std::string>();
      Fields g(kv.second, src, context + ".classes." + m.class_name);
      g.keys({"detection_probability", "score_max"});
      g.num("detection_probability", m.detection_probability, 0.f, 1.f);
      g.num("score_max", m.score_max, 0.f, 1.f);
      c.classes.push_back(m);
    }
  }
  f.num("size_half_px", c.size_half_px, 0.1f, 1e4f);
  f.num("min_size_px", c.min_size_px, 0.f, 1e4f);
  f.num("min_visible_fraction", c.min_visible_fraction, 0.f, 1.f);
  f.num("box_jitter", c.box_jitter, 0.f, 1.f);
  f.num("false_positives_per_image", c.false_positives_per_image, 0.f, 20.f);
  f.num("false_positive_score_max", c.false_positive_score_max, 0.f, 1.f);
  f.num("min_score", c.min_score, 0.f, 1.f);
  f.num("lighting", c.lighting, 0.f, 1.f);
  f.num("lighting_sensitivity", c.lighting_sensitivity, 0.f, 1.f);
}

void parse_scene(const YAML::Node& n, const std::string& src, sim::SceneConfig& sc) {
  Fields s(n, src, "scene");
  s.keys({"blocks_x",
          "blocks_y",
          "block_size_m",
          "road_width_m",
          "sidewalk_width_m",
          "park_fraction",
          "building_height_min_m",
          "building_height_max_m",
          "street_tree_spacing_m",
          "street_pole_spacing_m",
          "people_standing",
          "people_walking",
          "cars_parked",
          "cars_driving",
          "trucks",
          "bicycles_parked",
          "bicycles_riding",
          "traffic_signs",
          "small_objects",
          "daylight",
          "sun_elevation_deg",
          "sun_azimuth_deg",
          "ambient_temperature_c",
          "sky_temperature_c"});
  s.num("blocks_x", sc.blocks_x, 1, 20);
  s.num("blocks_y", sc.blocks_y, 1, 20);
  s.num("block_size_m", sc.block_size_m, 16.0, 200.0);
  s.num("road_width_m", sc.road_width_m, 8.0, 30.0);
  s.num("sidewalk_width_m", sc.sidewalk_width_m, 2.5, 10.0);
  s.num("park_fraction", sc.park_fraction, 0.0, 1.0);
  s.num("building_height_min_m", sc.building_height_min_m, 3.0, 200.0);
  s.num("building_height_max_m", sc.building_height_max_m, 3.0, 200.0);
  s.num("street_tree_spacing_m", sc.street_tree_spacing_m, 0.0, 1000.0);
  s.num("street_pole_spacing_m", sc.street_pole_spacing_m, 0.0, 1000.0);
  s.num("people_standing", sc.people_standing, 0, 1000);
  s.num("people_walking", sc.people_walking, 0, 1000);
  s.num("cars_parked", sc.cars_parked, 0, 1000);
  s.num("cars_driving", sc.cars_driving, 0, 1000);
  s.num("trucks", sc.trucks, 0, 1000);
  s.num("bicycles_parked", sc.bicycles_parked, 0, 1000);
  s.num("bicycles_riding", sc.bicycles_riding, 0, 1000);
  s.num("traffic_signs", sc.traffic_signs, 0, 1000);
  s.num("small_objects", sc.small_objects, 0, 10000);
  s.num("daylight", sc.daylight, 0.0, 1.0);
  s.num("sun_elevation_deg", sc.sun_elevation_deg, -90.0, 90.0);
  s.num("sun_azimuth_deg", sc.sun_azimuth_deg, -360.0, 360.0);
  s.num("ambient_temperature_c", sc.ambient_temperature_c, -60.0, 60.0);
  s.num("sky_temperature_c", sc.sky_temperature_c, -100.0, 60.0);
  ensure<InputError>(sc.building_height_min_m <= sc.building_height_max_m,
                     "{}: scene.building_height_min_m must be <= building_height_max_m", src);
}

void parse_trajectory(const YAML::Node& n, const std::string& src, sim::UavTrajectoryConfig& tr) {
  Fields t(n, src, "trajectory");
  t.keys({"altitude_min_m", "altitude_max_m", "speed_min_mps", "speed_max_mps", "lateral_max_m",
          "yaw_sway_deg", "lateral_accel_max_mps2", "pose_rate_hz", "vibration_deg"});
  t.num("altitude_min_m", tr.altitude_min_m, 0.5, 500.0);
  t.num("altitude_max_m", tr.altitude_max_m, 0.5, 500.0);
  t.num("speed_min_mps", tr.speed_min_mps, 0.1, 50.0);
  t.num("speed_max_mps", tr.speed_max_mps, 0.1, 50.0);
  t.num("lateral_max_m", tr.lateral_max_m, 0.0, 3.0);
  t.num("yaw_sway_deg", tr.yaw_sway_deg, 0.0, 180.0);
  t.num("lateral_accel_max_mps2", tr.lateral_accel_max_mps2, 0.1, 20.0);
  t.num("pose_rate_hz", tr.pose_rate_hz, 20.0, 2000.0);
  t.num("vibration_deg", tr.vibration_deg, 0.0, 5.0);
}

void parse_lidar(const YAML::Node& n, const std::string& src, sim::LidarSimConfig& li) {
  Fields l(n, src, "lidar");
  l.keys({"preset", "columns", "rate_hz", "max_range_m", "mount_xyz_m", "range_noise_sigma_m",
          "dropout_probability", "grazing_dropout_cos", "intensity_noise_sigma",
          "dynamic_updates_per_sweep", "time_offset_s"});
  std::string preset = li.model.name;
  l.text("preset", preset);
  try {
    li.model = LidarModel::preset(preset);
  } catch (const InputError& e) {
    fail<InputError>("{}: lidar.preset: {}", where(src, l.child("preset")), e.what());
  }
  l.num("columns", li.model.columns, 16, 8192);
  l.num("rate_hz", li.model.rate_hz, 1.0, 50.0);
  l.num("max_range_m", li.model.max_range_m, 1.0, 1000.0);
  if (l.child("mount_xyz_m").IsDefined()) {
    const auto m = as<std::vector<double>>(l.child("mount_xyz_m"), src, "mount_xyz_m", "[x, y, z]");
    ensure<InputError>(m.size() == 3, "{}: lidar.mount_xyz_m needs [x, y, z]",
                       where(src, l.child("mount_xyz_m")));
    li.mount_x_m = m[0];
    li.mount_y_m = m[1];
    li.mount_z_m = m[2];
  }
  l.num("range_noise_sigma_m", li.range_noise_sigma_m, 0.0, 1.0);
  l.num("dropout_probability", li.dropout_probability, 0.0, 1.0);
  l.num("grazing_dropout_cos", li.grazing_dropout_cos, 0.0, 1.0);
  l.num("intensity_noise_sigma", li.intensity_noise_sigma, 0.0, 1.0);
  l.num("dynamic_updates_per_sweep", li.dynamic_updates_per_sweep, 1, 8192);
  l.num("time_offset_s", li.time_offset_s, 0.0, 10.0);
}

/// The camera list; a camera named like a default one starts from that one's values.
void parse_cameras(const YAML::Node& cams, const std::string& src,
                   std::vector<sim::CameraSimConfig>& cameras) {
  if (!cams.IsDefined() || cams.IsNull()) return;
  ensure<InputError>(cams.IsSequence(), "{}: 'cameras' must be a list", where(src, cams));
  const std::vector<sim::CameraSimConfig> defaults = sim::default_cameras();
  cameras.clear();
  for (std::size_t k = 0; k < cams.size(); ++k) {
    // A camera named like a default one starts from that one's values.
    sim::CameraSimConfig cam;
    ensure<InputError>(is_map(cams[k]), "{}: 'cameras' entries must be maps of camera fields",
                       where(src, cams[k]));
    const YAML::Node name = cams[k]["name"];
    if (name.IsDefined()) {
      const auto n = as<std::string>(name, src, "cameras[].name", "a string");
      for (const auto& d : defaults) {
        if (d.name == n) cam = d;
      }
    }
    parse_camera(cams[k], src, cam);
    cameras.push_back(cam);
  }
}

void parse_gt(const YAML::Node& n, const std::string& src, sim::SimConfig& c) {
  Fields g(n, src, "gt");
  g.keys({"voxel_size_m", "box_classes", "min_box_pixels"});
  g.num("voxel_size_m", c.gt_voxel_size_m, 0.02, 10.0);
  if (g.child("box_classes").IsDefined()) {
    c.box_classes = as<std::vector<std::string>>(g.child("box_classes"), src, "box_classes",
                                                 "a list of class names");
  }
  g.num("min_box_pixels", c.min_box_pixels, 1, 1'000'000);
}

sim::SimConfig parse_sim_config_checked(const std::string& text, const std::string& source) {
  const YamlDocument doc = parse_yaml(text, source);
  const std::string& src = doc.source;
  sim::SimConfig c;
  if (!doc.root.IsDefined() || doc.root.IsNull()) return c;
  Fields top(doc.root, src, "sim config");
  top.keys({"seed", "seconds", "start_stamp_ns", "scene", "trajectory", "lidar", "cameras", "gt"});
  top.num<std::uint64_t>("seed", c.seed, 0, ~0ULL);
  top.num("seconds", c.seconds, 0.001, 3600.0);
  top.num<Stamp>("start_stamp_ns", c.start_stamp, 0, Stamp{4'000'000'000'000'000'000});

  parse_scene(top.child("scene"), src, c.scene);
  parse_trajectory(top.child("trajectory"), src, c.trajectory);
  parse_lidar(top.child("lidar"), src, c.lidar);
  parse_cameras(top.child("cameras"), src, c.cameras);
  parse_gt(top.child("gt"), src, c);
  return c;  // semantic checks across fields: sim::validate(), run by the Simulator
}

sim::SimPerceptionConfig parse_sim_perception_config_checked(const std::string& text,
                                                             const std::string& source) {
  const YamlDocument doc = parse_yaml(text, source);
  const std::string& src = doc.source;
  sim::SimPerceptionConfig c;
  if (!doc.root.IsDefined() || doc.root.IsNull()) return c;
  Fields top(doc.root, src, "perception config");
  top.keys({"lidar_segmenter", "image_segmenter", "rgb_detector", "thermal_detector"});

  Fields l(top.child("lidar_segmenter"), src, "lidar_segmenter");
  l.keys({"seed", "adapted_normalisation", "default_accuracy", "classes", "upper_fov_elevation_deg",
          "upper_fov_unadapted", "upper_fov_accuracy_factor_adapted", "blob_rings", "blob_columns",
          "blob_weight", "confidence_min", "confidence_max"});
  auto& ls = c.lidar_segmenter;
  l.num<std::uint64_t>("seed", ls.seed, 0, ~0ULL);
  l.flag("adapted_normalisation", ls.adapted_normalisation);
  l.num("default_accuracy", ls.default_accuracy, 0.f, 1.f);
  parse_error_models(l.child("classes"), src, "lidar_segmenter.classes", ls.classes);
  l.num("upper_fov_elevation_deg", ls.upper_fov_elevation_deg, -90.f, 90.f);
  parse_error_models(l.child("upper_fov_unadapted"), src, "lidar_segmenter.upper_fov_unadapted",
                     ls.upper_fov_unadapted);
  l.num("upper_fov_accuracy_factor_adapted", ls.upper_fov_accuracy_factor_adapted, 0.f, 1.f);
  l.num("blob_rings", ls.blob_rings, 1, 1024);
  l.num("blob_columns", ls.blob_columns, 1, 8192);
  l.num("blob_weight", ls.blob_weight, 0.f, 1.f);
  l.num("confidence_min", ls.confidence_min, 0.01f, 1.f);
  l.num("confidence_max", ls.confidence_max, 0.01f, 1.f);

  Fields m(top.child("image_segmenter"), src, "image_segmenter");
  m.keys({"seed", "output_width", "output_height", "default_accuracy", "classes", "blob_px",
          "blob_weight", "boundary_jitter_px", "confidence_min", "confidence_max"});
  auto& is = c.image_segmenter;
  m.num<std::uint64_t>("seed", is.seed, 0, ~0ULL);
  m.num("output_width", is.output_width, 0, 8192);
  m.num("output_height", is.output_height, 0, 8192);
  m.num("default_accuracy", is.default_accuracy, 0.f, 1.f);
  parse_error_models(m.child("classes"), src, "image_segmenter.classes", is.classes);
  m.num("blob_px", is.blob_px, 1, 4096);
  m.num("blob_weight", is.blob_weight, 0.f, 1.f);
  m.num("boundary_jitter_px", is.boundary_jitter_px, 0.f, 100.f);
  m.num("confidence_min", is.confidence_min, 0.01f, 1.f);
  m.num("confidence_max", is.confidence_max, 0.01f, 1.f);

  parse_detector(top.child("rgb_detector"), src, "rgb_detector", c.rgb_detector);
  parse_detector(top.child("thermal_detector"), src, "thermal_detector", c.thermal_detector);
  return c;
}

}  // namespace

sim::SimConfig parse_sim_config(const std::string& text, const std::string& source) {
  return with_yaml_errors(source, [&] { return parse_sim_config_checked(text, source); });
}

sim::SimPerceptionConfig parse_sim_perception_config(const std::string& text,
                                                     const std::string& source) {
  return with_yaml_errors(source,
                          [&] { return parse_sim_perception_config_checked(text, source); });
}

sim::SimConfig load_sim_config(const std::filesystem::path& path) {
  return parse_sim_config(read_text_file(path), path.string());
}

sim::SimPerceptionConfig load_sim_perception_config(const std::filesystem::path& path) {
  return parse_sim_perception_config(read_text_file(path), path.string());
}

}  // namespace semfuse::sim
