#include "semfuse/io/kitti.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <fstream>
#include <map>
#include <sstream>

#include "semfuse/core/error.hpp"

namespace semfuse::io {
namespace fs = std::filesystem;

namespace {

std::vector<double> parse_numbers(const std::string& text, const fs::path& file, int line,
                                  const std::string& key) {
  std::vector<double> v;
  std::istringstream is(text);
  std::string tok;
  while (is >> tok) {
    char* end = nullptr;
    const double d = std::strtod(tok.c_str(), &end);
    ensure<InputError>(end && *end == '\0' && std::isfinite(d),
                       "{}:{}: key '{}': '{}' is not a number", file.string(), line, key, tok);
    v.push_back(d);
  }
  return v;
}

/// Throws InputError unless R is a rotation up to KITTI's print precision (an all-zero or
/// singular matrix makes every projection of the frame garbage).
void check_rotation(const Eigen::Matrix3d& R, const std::string& where_text,
                    const std::string& key) {
  const double ortho = (R.transpose() * R - Eigen::Matrix3d::Identity()).norm();
  const double det = R.determinant();
  ensure<InputError>(std::isfinite(ortho) && ortho < 1e-2 && det > 0.9,
                     "{}: key '{}': the 3x3 part is not a rotation (|R^T R - I| = {:.3g}, det = "
                     "{:.3g}): all-zero or singular calibration",
                     where_text, key, ortho, det);
}

Pose pose_from_3x4(const std::vector<double>& v) {
  Eigen::Matrix4d m = Eigen::Matrix4d::Identity();
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 4; ++c) m(r, c) = v[static_cast<std::size_t>(r * 4 + c)];
  }
  // Re-orthonormalise: KITTI matrices are printed with limited precision.
  Eigen::Matrix3d R = m.block<3, 3>(0, 0);
  const Eigen::Quaterniond q(R);
  return Pose(q.normalized(), m.block<3, 1>(0, 3));
}

std::vector<fs::path> sorted_files(const fs::path& dir, const std::string& ext) {
  std::vector<fs::path> out;
  if (!fs::is_directory(dir)) return out;
  for (const auto& e : fs::directory_iterator(dir)) {
    if (e.is_regular_file() && e.path().extension() == ext) out.push_back(e.path());
  }
  std::sort(out.begin(), out.end());
  return out;
}

}  // namespace

PinholeCamera KittiCalib::camera2(int width, int height) const {
  return {width, height, P2(0, 0), P2(1, 1), P2(0, 2), P2(1, 2)};
}

Pose KittiCalib::T_R_L() const {
  return Pose(Eigen::Quaterniond(R0_rect).normalized(), Eigen::Vector3d::Zero()) * T_C0_L;
}

Pose KittiCalib::T_C2_L() const {
  // P2 = K [I | K⁻¹ p4]: the last column is the stereo baseline of camera 2 in rectified space.
  const Eigen::Matrix3d K = P2.block<3, 3>(0, 0);
  const Eigen::Vector3d offset = K.inverse() * P2.block<3, 1>(0, 3);
  return Pose::translation_only(offset) * T_R_L();
}

