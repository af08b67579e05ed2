// nuScenes v1.0 tables → key-frame samples of one scene (see nuscenes.hpp).

#include "semfuse/io/nuscenes.hpp"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <functional>
#include <map>
#include <nlohmann/json.hpp>
#include <numbers>
#include <optional>
#include <unordered_map>
#include <unordered_set>

#include "semfuse/core/error.hpp"

namespace semfuse::io {
namespace fs = std::filesystem;
using nlohmann::json;

namespace {

/// One table file, its records indexed by token.
struct Table {
  fs::path file;
  json rows = json::array();
  std::unordered_map<std::string, const json*> by_token;
};

/// Keeps a record while parsing (nuScenes' trainval tables hold millions: only one scene's are
/// kept in memory).
using Keep = std::function<bool(const json&)>;

Table load_table(const fs::path& dir, const char* name, bool required = true,
                 const Keep& keep = nullptr) {
  Table t;
  t.file = dir / name;
  if (!fs::exists(t.file)) {
    ensure<InputError>(!required, "nuScenes table '{}' is missing", t.file.string());
    return t;
  }
  std::ifstream in(t.file);
  ensure<InputError>(in.good(), "nuScenes table '{}' cannot be read", t.file.string());
  const json::parser_callback_t filter = [&keep](int depth, json::parse_event_t event,
                                                 json& parsed) {
    return !(keep && depth == 1 && event == json::parse_event_t::object_end) || keep(parsed);
  };
  try {
    t.rows = json::parse(in, filter);
  } catch (const json::exception& e) {
    fail<InputError>("nuScenes table '{}': not valid JSON ({})", t.file.string(), e.what());
  }
  ensure<InputError>(t.rows.is_array(), "nuScenes table '{}': expected a JSON array of records",
                     t.file.string());
  for (std::size_t i = 0; i < t.rows.size(); ++i) {
    const json& r = t.rows[i];
    ensure<InputError>(r.is_object() && r.contains("token") && r["token"].is_string(),
                       "nuScenes table '{}': record {} has no string field 'token'",
                       t.file.string(), i);
    t.by_token[r["token"].get<std::string>()] = &r;
  }
  return t;
}

const json& field(const Table& t, const json& r, const char* name) {
  ensure<InputError>(r.contains(name), "nuScenes table '{}': record {} has no field '{}'",
                     t.file.string(), r.value("token", std::string("?")), name);
  return r[name];
}

std::string text(const Table& t, const json& r, const char* name) {
  const json& v = field(t, r, name);
  ensure<InputError>(v.is_string(), "nuScenes table '{}': record {}: field '{}' is not a string",
                     t.file.string(), r.value("token", std::string("?")), name);
  return v.get<std::string>();
}

std::int64_t integer(const Table& t, const json& r, const char* name) {
  const json& v = field(t, r, name);
  ensure<InputError>(v.is_number_integer(),
                     "nuScenes table '{}': record {}: field '{}' is not an integer",
                     t.file.string(), r.value("token", std::string("?")), name);
  return v.get<std::int64_t>();
}

std::vector<double> numbers(const Table& t, const json& r, const char* name, std::size_t n) {
  const json& v = field(t, r, name);
  const auto bad = [&] {
    fail<InputError>("nuScenes table '{}': record {}: field '{}' must be {} numbers",
                     t.file.string(), r.value("token", std::string("?")), name, n);
  };
  if (!v.is_array() || v.size() != n) bad();
  std::vector<double> out;
  for (const json& x : v) {
    if (!x.is_number() || !std::isfinite(x.get<double>())) bad();
    out.push_back(x.get<double>());
  }
  return out;
}

const json& lookup(const Table& t, const std::string& token, const Table& from, const json& r) {
  const auto it = t.by_token.find(token);
  ensure<InputError>(
      it != t.by_token.end(), "nuScenes table '{}': record {} names token '{}', which '{}' lacks",
      from.file.string(), r.value("token", std::string("?")), token, t.file.string());
  return *it->second;
}

/// translation + rotation (w, x, y, z) of a calibrated_sensor / ego_pose record.
Pose pose_of(const Table& t, const json& r) {
  const auto tr = numbers(t, r, "translation", 3);
  const auto q = numbers(t, r, "rotation", 4);
  const Eigen::Quaterniond quat(q[0], q[1], q[2], q[3]);
  ensure<InputError>(
      std::abs(quat.norm() - 1.0) < 1e-3,
      "nuScenes table '{}': record {}: 'rotation' is not a unit quaternion (w x y z)",
      t.file.string(), r.value("token", std::string("?")));
  return Pose(quat.normalized(), Eigen::Vector3d(tr[0], tr[1], tr[2]));
}

struct Tables {
  fs::path dir;
  Table scene, sample, sample_data, calibrated_sensor, sensor, ego_pose;
  Table annotation, instance, category;
};

/// Keeps records whose `field` names a token of `tokens` (and records without it, so that the
/// field check reports them).
Keep token_in(const char* field, const std::unordered_set<std::string>& tokens) {
  return [field, &tokens](const json& r) {
    const auto it = r.find(field);
    return it == r.end() || !it->is_string() || tokens.count(it->get<std::string>()) > 0;
  };
}

fs::path find_table_dir(const fs::path& root) {
  ensure<InputError>(fs::is_directory(root), "nuScenes root '{}' does not exist", root.string());
  std::vector<fs::path> dirs;
  for (const auto& e : fs::directory_iterator(root)) {
    const std::string n = e.path().filename().string();
    if (e.is_directory() && n.rfind("v1.0-", 0) == 0 && fs::exists(e.path() / "sample_data.json"))
      dirs.push_back(e.path());
  }
  ensure<InputError>(!dirs.empty(),
                     "'{}' is not a nuScenes root: no v1.0-*/sample_data.json (expected the "
                     "devkit layout: v1.0-mini/ or v1.0-trainval/ beside samples/ and sweeps/)",
                     root.string());
  ensure<InputError>(dirs.size() == 1,
                     "nuScenes root '{}' holds {} table folders; give the one "
                     "to use as its own root",
                     root.string(), dirs.size());
  for (const char* name : {"scene.json", "sample.json", "sample_data.json",
                           "calibrated_sensor.json", "sensor.json", "ego_pose.json"}) {
    ensure<InputError>(fs::exists(dirs.front() / name), "nuScenes table '{}' is missing",
                       (dirs.front() / name).string());
  }
  return dirs.front();
}

const json& pick_scene(const Tables& t, const std::string& name, std::vector<std::string>* all) {
  const json* chosen = nullptr;
  for (const json& s : t.scene.rows) {
    all->push_back(text(t.scene, s, "name"));
    if (chosen == nullptr && (name.empty() || all->back() == name)) chosen = &s;
  }
  if (chosen == nullptr) {
    std::string names;
    for (const auto& n : *all) names += (names.empty() ? "" : ", ") + n;
    fail<InputError>("nuScenes '{}': no scene '{}' (scenes: {})", t.scene.file.string(), name,
                     names.empty() ? std::string("none") : names);
  }
  return *chosen;
}

NuScenesSensorFrame sensor_frame(const Tables& t, const json& sd, const std::string& channel,
                                 const fs::path& root) {
  NuScenesSensorFrame f;
  f.channel = channel;
  f.file = root / text(t.sample_data, sd, "filename");
  f.timestamp_us = integer(t.sample_data, sd, "timestamp");
  const json& cs = lookup(t.calibrated_sensor, text(t.sample_data, sd, "calibrated_sensor_token"),
                          t.sample_data, sd);
  f.T_E_S = pose_of(t.calibrated_sensor, cs);
  const json& ep = lookup(t.ego_pose, text(t.sample_data, sd, "ego_pose_token"), t.sample_data, sd);
  f.T_G_E = pose_of(t.ego_pose, ep);
  if (channel.rfind("CAM_", 0) == 0) {
    const json& k = field(t.calibrated_sensor, cs, "camera_intrinsic");
    ensure<InputError>(k.is_array() && k.size() == 3,
                       "nuScenes table '{}': record {}: 'camera_intrinsic' must be a 3x3 matrix",
                       t.calibrated_sensor.file.string(), text(t.calibrated_sensor, cs, "token"));
    for (int r = 0; r < 3; ++r) {
      for (int c = 0; c < 3; ++c) {
        const json& row = k[static_cast<std::size_t>(r)];
        ensure<InputError>(row.is_array() && row.size() == 3 && row[c].is_number(),
                           "nuScenes table '{}': record {}: 'camera_intrinsic' must be 3x3 numbers",
                           t.calibrated_sensor.file.string(),
                           text(t.calibrated_sensor, cs, "token"));
        f.K(r, c) = row[static_cast<std::size_t>(c)].get<double>();
      }
    }
    f.width = static_cast<int>(integer(t.sample_data, sd, "width"));
    f.height = static_cast<int>(integer(t.sample_data, sd, "height"));
  }
  return f;
}

std::string channel_of(const Tables& t, const json& sd) {
  const json& cs = lookup(t.calibrated_sensor, text(t.sample_data, sd, "calibrated_sensor_token"),
                          t.sample_data, sd);
  const json& s =
      lookup(t.sensor, text(t.calibrated_sensor, cs, "sensor_token"), t.calibrated_sensor, cs);
  return text(t.sensor, s, "channel");
}

NuScenesBox box_of(const Tables& t, const json& a) {
  NuScenesBox b;
  const auto c = numbers(t.annotation, a, "translation", 3);
  const auto s = numbers(t.annotation, a, "size", 3);
  const auto q = numbers(t.annotation, a, "rotation", 4);
  b.center_G = {c[0], c[1], c[2]};
  b.size_wlh = {s[0], s[1], s[2]};
  b.q_G_O = Eigen::Quaterniond(q[0], q[1], q[2], q[3]).normalized();
  const json& inst = lookup(t.instance, text(t.annotation, a, "instance_token"), t.annotation, a);
  const json& cat = lookup(t.category, text(t.instance, inst, "category_token"), t.instance, inst);
  b.category = text(t.category, cat, "name");
  return b;
}

/// Key-frame sample_data and every record's ego pose, grouped per sample of the scene.
void collect_sample_data(const Tables& t, const fs::path& root,
                         std::unordered_map<std::string, NuScenesSample*>& samples,
                         std::vector<StampedPose>& ego_poses) {
  for (const json& sd : t.sample_data.rows) {
    const auto it = samples.find(text(t.sample_data, sd, "sample_token"));
    if (it == samples.end()) continue;
    const std::string channel = channel_of(t, sd);
    const bool lidar = channel == "LIDAR_TOP";
    const bool camera = channel.rfind("CAM_", 0) == 0;
    if (!lidar && !camera) continue;  // radars are not imported
    NuScenesSensorFrame f = sensor_frame(t, sd, channel, root);
    ego_poses.push_back({f.timestamp_us * 1000, f.T_G_E});
    const json& key = field(t.sample_data, sd, "is_key_frame");
    if (!key.is_boolean() || !key.get<bool>()) continue;
    if (lidar) {
      it->second->lidar = std::move(f);
    } else {
      it->second->cameras.push_back(std::move(f));
    }
  }
}

void order_cameras(std::vector<NuScenesSensorFrame>& cams) {
  const auto rank = [](const std::string& ch) {
    for (std::size_t i = 0; i < kNuScenesCameras.size(); ++i) {
      if (ch == kNuScenesCameras[i]) return i;
    }
    return kNuScenesCameras.size();
  };
  std::stable_sort(cams.begin(), cams.end(),
                   [&](const auto& a, const auto& b) { return rank(a.channel) < rank(b.channel); });
}

}  // namespace

bool NuScenesBox::contains(const Eigen::Vector3d& p_G, double margin_m) const {
  const Eigen::Vector3d p_O = q_G_O.conjugate() * (p_G - center_G);
  // Box frame: x along the length, y along the width, z up; the centre is the box centre.
  return std::abs(p_O.x()) <= 0.5 * size_wlh.y() + margin_m &&
         std::abs(p_O.y()) <= 0.5 * size_wlh.x() + margin_m &&
         std::abs(p_O.z()) <= 0.5 * size_wlh.z() + margin_m;
}

bool is_nuscenes_root(const fs::path& root) {
  if (!fs::is_directory(root)) return false;
  for (const auto& e : fs::directory_iterator(root)) {
    const std::string n = e.path().filename().string();
    if (e.is_directory() && n.rfind("v1.0-", 0) == 0 && fs::exists(e.path() / "sample_data.json"))
      return true;
  }
  return false;
}

namespace {

/// The scene's samples, by the sample table's linked list from first_sample_token.
void walk_samples(const Tables& t, const json& scene, NuScenesScene& out) {
  std::string tok = text(t.scene, scene, "first_sample_token");
  while (!tok.empty()) {
    const json& s = lookup(t.sample, tok, t.scene, scene);
    NuScenesSample ns;
    ns.token = tok;
    ns.timestamp_us = integer(t.sample, s, "timestamp");
    out.samples.push_back(std::move(ns));
    tok = text(t.sample, s, "next");
    ensure<InputError>(out.samples.size() <= t.sample.rows.size(),
                       "nuScenes table '{}': the 'next' links of scene '{}' form a loop",
                       t.sample.file.string(), out.name);
  }
}

/// The tables that hold one scene's records, each filtered to them while it is parsed.
void load_scene_records(Tables& t, const NuScenesScene& out) {
  std::unordered_set<std::string> samples, ego_poses;
  for (const auto& s : out.samples) samples.insert(s.token);
  t.sample_data = load_table(t.dir, "sample_data.json", true, token_in("sample_token", samples));
  for (const json& sd : t.sample_data.rows) {
    const auto it = sd.find("ego_pose_token");
    if (it != sd.end() && it->is_string()) ego_poses.insert(it->get<std::string>());
  }
  t.ego_pose = load_table(t.dir, "ego_pose.json", true, token_in("token", ego_poses));
  t.calibrated_sensor = load_table(t.dir, "calibrated_sensor.json");
  t.sensor = load_table(t.dir, "sensor.json");
  t.annotation =
      load_table(t.dir, "sample_annotation.json", false, token_in("sample_token", samples));
  if (fs::exists(t.annotation.file)) {
    t.instance = load_table(t.dir, "instance.json");
    t.category = load_table(t.dir, "category.json");
  }
}

}  // namespace

NuScenesScene read_nuscenes(const fs::path& root, const std::string& scene_name) {
  Tables t;
  t.dir = find_table_dir(root);
  t.scene = load_table(t.dir, "scene.json");
  t.sample = load_table(t.dir, "sample.json");
  NuScenesScene out;
  out.root = root;
  out.version = t.dir.filename().string();
  const json& scene = pick_scene(t, scene_name, &out.all_scenes);
  out.name = text(t.scene, scene, "name");
  walk_samples(t, scene, out);
  load_scene_records(t, out);
  out.has_annotations = fs::exists(t.annotation.file);
  std::unordered_map<std::string, NuScenesSample*> by_token;
  for (auto& s : out.samples) by_token[s.token] = &s;
  collect_sample_data(t, root, by_token, out.ego_poses);
  for (const json& a : t.annotation.rows) {
    const auto it = by_token.find(text(t.annotation, a, "sample_token"));
    if (it != by_token.end()) it->second->boxes.push_back(box_of(t, a));
  }
  for (auto& s : out.samples) {
    ensure<InputError>(!s.lidar.channel.empty(),
                       "nuScenes '{}': sample {} of scene '{}' has no LIDAR_TOP key frame",
                       t.sample_data.file.string(), s.token, out.name);
    order_cameras(s.cameras);
  }
  std::sort(out.ego_poses.begin(), out.ego_poses.end(),
            [](const StampedPose& a, const StampedPose& b) { return a.stamp < b.stamp; });
  out.ego_poses.erase(
      std::unique(out.ego_poses.begin(), out.ego_poses.end(),
                  [](const StampedPose& a, const StampedPose& b) { return a.stamp == b.stamp; }),
      out.ego_poses.end());
  return out;
}

Pose nuscenes_T_N_L() {
  // p_N = R_z(+90°) p_L: our x (forward) is nuScenes' y, our y (left) is nuScenes' −x.
  return Pose(Eigen::Quaterniond(Eigen::AngleAxisd(std::numbers::pi / 2, Eigen::Vector3d::UnitZ())),
              Eigen::Vector3d::Zero());
}

PointCloud read_nuscenes_lidar(const fs::path& path) {
  std::ifstream in(path, std::ios::binary | std::ios::ate);
  ensure<InputError>(in.good(), "nuScenes scan '{}' cannot be read", path.string());
  const auto bytes = static_cast<std::size_t>(in.tellg());
  ensure<InputError>(bytes % 20 == 0,
                     "nuScenes scan '{}': {} bytes is not a multiple of 20 (float32 x y z "
                     "intensity ring per point): the file is truncated or not a LIDAR_TOP scan",
                     path.string(), bytes);
  std::vector<float> raw(bytes / 4);
  in.seekg(0);
  in.read(reinterpret_cast<char*>(raw.data()), static_cast<std::streamsize>(bytes));
  ensure<InputError>(in.good(), "nuScenes scan '{}': read failed", path.string());
  const std::size_t n = bytes / 20;
  PointCloud cloud;
  cloud.reserve(n);
  for (std::size_t i = 0; i < n; ++i) {
    const float* p = &raw[5 * i];
    // p_L = R_z(−90°) p_N; nuScenes intensity is 0..255, ours a remission in [0, 1].
    cloud.x.push_back(p[1]);
    cloud.y.push_back(-p[0]);
    cloud.z.push_back(p[2]);
    cloud.intensity.push_back(std::clamp(p[3] / 255.0f, 0.0f, 1.0f));
  }
  cloud.frame_id = "lidar";
  return cloud;
}

std::vector<std::optional<Label>> map_box_classes(const std::vector<NuScenesBox>& boxes,
                                                  const LabelMapping& mapping) {
  std::map<std::string, std::size_t> index;
  for (std::size_t i = 0; i < mapping.native_size(); ++i) index[mapping.native_names()[i]] = i;
  std::vector<std::optional<Label>> out;
  for (const auto& b : boxes) {
    const auto it = index.find(b.category);
    ensure<InputError>(it != index.end(),
                       "nuScenes category '{}' is not in the mapping's native_classes (add it to "
                       "the mapping file, e.g. configs/mappings/nuscenes.yaml)",
                       b.category);
    out.push_back(mapping.target(it->second));
  }
  return out;
}

}  // namespace semfuse::io
