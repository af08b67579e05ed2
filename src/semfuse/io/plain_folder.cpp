// rig.yaml and the scan / pose readers of a plain data folder (plain_folder.hpp, docs/own-data.md).

#include "semfuse/io/plain_folder.hpp"

#include <fmt/format.h>

#include <cmath>
#include <cstring>
#include <fstream>
#include <map>
#include <numbers>
#include <sstream>

#include "semfuse/core/error.hpp"
#include "semfuse/core/yaml_util.hpp"

namespace semfuse::io {
namespace fs = std::filesystem;
using yaml::optional;
using yaml::required;
using yaml::where;

namespace {

struct TypeInfo {
  const char* name;
  FieldType type;
  std::size_t bytes;
};
constexpr TypeInfo kTypes[] = {
    {"float32", FieldType::kFloat32, 4}, {"float64", FieldType::kFloat64, 8},
    {"uint8", FieldType::kUint8, 1},     {"uint16", FieldType::kUint16, 2},
    {"uint32", FieldType::kUint32, 4},   {"int8", FieldType::kInt8, 1},
    {"int16", FieldType::kInt16, 2},     {"int32", FieldType::kInt32, 4}};

const TypeInfo& info(FieldType t) {
  for (const auto& i : kTypes) {
    if (i.type == t) return i;
  }
  return kTypes[0];
}

FieldType parse_type(const std::string& s, const std::string& src, const YAML::Node& n) {
  for (const auto& i : kTypes) {
    if (s == i.name) return i.type;
  }
  fail<InputError>(
      "{}: lidar.types: '{}' is not one of float32, float64, uint8, uint16, uint32, "
      "int8, int16, int32",
      where(src, n), s);
}

double read_value(const char* p, FieldType t) {
  const auto get = [p](auto v) {
    std::memcpy(&v, p, sizeof(v));
    return static_cast<double>(v);
  };
  switch (t) {
    case FieldType::kFloat32:
      return get(float{});
    case FieldType::kFloat64:
      return get(double{});
    case FieldType::kUint8:
      return get(std::uint8_t{});
    case FieldType::kUint16:
      return get(std::uint16_t{});
    case FieldType::kUint32:
      return get(std::uint32_t{});
    case FieldType::kInt8:
      return get(std::int8_t{});
    case FieldType::kInt16:
      return get(std::int16_t{});
    case FieldType::kInt32:
      return get(std::int32_t{});
  }
  return 0;
}

Pose pose_of(const YAML::Node& n, const std::string& src, const std::string& what) {
  if (!n.IsDefined()) return Pose();
  ensure<InputError>(n.IsMap(), "{}: '{}' must be a map {{translation, quaternion_xyzw}}",
                     where(src, n), what);
  yaml::check_keys(n, {"translation", "quaternion_xyzw"}, src, what);
  const auto t = required<std::vector<double>>(n, "translation", src, "a list of 3 numbers");
  const auto q = required<std::vector<double>>(n, "quaternion_xyzw", src, "a list of 4 numbers");
  ensure<InputError>(t.size() == 3 && q.size() == 4,
                     "{}: '{}' needs translation [x, y, z] and quaternion_xyzw [x, y, z, w]",
                     where(src, n), what);
  const Eigen::Quaterniond quat(q[3], q[0], q[1], q[2]);
  ensure<InputError>(std::abs(quat.norm() - 1.0) < 1e-3,
                     "{}: '{}': quaternion_xyzw is not a unit quaternion (|q| = {})", where(src, n),
                     what, quat.norm());
  return Pose(quat.normalized(), Eigen::Vector3d(t[0], t[1], t[2]));
}

LidarModel lidar_model_of(const YAML::Node& l, const std::string& src) {
  const bool has_preset = l["preset"].IsDefined(), has_table = l["beam_elevation_deg"].IsDefined();
  ensure<InputError>(has_preset != has_table,
                     "{}: lidar: give either 'preset' (os0-128, velodyne-hdl64, velodyne-hdl32e) "
                     "or 'beam_elevation_deg' (one elevation per ring, ring 0 = top beam)",
                     where(src, l));
  LidarModel m;
  if (has_preset) {
    try {
      m = LidarModel::preset(required<std::string>(l, "preset", src, "a preset name"));
    } catch (const InputError& e) {
      fail<InputError>("{}: lidar.preset: {}", where(src, l["preset"]), e.what());
    }
  } else {
    m.name = "custom";
    for (const double d : required<std::vector<double>>(l, "beam_elevation_deg", src, "numbers"))
      m.beam_elevation_rad.push_back(d * std::numbers::pi / 180.0);
  }
  m.columns = optional<int>(l, "columns", src, "an integer", m.columns);
  m.rate_hz = optional<double>(l, "rate_hz", src, "a number (Hz)", m.rate_hz);
  m.min_range_m = optional<double>(l, "min_range_m", src, "a number (m)", m.min_range_m);
  m.max_range_m = optional<double>(l, "max_range_m", src, "a number (m)", m.max_range_m);
  try {
    m.validate();
  } catch (const InputError& e) {
    fail<InputError>("{}: lidar: {}", where(src, l), e.what());
  }
  return m;
}

PointLayout layout_of(const YAML::Node& l, const std::string& src) {
  PointLayout p;
  p.fields = optional<std::vector<std::string>>(l, "fields", src, "a list of field names",
                                                {"x", "y", "z", "intensity"});
  const auto types =
      optional<std::vector<std::string>>(l, "types", src, "a list of type names", {"float32"});
  ensure<InputError>(types.size() == 1 || types.size() == p.fields.size(),
                     "{}: lidar.types has {} entries for {} fields (give one per field, or one "
                     "for all)",
                     where(src, l), types.size(), p.fields.size());
  for (std::size_t i = 0; i < p.fields.size(); ++i)
    p.types.push_back(parse_type(types[types.size() == 1 ? 0 : i], src, l["types"]));
  for (const char* need : {"x", "y", "z"}) {
    ensure<InputError>(std::find(p.fields.begin(), p.fields.end(), need) != p.fields.end(),
                       "{}: lidar.fields {} has no '{}'", where(src, l), p.describe(), need);
  }
  return p;
}

data::CameraCalibration camera_of(const YAML::Node& n, const std::string& src) {
  yaml::check_keys(n,
                   {"name", "width", "height", "fx", "fy", "cx", "cy", "distortion_k1_k2_p1_p2_k3",
                    "rate_hz", "T_B_S"},
                   src, "camera");
  data::CameraCalibration cc;
  cc.name = required<std::string>(n, "name", src, "a string");
  cc.kind = SensorKind::kRgb;
  const auto d = optional<std::vector<double>>(n, "distortion_k1_k2_p1_p2_k3", src, "5 numbers",
                                               {0, 0, 0, 0, 0});
  ensure<InputError>(d.size() == 5, "{}: camera '{}': distortion_k1_k2_p1_p2_k3 needs 5 numbers",
                     where(src, n), cc.name);
  try {
    cc.camera = PinholeCamera(required<int>(n, "width", src, "an integer (pixels)"),
                              required<int>(n, "height", src, "an integer (pixels)"),
                              required<double>(n, "fx", src, "a number (pixels)"),
                              required<double>(n, "fy", src, "a number (pixels)"),
                              required<double>(n, "cx", src, "a number (pixels)"),
                              required<double>(n, "cy", src, "a number (pixels)"),
                              Distortion{d[0], d[1], d[2], d[3], d[4]});
  } catch (const InputError& e) {
    fail<InputError>("{}: camera '{}': {}", where(src, n), cc.name, e.what());
  }
  cc.rate_hz = optional<double>(n, "rate_hz", src, "a number (Hz)", 0.0);
  cc.T_B_C = pose_of(n["T_B_S"], src, cc.name + ".T_B_S");
  return cc;
}

double time_unit_to_ns(const YAML::Node& l, const std::string& src) {
  const auto u = optional<std::string>(l, "time_unit", src, "s, ms, us or ns", "s");
  if (u == "s") return 1e9;
  if (u == "ms") return 1e6;
  if (u == "us") return 1e3;
  if (u == "ns") return 1.0;
  fail<InputError>("{}: lidar.time_unit '{}' must be s, ms, us or ns", where(src, l["time_unit"]),
                   u);
}

void read_poses_section(const YAML::Node& p, const std::string& src, const fs::path& dir,
                        PlainRig& rig) {
  if (!p.IsDefined()) return;
  yaml::check_keys(p, {"file", "format"}, src, "poses");
  rig.poses = dir / required<std::string>(p, "file", src, "a file name");
  rig.poses_format = required<std::string>(p, "format", src, "tum or kitti");
  ensure<InputError>(rig.poses_format == "tum" || rig.poses_format == "kitti",
                     "{}: poses.format '{}' must be tum or kitti", where(src, p["format"]),
                     rig.poses_format);
  ensure<InputError>(fs::exists(rig.poses), "{}: poses.file '{}' does not exist",
                     where(src, p["file"]), rig.poses.string());
}

std::vector<std::vector<double>> number_lines(const fs::path& path) {
  std::ifstream in(path);
  ensure<InputError>(in.good(), "poses file '{}' cannot be read", path.string());
  std::vector<std::vector<double>> rows;
  std::string line;
  int n = 0;
  while (std::getline(in, line)) {
    ++n;
    if (line.find_first_not_of(" \t\r") == std::string::npos || line[0] == '#') continue;
    std::istringstream is(line);
    std::vector<double> v;
    std::string tok;
    while (is >> tok) {
      char* end = nullptr;
      v.push_back(std::strtod(tok.c_str(), &end));
      ensure<InputError>(end && *end == '\0' && std::isfinite(v.back()),
                         "{}:{}: '{}' is not a number", path.string(), n, tok);
    }
    rows.push_back(std::move(v));
  }
  return rows;
}

TrajectoryConfig hold_ends() {
  TrajectoryConfig tc;
  tc.out_of_range = OutOfRangePolicy::kClamp;  // a scan's last points may pass the last pose
  return tc;
}

PointCloud empty_cloud(std::size_t n, const PointLayout& lay) {
  const auto has = [&](const char* f) {
    return std::find(lay.fields.begin(), lay.fields.end(), f) != lay.fields.end();
  };
  PointCloud c;
  c.x.resize(n), c.y.resize(n), c.z.resize(n);
  if (has("intensity")) c.intensity.resize(n);
  if (has("ring")) c.ring.resize(n);
  if (has("time")) c.time_offset_ns.resize(n);
  return c;
}

void assign(PointCloud& c, std::size_t i, const std::string& name, double v, const PlainRig& rig) {
  if (name == "x") c.x[i] = static_cast<float>(v);
  if (name == "y") c.y[i] = static_cast<float>(v);
  if (name == "z") c.z[i] = static_cast<float>(v);
  if (name == "intensity") c.intensity[i] = static_cast<float>(v * rig.intensity_scale);
  if (name == "ring") c.ring[i] = static_cast<std::uint16_t>(std::clamp(v, 0.0, 65535.0));
  if (name == "time")
    c.time_offset_ns[i] =
        static_cast<std::int32_t>(std::llround(std::clamp(v * rig.time_to_ns, -2.0e9, 2.0e9)));
}

PointCloud decode_points(const char* data, std::size_t n, const PointLayout& lay,
                         const PlainRig& rig) {
  PointCloud c = empty_cloud(n, lay);
  const std::size_t pb = lay.point_bytes();
  for (std::size_t i = 0; i < n; ++i) {
    const char* p = data + i * pb;
    for (std::size_t f = 0; f < lay.fields.size(); ++f) {
      assign(c, i, lay.fields[f], read_value(p, lay.types[f]), rig);
      p += info(lay.types[f]).bytes;
    }
  }
  return c;
}

std::size_t pcd_number(const std::string& tok, const fs::path& path, const char* key) {
  char* end = nullptr;
  const unsigned long long v = std::strtoull(tok.c_str(), &end, 10);
  ensure<InputError>(end && *end == '\0' && !tok.empty(),
                     "PCD '{}': {} value '{}' is not a whole number", path.string(), key, tok);
  return static_cast<std::size_t>(v);
}

struct PcdHeader {
  PointLayout layout;
  std::size_t points = 0;
  std::string data;
};

FieldType pcd_type(char type, int size, const fs::path& path) {
  const std::string key = fmt::format("{}{}", type, size);
  for (const auto& [k, t] :
       std::initializer_list<std::pair<const char*, FieldType>>{{"F4", FieldType::kFloat32},
                                                                {"F8", FieldType::kFloat64},
                                                                {"U1", FieldType::kUint8},
                                                                {"U2", FieldType::kUint16},
                                                                {"U4", FieldType::kUint32},
                                                                {"I1", FieldType::kInt8},
                                                                {"I2", FieldType::kInt16},
                                                                {"I4", FieldType::kInt32}}) {
    if (key == k) return t;
  }
  fail<InputError>("PCD '{}': field type {} size {} is not supported", path.string(), type, size);
}

/// Header lines up to DATA; fields t / timestamp are the time field, COUNT > 1 is padding.
PcdHeader read_pcd_header(std::istream& in, const fs::path& path) {
  std::map<std::string, std::vector<std::string>> kv;
  std::string line;
  while (std::getline(in, line)) {
    std::istringstream is(line);
    std::string key, tok;
    if (!(is >> key) || key[0] == '#') continue;
    while (is >> tok) kv[key].push_back(tok);
    if (key == "DATA") break;
  }
  for (const char* k : {"FIELDS", "SIZE", "TYPE", "POINTS", "DATA"})
    ensure<InputError>(kv.count(k), "PCD '{}': header has no {} line", path.string(), k);
  const auto& names = kv["FIELDS"];
  ensure<InputError>(kv["SIZE"].size() == names.size() && kv["TYPE"].size() == names.size(),
                     "PCD '{}': FIELDS, SIZE and TYPE differ in length", path.string());
  PcdHeader h;
  for (std::size_t i = 0; i < names.size(); ++i) {
    const std::size_t count =
        kv.count("COUNT") && i < kv["COUNT"].size() ? pcd_number(kv["COUNT"][i], path, "COUNT") : 1;
    const FieldType t =
        pcd_type(kv["TYPE"][i][0], static_cast<int>(pcd_number(kv["SIZE"][i], path, "SIZE")), path);
    std::string n = names[i] == "t" || names[i] == "timestamp" ? "time" : names[i];
    for (std::size_t c = 0; c < count; ++c) {
      h.layout.fields.push_back(count == 1 ? n : "_");
      h.layout.types.push_back(t);
    }
  }
  h.points = pcd_number(kv["POINTS"][0], path, "POINTS");
  h.data = kv["DATA"][0];
  return h;
}

}  // namespace

std::size_t PointLayout::point_bytes() const {
  std::size_t b = 0;
  for (const auto t : types) b += info(t).bytes;
  return b;
}

std::string PointLayout::describe() const {
  std::string s = "[";
  for (std::size_t i = 0; i < fields.size(); ++i) {
    s += fmt::format("{}{}:{}", i ? ", " : "", fields[i],
                     i < types.size() ? info(types[i]).name : "?");
  }
  return s + "]";
}

PlainRig load_plain_rig(const fs::path& rig_yaml) {
  const yaml::YamlDocument doc = yaml::load_yaml_file(rig_yaml);
  const std::string& src = doc.source;
  const YAML::Node& r = doc.root;
  yaml::check_keys(r, {"format", "lidar", "cameras", "poses"}, src, "rig");
  const auto format = optional<std::string>(r, "format", src, "a string", "semfuse-plain");
  if (format != "semfuse-plain")
    fail<InputError>("{}: format '{}' must be semfuse-plain", where(src, r["format"]), format);
  const YAML::Node l = r["lidar"];
  ensure<InputError>(l.IsMap(), "{}: missing map 'lidar'", where(src, r));
  yaml::check_keys(l,
                   {"preset", "beam_elevation_deg", "columns", "rate_hz", "min_range_m",
                    "max_range_m", "fields", "types", "intensity_scale", "time_unit", "T_B_S"},
                   src, "lidar");
  PlainRig rig;
  rig.calibration.lidar = lidar_model_of(l, src);
  rig.calibration.T_B_L = pose_of(l["T_B_S"], src, "lidar.T_B_S");
  rig.layout = layout_of(l, src);
  rig.intensity_scale = optional<double>(l, "intensity_scale", src, "a number", 1.0);
  rig.time_to_ns = time_unit_to_ns(l, src);
  const YAML::Node cams = r["cameras"];
  if (cams.IsDefined() && !cams.IsSequence())
    fail<InputError>("{}: 'cameras' must be a list", where(src, cams));
  for (const auto& c : cams) rig.calibration.cameras.push_back(camera_of(c, src));
  read_poses_section(r["poses"], src, rig_yaml.parent_path(), rig);
  return rig;
}

PointCloud read_bin_scan(const fs::path& path, const PlainRig& rig) {
  const PointLayout& lay = rig.layout;
  std::ifstream in(path, std::ios::binary | std::ios::ate);
  ensure<InputError>(in.good(), "scan '{}' cannot be read", path.string());
  const auto bytes = static_cast<std::size_t>(in.tellg());
  const std::size_t pb = lay.point_bytes();
  ensure<InputError>(bytes % pb == 0,
                     "scan '{}': {} bytes is not a whole number of {}-byte points (rig.yaml "
                     "lidar.fields / types: {})",
                     path.string(), bytes, pb, lay.describe());
  std::string raw(bytes, '\0');
  in.seekg(0);
  in.read(raw.data(), static_cast<std::streamsize>(bytes));
  ensure<InputError>(in.good(), "scan '{}': read failed", path.string());
  return decode_points(raw.data(), bytes / pb, lay, rig);
}

PointCloud read_pcd_scan(const fs::path& path, const PlainRig& rig) {
  std::ifstream in(path, std::ios::binary);
  ensure<InputError>(in.good(), "scan '{}' cannot be read", path.string());
  const PcdHeader h = read_pcd_header(in, path);
  if (h.data == "ascii") {
    std::vector<double> values;
    std::string tok;
    while (in >> tok) values.push_back(std::strtod(tok.c_str(), nullptr));
    const std::size_t k = h.layout.fields.size();
    ensure<InputError>(values.size() == h.points * k,
                       "PCD '{}': {} values in the data, header says {} points of {} fields",
                       path.string(), values.size(), h.points, k);
    PointCloud c = empty_cloud(h.points, h.layout);
    for (std::size_t i = 0; i < h.points; ++i) {
      for (std::size_t f = 0; f < k; ++f) assign(c, i, h.layout.fields[f], values[i * k + f], rig);
    }
    return c;
  }
  ensure<InputError>(h.data == "binary",
                     "PCD '{}': DATA {} is not supported (ascii or binary; save uncompressed)",
                     path.string(), h.data);
  const std::size_t need = h.points * h.layout.point_bytes();
  std::string raw(need, '\0');
  in.read(raw.data(), static_cast<std::streamsize>(need));
  ensure<InputError>(static_cast<std::size_t>(in.gcount()) == need,
                     "PCD '{}': binary data is truncated ({} of {} bytes for {} points {})",
                     path.string(), in.gcount(), need, h.points, h.layout.describe());
  return decode_points(raw.data(), h.points, h.layout, rig);
}

Trajectory read_tum_poses(const fs::path& path) {
  std::vector<StampedPose> poses;
  int row = 0;
  for (const auto& v : number_lines(path)) {
    ++row;
    ensure<InputError>(v.size() == 8,
                       "TUM poses '{}': pose {} has {} numbers, expected 8 (t tx ty tz qx qy qz "
                       "qw)",
                       path.string(), row, v.size());
    const Eigen::Quaterniond q(v[7], v[4], v[5], v[6]);
    ensure<InputError>(std::abs(q.norm() - 1.0) < 1e-3,
                       "TUM poses '{}': pose {}: quaternion is not unit", path.string(), row);
    ensure<InputError>(poses.empty() || from_seconds(v[0]) > poses.back().stamp,
                       "TUM poses '{}': pose {}: times must increase", path.string(), row);
    poses.push_back({from_seconds(v[0]), Pose(q.normalized(), {v[1], v[2], v[3]})});
  }
  ensure<InputError>(!poses.empty(), "TUM poses '{}' has no poses", path.string());
  return Trajectory(std::move(poses), hold_ends());
}

Trajectory read_kitti_poses(const fs::path& path, const std::vector<Stamp>& stamps) {
  const auto rows = number_lines(path);
  ensure<InputError>(rows.size() == stamps.size(),
                     "KITTI poses '{}' has {} poses for {} scans (one line per scan)",
                     path.string(), rows.size(), stamps.size());
  std::vector<StampedPose> poses;
  for (std::size_t i = 0; i < rows.size(); ++i) {
    const auto& v = rows[i];
    ensure<InputError>(v.size() == 12, "KITTI poses '{}': pose {} has {} numbers, expected 12",
                       path.string(), i + 1, v.size());
    Eigen::Matrix3d R;
    R << v[0], v[1], v[2], v[4], v[5], v[6], v[8], v[9], v[10];
    poses.push_back({stamps[i], Pose(Eigen::Quaterniond(R).normalized(), {v[3], v[7], v[11]})});
  }
  return Trajectory(std::move(poses), hold_ends());
}

}  // namespace semfuse::io
