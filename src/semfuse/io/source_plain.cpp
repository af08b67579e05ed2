// A plain data folder (plain_folder.hpp, docs/own-data.md) as a data::Source.

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <cmath>
#include <fstream>

#include "semfuse/core/error.hpp"
#include "semfuse/io/image_io.hpp"
#include "semfuse/io/plain_folder.hpp"
#include "semfuse/io/ply.hpp"
#include "semfuse/io/sources.hpp"

namespace semfuse::io {
namespace fs = std::filesystem;

namespace {

std::vector<fs::path> files_with(const fs::path& dir, std::initializer_list<const char*> exts) {
  std::vector<fs::path> out;
  if (!fs::is_directory(dir)) return out;
  for (const auto& e : fs::directory_iterator(dir)) {
    std::string ext = e.path().extension().string();
    std::transform(ext.begin(), ext.end(), ext.begin(), ::tolower);
    if (e.is_regular_file() && std::find(exts.begin(), exts.end(), ext) != exts.end())
      out.push_back(e.path());
  }
  std::sort(out.begin(), out.end());
  return out;
}

PointCloud read_ply_scan(const fs::path& path) {
  const PlyData ply = read_ply(path);
  PointCloud c;
  const auto copy = [&](const char* name, auto& dst, double scale) {
    if (!ply.has(name)) return;
    const auto& col = ply.column(name);
    dst.resize(col.size());
    for (std::size_t i = 0; i < col.size(); ++i)
      dst[i] = static_cast<std::decay_t<decltype(dst[0])>>(std::llround(col[i] * scale));
  };
  for (const char* axis : {"x", "y", "z"}) {
    const auto& col = ply.column(axis);  // InputError naming the file when absent
    auto& dst = axis[0] == 'x' ? c.x : axis[0] == 'y' ? c.y : c.z;
    dst.assign(col.begin(), col.end());
  }
  if (ply.has("intensity")) {
    const auto& col = ply.column("intensity");
    c.intensity.assign(col.begin(), col.end());
  }
  copy("ring", c.ring, 1.0);
  copy("time", c.time_offset_ns, 1e9);  // seconds after the sweep start
  return c;
}

/// Ring (when not stored), column and time offset (when not stored) from each point's direction;
/// non-finite points are dropped; a stored ring outside the beam table is an error.
PointCloud complete_scan(const PointCloud& in, const LidarModel& lidar, const fs::path& file) {
  PointCloud out;
  out.reserve(in.size());
  for (std::size_t i = 0; i < in.size(); ++i) {
    const double x = in.x[i], y = in.y[i], z = in.z[i];
    if (!std::isfinite(x) || !std::isfinite(y) || !std::isfinite(z)) continue;
    const int col = lidar.column_of(std::atan2(y, x));
    const int ring = in.has_ring() ? in.ring[i] : lidar.ring_of(std::atan2(z, std::hypot(x, y)));
    ensure<InputError>(ring < lidar.rings(), "scan '{}': point {} has ring {}, the LiDAR has {}",
                       file.string(), i, ring, lidar.rings());
    out.push_back(in.x[i], in.y[i], in.z[i], in.has_intensity() ? in.intensity[i] : 0.f,
                  in.has_time() ? in.time_offset_ns[i] : lidar.column_time_offset_ns(col),
                  static_cast<std::uint16_t>(ring), static_cast<std::uint16_t>(col));
  }
  return out;
}

std::vector<Stamp> scan_stamps(const PlainRig& rig, const fs::path& dir, std::size_t n) {
  std::vector<Stamp> stamps;
  const fs::path times = dir / "lidar" / "times.txt";
  if (!fs::exists(times)) {
    for (std::size_t i = 0; i < n; ++i)
      stamps.push_back(static_cast<Stamp>(i) * rig.calibration.lidar.sweep_duration_ns());
    return stamps;
  }
  std::ifstream in(times);
  double t = 0;
  while (in >> t) stamps.push_back(from_seconds(t));
  ensure<InputError>(in.eof(), "'{}': line {} is not a time in seconds", times.string(),
                     stamps.size() + 1);
  ensure<InputError>(stamps.size() == n, "'{}' has {} times for {} scans in lidar/", times.string(),
                     stamps.size(), n);
  for (std::size_t i = 1; i < n; ++i)
    ensure<InputError>(stamps[i] > stamps[i - 1], "'{}': times must increase (line {})",
                       times.string(), i + 1);
  return stamps;
}

struct Entry {
  Stamp arrival = 0;
  int camera = -1;  ///< −1 = LiDAR
  std::size_t index = 0;
  fs::path file;
};

class PlainFolderSource final : public data::Source {
 public:
  explicit PlainFolderSource(const fs::path& dir)
      : dir_(dir),
        rig_(load_plain_rig(dir / "rig.yaml")),
        calib_(std::make_shared<data::RigCalibration>(rig_.calibration)) {
    scans_ = files_with(dir / "lidar", {".bin", ".pcd", ".ply"});
    ensure<InputError>(!scans_.empty(), "plain folder '{}': no scans in lidar/ (.bin, .pcd, .ply)",
                       dir.string());
    stamps_ = scan_stamps(rig_, dir, scans_.size());
    const Stamp sweep = calib_->lidar.sweep_duration_ns();
    for (std::size_t i = 0; i < scans_.size(); ++i)
      entries_.push_back({stamps_[i] + sweep, -1, i, scans_[i]});
    for (std::size_t c = 0; c < calib_->cameras.size(); ++c) add_camera(c, sweep);
    std::stable_sort(entries_.begin(), entries_.end(), [](const Entry& a, const Entry& b) {
      return a.arrival != b.arrival ? a.arrival < b.arrival : a.camera < b.camera;
    });
    trajectory_ = make_trajectory();
  }