KittiCalib read_kitti_calib(const fs::path& path) {
  std::ifstream in(path);
  ensure<InputError>(in.good(), "KITTI calib '{}' cannot be read", path.string());
  KittiCalib calib;
  std::map<std::string, std::vector<double>> values;
  std::map<std::string, int> lines;
  std::string line;
  int n = 0;
  while (std::getline(in, line)) {
    ++n;
    if (line.find_first_not_of(" \t\r") == std::string::npos) continue;
    const auto colon = line.find(':');
    ensure<InputError>(colon != std::string::npos, "{}:{}: expected 'KEY: numbers', got '{}'",
                       path.string(), n, line.substr(0, 40));
    const std::string key = line.substr(0, colon);
    values[key] = parse_numbers(line.substr(colon + 1), path, n, key);
    lines[key] = n;
  }
  const auto need = [&](const std::string& key, std::size_t count) -> const std::vector<double>& {
    const auto it = values.find(key);
    ensure<InputError>(it != values.end(), "KITTI calib '{}': missing key '{}'", path.string(),
                       key);
    ensure<InputError>(it->second.size() == count, "{}:{}: key '{}' has {} numbers, expected {}",
                       path.string(), lines[key], key, it->second.size(), count);
    return it->second;
  };
  const auto& p2 = need("P2", 12);
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 4; ++c) calib.P2(r, c) = p2[static_cast<std::size_t>(r * 4 + c)];
  }
  const auto at = [&](const std::string& key) {
    return fmt::format("{}:{}", path.string(), lines[key]);
  };
  ensure<InputError>(calib.P2(0, 0) > 0 && calib.P2(1, 1) > 0,
                     "{}: key 'P2': non-positive focal length (fx = {}, fy = {})", at("P2"),
                     calib.P2(0, 0), calib.P2(1, 1));
  const Eigen::Matrix3d K = calib.P2.block<3, 3>(0, 0);
  ensure<InputError>(std::abs(K.determinant()) > 1e-6 * calib.P2(0, 0) * calib.P2(1, 1),
                     "{}: key 'P2': the 3x3 camera matrix is singular", at("P2"));
  if (values.count("R0_rect")) {
    const auto& r0 = need("R0_rect", 9);
    for (int r = 0; r < 3; ++r) {
      for (int c = 0; c < 3; ++c) calib.R0_rect(r, c) = r0[static_cast<std::size_t>(r * 3 + c)];
    }
    check_rotation(calib.R0_rect, at("R0_rect"), "R0_rect");
  }
  const std::string tr = values.count("Tr_velo_to_cam") ? "Tr_velo_to_cam" : "Tr";
  const auto& tr_values = need(tr, 12);
  Eigen::Matrix3d R;
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) R(r, c) = tr_values[static_cast<std::size_t>(r * 4 + c)];
  }
  check_rotation(R, at(tr), tr);
  calib.T_C0_L = pose_from_3x4(tr_values);
  return calib;
}

namespace {

/// Why `raw` (float32 words of a file) is not a KITTI scan, or "" when it may be: KITTI stores
/// 4 floats per point with the reflectance in [0, 1].
std::string not_kitti_reason(const std::vector<float>& raw) {
  for (std::size_t i = 3; i < raw.size(); i += 4) {
    if (std::isnan(raw[i])) continue;  // a non-finite point, kept for the caller to count
    if (!(raw[i] >= 0.0f && raw[i] <= 1.0f))
      return fmt::format("point {} has reflectance {} (KITTI's is in [0, 1])", i / 4, raw[i]);
  }
  return {};
}

/// True when the words also read as nuScenes' 5 floats per point: a ring index 0..63 in the 5th.
bool fits_nuscenes(const std::vector<float>& raw) {
  if (raw.empty() || raw.size() % 5 != 0) return false;
  for (std::size_t i = 4; i < raw.size(); i += 5) {
    if (!(raw[i] >= 0.0f && raw[i] < 64.0f) || raw[i] != std::floor(raw[i])) return false;
  }
  return true;
}

}  // namespace