  std::optional<data::SourceMessage> next() override {
    while (next_ < entries_.size()) {
      auto m = load(entries_[next_++]);
      if (m) return m;
    }
    return std::nullopt;
  }
  std::shared_ptr<const data::RigCalibration> calibration() const override { return calib_; }
  const Trajectory& trajectory() const override { return trajectory_; }
  std::size_t size_hint() const override { return entries_.size(); }
  std::string description() const override {
    return fmt::format("plain folder {} ({} scans, {} cameras, poses: {})", dir_.string(),
                       scans_.size(), calib_->cameras.size(),
                       rig_.poses.empty() ? "none, static sensor" : rig_.poses_format);
  }

 private:
  void add_camera(std::size_t c, Stamp sweep) {
    const std::string& name = calib_->cameras[c].name;
    const fs::path folder = dir_ / name;
    ensure<InputError>(fs::is_directory(folder),
                       "plain folder '{}': rig.yaml names camera '{}' "
                       "but there is no folder '{}'",
                       dir_.string(), name, folder.string());
    std::size_t k = 0;
    for (const auto& img : files_with(folder, {".png", ".jpg", ".jpeg"})) {
      const auto it = std::find_if(scans_.begin(), scans_.end(),
                                   [&](const fs::path& s) { return s.stem() == img.stem(); });
      ensure<InputError>(it != scans_.end(),
                         "image '{}' has no scan lidar/{}.* (an image is paired with the scan of "
                         "the same name)",
                         img.string(), img.stem().string());
      const Stamp t = stamps_[static_cast<std::size_t>(it - scans_.begin())] + sweep / 2;
      entries_.push_back({t, static_cast<int>(c), k++, img});
    }
  }

  Trajectory make_trajectory() const {
    if (rig_.poses_format == "tum") return read_tum_poses(rig_.poses);
    if (rig_.poses_format == "kitti") return read_kitti_poses(rig_.poses, stamps_);
    // No poses: a static sensor; the map is built in the base (= sensor) frame.
    TrajectoryConfig tc;
    tc.out_of_range = OutOfRangePolicy::kClamp;
    tc.max_outside_ns = 3600LL * kNanosPerSecond;
    return Trajectory({{stamps_.front(), Pose()}, {stamps_.back() + 2 * kNanosPerSecond, Pose()}},
                      tc);
  }

  std::optional<data::SourceMessage> load(const Entry& e) {
    data::SourceMessage m;
    m.stamp = e.arrival;
    m.calibration = calib_;
    m.frame_id = e.file.stem().string();
    try {
      if (e.camera < 0) {
        m.scan = std::make_shared<data::LidarScan>(load_scan(e));
      } else {
        m.image = std::make_shared<data::CameraFrame>(load_image(e));
      }
      return m;
    } catch (const InputError& err) {
      ++skipped_;
      spdlog::warn("skipping {}: {}", e.file.string(), err.what());
      return std::nullopt;
    }
  }

  data::LidarScan load_scan(const Entry& e) const {
    const std::string ext = e.file.extension().string();
    const PointCloud raw = ext == ".pcd"   ? read_pcd_scan(e.file, rig_)
                           : ext == ".ply" ? read_ply_scan(e.file)
                                           : read_bin_scan(e.file, rig_);
    data::LidarScan s;
    s.index = e.index;
    s.cloud = complete_scan(raw, calib_->lidar, e.file);
    s.cloud.stamp = stamps_[e.index];
    return s;
  }

  data::CameraFrame load_image(const Entry& e) const {
    const auto& cc = calib_->cameras[static_cast<std::size_t>(e.camera)];
    data::CameraFrame f;
    f.index = e.index;
    f.camera = cc.name;
    f.stamp = e.arrival;
    f.image = read_image(e.file, 1);
    ensure<InputError>(f.image.cols == cc.camera.width() && f.image.rows == cc.camera.height(),
                       "image '{}' is {}x{}, rig.yaml camera '{}' says width {} height {}",
                       e.file.string(), f.image.cols, f.image.rows, cc.name, cc.camera.width(),
                       cc.camera.height());
    return f;
  }

  fs::path dir_;
  PlainRig rig_;
  std::shared_ptr<data::RigCalibration> calib_;
  std::vector<fs::path> scans_;
  std::vector<Stamp> stamps_;
  std::vector<Entry> entries_;
  std::size_t next_ = 0;
  Trajectory trajectory_;
};

}  // namespace

std::unique_ptr<data::Source> make_plain_folder_source(const fs::path& dir) {
  return std::make_unique<PlainFolderSource>(dir);
}

}  // namespace semfuse::io