PointCloud read_kitti_velodyne(const fs::path& path) {
  std::ifstream in(path, std::ios::binary | std::ios::ate);
  ensure<InputError>(in.good(), "KITTI scan '{}' cannot be read", path.string());
  const auto bytes = static_cast<std::size_t>(in.tellg());
  std::vector<float> raw(bytes / 4);
  in.seekg(0);
  in.read(reinterpret_cast<char*>(raw.data()), static_cast<std::streamsize>(raw.size() * 4));
  ensure<InputError>(in.good(), "KITTI scan '{}': read failed", path.string());
  const bool nuscenes = bytes % 4 == 0 && fits_nuscenes(raw);
  const std::string hint =
      nuscenes ? "not KITTI (size fits 5 floats per point: nuScenes? use import nuscenes)" : "";
  ensure<InputError>(bytes % 16 == 0,
                     "KITTI scan '{}': {} bytes is not a multiple of 16 (layout: float32 x y z "
                     "reflectance per point): {}",
                     path.string(), bytes,
                     nuscenes ? hint : "the file is truncated or not a velodyne scan");
  const std::string reason = not_kitti_reason(raw);
  ensure<InputError>(reason.empty(), "KITTI scan '{}': {}: {}", path.string(), reason,
                     nuscenes ? hint
                              : "not KITTI (layout: float32 x y z reflectance per point; a plain "
                                "folder declares other layouts, docs/own-data.md)");
  const std::size_t n = bytes / 16;
  PointCloud cloud;
  cloud.x.resize(n);
  cloud.y.resize(n);
  cloud.z.resize(n);
  cloud.intensity.resize(n);
  for (std::size_t i = 0; i < n; ++i) {
    cloud.x[i] = raw[4 * i];
    cloud.y[i] = raw[4 * i + 1];
    cloud.z[i] = raw[4 * i + 2];
    cloud.intensity[i] = raw[4 * i + 3];
  }
  cloud.frame_id = "velodyne";
  return cloud;
}

bool KittiObject::contains(const Eigen::Vector3d& p_R, double margin_m) const {
  const Eigen::Vector3d d = p_R - location_R;
  const double c = std::cos(rotation_y), s = std::sin(rotation_y);
  // Object → camera is a rotation by ry about y: p_obj = R_y(ry)ᵀ (p − location).
  const double xo = c * d.x() - s * d.z();
  const double zo = s * d.x() + c * d.z();
  const double yo = d.y();  // y down; the location is the bottom centre
  return std::abs(xo) <= 0.5 * l + margin_m && std::abs(zo) <= 0.5 * w + margin_m &&
         yo <= margin_m && yo >= -h - margin_m;
}

std::vector<KittiObject> read_kitti_labels(const fs::path& path) {
  std::ifstream in(path);
  ensure<InputError>(in.good(), "KITTI labels '{}' cannot be read", path.string());
  std::vector<KittiObject> out;
  std::string line;
  int n = 0;
  while (std::getline(in, line)) {
    ++n;
    std::istringstream is(line);
    KittiObject o;
    if (!(is >> o.type)) continue;
    double x, y, z;
    is >> o.truncated >> o.occluded >> o.alpha >> o.x0 >> o.y0 >> o.x1 >> o.y1 >> o.h >> o.w >>
        o.l >> x >> y >> z >> o.rotation_y;
    ensure<InputError>(!is.fail(),
                       "{}:{}: expected 15 fields (type truncated occluded alpha "
                       "x1 y1 x2 y2 h w l x y z ry)",
                       path.string(), n);
    o.location_R = {x, y, z};
    out.push_back(std::move(o));
  }
  return out;
}

std::vector<KittiObjectFrame> list_kitti_object(const fs::path& dir_in) {
  fs::path dir = dir_in;
  if (!fs::is_directory(dir / "velodyne") && fs::is_directory(dir / "training" / "velodyne")) {
    dir = dir / "training";
  }
  ensure<InputError>(fs::is_directory(dir / "velodyne"),
                     "'{}' is not a KITTI object folder: no velodyne/ subfolder", dir_in.string());
  std::vector<KittiObjectFrame> frames;
  for (const auto& bin : sorted_files(dir / "velodyne", ".bin")) {
    KittiObjectFrame f;
    f.id = bin.stem().string();
    f.velodyne = bin;
    f.image = dir / "image_2" / (f.id + ".png");
    f.calib = dir / "calib" / (f.id + ".txt");
    ensure<InputError>(fs::exists(f.image), "KITTI object frame {}: missing image '{}'", f.id,
                       f.image.string());
    ensure<InputError>(fs::exists(f.calib), "KITTI object frame {}: missing calib '{}'", f.id,
                       f.calib.string());
    const fs::path label = dir / "label_2" / (f.id + ".txt");
    if (fs::exists(label)) f.label = label;
    frames.push_back(std::move(f));
  }
  ensure<InputError>(!frames.empty(), "KITTI object folder '{}' has no velodyne/*.bin",
                     dir.string());
  return frames;
}

std::vector<double> read_kitti_times(const fs::path& path) {
  std::ifstream in(path);
  ensure<InputError>(in.good(), "{}: cannot be read", path.string());
  std::vector<double> times;
  std::string line;
  int n = 0;
  while (std::getline(in, line)) {
    ++n;
    if (line.find_first_not_of(" \t\r") == std::string::npos) continue;
    const auto v = parse_numbers(line, path, n, "time");
    ensure<InputError>(v.size() == 1, "{}:{}: expected one time in seconds", path.string(), n);
    // Stamps order the replay and the trajectory: a repeated or earlier time is an error.
    ensure<InputError>(times.empty() || v[0] > times.back(),
                       "{}:{}: time {} s is not after the previous one ({} s)", path.string(), n,
                       v[0], times.empty() ? 0.0 : times.back());
    ensure<InputError>(std::abs(v[0]) < 1e9, "{}:{}: time {} s is out of range", path.string(), n,
                       v[0]);
    times.push_back(v[0]);
  }
  return times;
}

std::vector<Pose> read_kitti_poses(const fs::path& path) {
  std::ifstream in(path);
  ensure<InputError>(in.good(), "{}: cannot be read", path.string());
  std::string line;
  int n = 0;
  std::vector<Pose> T_W_C0;
  while (std::getline(in, line)) {
    ++n;
    if (line.find_first_not_of(" \t\r") == std::string::npos) continue;
    const auto v = parse_numbers(line, path, n, "pose");
    ensure<InputError>(v.size() == 12, "{}:{}: a pose has 12 numbers (3×4 row-major), got {}",
                       path.string(), n, v.size());
    Eigen::Matrix3d R;
    for (int r = 0; r < 3; ++r) {
      for (int c = 0; c < 3; ++c) R(r, c) = v[static_cast<std::size_t>(r * 4 + c)];
    }
    check_rotation(R, fmt::format("{}:{}", path.string(), n), "pose");
    T_W_C0.push_back(pose_from_3x4(v));
  }
  return T_W_C0;
}

KittiSequence read_kitti_sequence(const fs::path& dir) {
  KittiSequence seq;
  seq.dir = dir;
  ensure<InputError>(fs::is_directory(dir / "velodyne"),
                     "'{}' is not a KITTI sequence folder: no velodyne/ subfolder", dir.string());
  if (fs::exists(dir / "calib.txt")) {
    seq.calib = read_kitti_calib(dir / "calib.txt");
    seq.has_calib = true;
  }
  const std::vector<double> times =
      fs::exists(dir / "times.txt") ? read_kitti_times(dir / "times.txt") : std::vector<double>{};
  const auto bins = sorted_files(dir / "velodyne", ".bin");
  ensure<InputError>(!bins.empty(), "KITTI sequence '{}' has no velodyne/*.bin", dir.string());
  const auto index_of = [](const fs::path& bin) {
    return static_cast<std::size_t>(std::strtoul(bin.stem().string().c_str(), nullptr, 10));
  };
  const fs::path last_bin =
      *std::max_element(bins.begin(), bins.end(),
                        [&](const auto& a, const auto& b) { return index_of(a) < index_of(b); });
  const std::size_t last_index = index_of(last_bin);
  ensure<InputError>(times.empty() || last_index < times.size(),
                     "{}: {} time(s), but velodyne/ has scans up to {} (one line per scan)",
                     (dir / "times.txt").string(), times.size(), last_bin.filename().string());
  for (std::size_t i = 0; i < bins.size(); ++i) {
    KittiSequenceFrame f;
    f.id = bins[i].stem().string();
    f.velodyne = bins[i];
    const std::size_t index = index_of(bins[i]);
    f.stamp =
        index < times.size() ? from_seconds(times[index]) : static_cast<Stamp>(index) * 100'000'000;
    const fs::path img = dir / "image_2" / (f.id + ".png");
    if (fs::exists(img)) f.image = img;
    const fs::path lab = dir / "labels" / (f.id + ".label");
    if (fs::exists(lab)) f.label = lab;
    seq.frames.push_back(std::move(f));
  }
  // Poses: SemanticKITTI keeps poses.txt in the sequence folder, KITTI odometry in
  // ../../poses/<seq>.txt. Both are T_W_C0 per scan index; convert to T_W_L with Tr.
  fs::path poses = dir / "poses.txt";
  if (!fs::exists(poses))
    poses = dir.parent_path().parent_path() / "poses" / (dir.filename().string() + ".txt");
  if (fs::exists(poses)) {
    const std::vector<Pose> T_W_C0 = read_kitti_poses(poses);
    ensure<InputError>(last_index < T_W_C0.size(),
                       "{}: {} pose(s), but velodyne/ has scans up to {} (one pose per scan)",
                       poses.string(), T_W_C0.size(), last_bin.filename().string());
    std::vector<StampedPose> sp;
    const Pose T_C0_L = seq.calib.T_C0_L;
    for (const auto& f : seq.frames) {
      sp.push_back({f.stamp, T_C0_L.inverse() * T_W_C0[index_of(f.velodyne)] * T_C0_L});
    }
    if (!sp.empty()) {
      TrajectoryConfig tc;
      tc.out_of_range = OutOfRangePolicy::kClamp;
      try {
        seq.trajectory = Trajectory(std::move(sp), tc);
      } catch (const InputError& e) {
        fail<InputError>("{} with the stamps of {}: {}", poses.string(),
                         times.empty() ? std::string("the scan indices (no times.txt)")
                                       : (dir / "times.txt").string(),
                         e.what());
      }
    }
  }
  return seq;
}

std::string format_name(DatasetFormat f) {
  switch (f) {
    case DatasetFormat::kSemfuseSequence:
      return "semfuse";
    case DatasetFormat::kKittiObject:
      return "kitti-object";
    case DatasetFormat::kKittiOdometry:
      return "kitti-odometry";
    case DatasetFormat::kSemanticKitti:
      return "semantic-kitti";
  }
  return "unknown";
}

DatasetFormat parse_format(const std::string& name) {
  for (const auto f : {DatasetFormat::kSemfuseSequence, DatasetFormat::kKittiObject,
                       DatasetFormat::kKittiOdometry, DatasetFormat::kSemanticKitti}) {
    if (format_name(f) == name) return f;
  }
  fail<InputError>(
      "unknown dataset format '{}' (expected semfuse, plain, kitti-object, kitti-odometry or "
      "semantic-kitti)",
      name);
}

DatasetFormat detect_format(const fs::path& dir) {
  ensure<InputError>(fs::is_directory(dir), "data folder '{}' does not exist", dir.string());
  for (const char* marker : {"sequence.yaml", "calibration.yaml", "calib.yaml"}) {
    if (fs::exists(dir / marker)) return DatasetFormat::kSemfuseSequence;
  }
  const fs::path d = fs::is_directory(dir / "training" / "velodyne") ? dir / "training" : dir;
  if (fs::is_directory(d / "velodyne") && fs::is_directory(d / "calib")) {
    return DatasetFormat::kKittiObject;
  }
  if (fs::is_directory(dir / "velodyne")) {
    return fs::is_directory(dir / "labels") ? DatasetFormat::kSemanticKitti
                                            : DatasetFormat::kKittiOdometry;
  }
  fail<InputError>(
      "cannot tell the format of '{}': looked for a semfuse sequence (sequence.yaml, "
      "calibration.yaml or calib.yaml), a KITTI object folder (velodyne/ + calib/, or "
      "training/velodyne/), a KITTI odometry / SemanticKITTI sequence (velodyne/ [+ labels/]) and "
      "a nuScenes root (v1.0-*/sample_data.json), and a plain folder (rig.yaml, docs/own-data.md); "
      "name it with --format",
      dir.string());
}

}  // namespace semfuse::io
