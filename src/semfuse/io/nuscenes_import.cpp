// `semfuse import nuscenes`: one nuScenes scene → a semfuse sequence folder (see nuscenes.hpp,
// docs/own-data.md for the conventions).

#include <fmt/format.h>

#include <algorithm>
#include <cmath>

#include "semfuse/core/error.hpp"
#include "semfuse/io/atomic_file.hpp"
#include "semfuse/io/image_io.hpp"
#include "semfuse/io/nuscenes.hpp"
#include "semfuse/io/sequence.hpp"
#include "semfuse/io/taxonomy_yaml.hpp"

namespace semfuse::io {
namespace fs = std::filesystem;

namespace {

/// The rig: HDL-32E at LIDAR_TOP, and every camera that appears in a key frame of the scene,
/// with the calibration of its first key frame (nuScenes keeps calibration per log).
data::RigCalibration rig_of(const NuScenesScene& scene) {
  data::RigCalibration rig;
  rig.lidar = LidarModel::preset("velodyne-hdl32e");
  rig.T_B_L = scene.samples.front().lidar.T_E_S * nuscenes_T_N_L();
  for (const char* channel : kNuScenesCameras) {
    for (const auto& s : scene.samples) {
      const auto it = std::find_if(s.cameras.begin(), s.cameras.end(),
                                   [&](const auto& c) { return c.channel == channel; });
      if (it == s.cameras.end()) continue;
      data::CameraCalibration cc;
      cc.name = channel;
      cc.kind = SensorKind::kRgb;
      cc.camera = PinholeCamera(it->width, it->height, it->K(0, 0), it->K(1, 1), it->K(0, 2),
                                it->K(1, 2));  // nuScenes images are undistorted
      cc.T_B_C = it->T_E_S;
      cc.rate_hz = 12.0;
      rig.cameras.push_back(std::move(cc));
      break;
    }
  }
  return rig;
}

/// Stamps of the sequence: ns since `t0_ns`; a LiDAR sweep starts one turn before its
/// timestamp (nuScenes stamps a sweep when the turn is complete).
struct Clock {
  Stamp t0_ns = 0;
  Stamp sweep_ns = 0;
  [[nodiscard]] Stamp scan(const NuScenesSensorFrame& f) const {
    return f.timestamp_us * 1000 - sweep_ns - t0_ns;
  }
  [[nodiscard]] Stamp image(const NuScenesSensorFrame& f) const {
    return f.timestamp_us * 1000 - t0_ns;
  }
};

/// Ego poses as T_W_B (W = nuScenes global), with the first sweep's start extrapolated from the
/// first two poses when no pose precedes it (at most one sweep, 50 ms).
Trajectory trajectory_of(const NuScenesScene& scene, const Clock& clock, Stamp first_needed) {
  std::vector<StampedPose> poses;
  for (const auto& p : scene.ego_poses) poses.push_back({p.stamp - clock.t0_ns, p.T_W_B});
  ensure<InputError>(!poses.empty(), "nuScenes scene '{}' has no ego poses", scene.name);
  if (poses.front().stamp > first_needed && poses.size() >= 2) {
    TrajectoryConfig tc;
    tc.out_of_range = OutOfRangePolicy::kExtrapolate;
    const Trajectory t(poses, tc);
    poses.insert(poses.begin(), {first_needed, t.at(first_needed)});
  }
  return Trajectory(std::move(poses));
}

/// Ring, column and time offset of each point from its direction (HDL-32E table), points ordered
/// by column then ring as the sequence format stores them; non-finite points are dropped.
PointCloud to_sequence_cloud(const PointCloud& in, const LidarModel& lidar, Stamp stamp) {
  std::vector<std::size_t> keep;
  std::vector<std::uint16_t> ring(in.size()), column(in.size());
  for (std::size_t i = 0; i < in.size(); ++i) {
    const double x = in.x[i], y = in.y[i], z = in.z[i];
    if (!std::isfinite(x) || !std::isfinite(y) || !std::isfinite(z)) continue;
    column[i] = static_cast<std::uint16_t>(lidar.column_of(std::atan2(y, x)));
    ring[i] = static_cast<std::uint16_t>(lidar.ring_of(std::atan2(z, std::hypot(x, y))));
    keep.push_back(i);
  }
  std::stable_sort(keep.begin(), keep.end(), [&](std::size_t a, std::size_t b) {
    return column[a] != column[b] ? column[a] < column[b] : ring[a] < ring[b];
  });
  PointCloud out;
  out.reserve(keep.size());
  for (const std::size_t i : keep) {
    out.push_back(in.x[i], in.y[i], in.z[i], in.intensity[i],
                  lidar.column_time_offset_ns(column[i]), ring[i], column[i]);
  }
  out.stamp = stamp;
  out.frame_id = "lidar";
  return out;
}

std::vector<std::vector<Stamp>> image_stamps_of(const NuScenesScene& scene,
                                                const data::RigCalibration& rig,
                                                const Clock& clock) {
  std::vector<std::vector<Stamp>> stamps(rig.cameras.size());
  for (const auto& s : scene.samples) {
    for (const auto& c : s.cameras) {
      auto& v = stamps[*rig.find_camera(c.channel)];
      ensure<InputError>(v.empty() || clock.image(c) > v.back(),
                         "nuScenes scene '{}': {} key frames are not in time order at '{}'",
                         scene.name, c.channel, c.file.string());
      v.push_back(clock.image(c));
    }
  }
  return stamps;
}

void check_same_calibration(const NuScenesScene& scene, const data::RigCalibration& rig) {
  for (const auto& s : scene.samples) {
    for (const auto& c : s.cameras) {
      const auto& cc = rig.cameras[*rig.find_camera(c.channel)];
      const bool same = c.width == cc.camera.width() && c.height == cc.camera.height() &&
                        c.K(0, 0) == cc.camera.fx() && c.K(1, 1) == cc.camera.fy() &&
                        c.T_E_S.translation().isApprox(cc.T_B_C.translation(), 1e-9) &&
                        c.T_E_S.rotation().isApprox(cc.T_B_C.rotation(), 1e-9);
      ensure<InputError>(same,
                         "nuScenes scene '{}': the calibration of {} changes at '{}' (one "
                         "calibration per scene is supported)",
                         scene.name, c.channel, c.file.string());
    }
  }
}

data::CameraFrame load_camera(const NuScenesSensorFrame& f, std::size_t index, Stamp stamp) {
  data::CameraFrame frame;
  frame.index = index;
  frame.camera = f.channel;
  frame.stamp = stamp;
  frame.image = read_image(f.file, 1);  // BGR8
  ensure<InputError>(frame.image.cols == f.width && frame.image.rows == f.height,
                     "nuScenes image '{}' is {}x{}, sample_data says width {} height {}",
                     f.file.string(), frame.image.cols, frame.image.rows, f.width, f.height);
  return frame;
}

std::string samples_csv(const NuScenesScene& scene) {
  std::string csv = "index,sample_token,timestamp_us,lidar_file\n";
  for (std::size_t i = 0; i < scene.samples.size(); ++i) {
    const auto& s = scene.samples[i];
    csv += fmt::format("{},{},{},{}\n", i, s.token, s.lidar.timestamp_us,
                       fs::relative(s.lidar.file, scene.root).generic_string());
  }
  return csv;
}

}  // namespace

NuScenesImportSummary import_nuscenes(const NuScenesImportOptions& o, const Taxonomy& taxonomy) {
  const NuScenesScene scene = read_nuscenes(o.root, o.scene);
  ensure<InputError>(!scene.samples.empty(), "nuScenes scene '{}' has no samples", scene.name);
  NuScenesImportSummary sum;
  sum.scene = scene.name;
  sum.scenes_in_root = scene.all_scenes.size();
  const LabelMapping mapping = load_label_mapping(o.mapping, taxonomy);
  for (const auto& s : scene.samples) {
    for (const auto& l : map_box_classes(s.boxes, mapping)) sum.unmapped_boxes += l ? 0 : 1;
    sum.boxes += s.boxes.size();
  }
  const data::RigCalibration rig = rig_of(scene);
  check_same_calibration(scene, rig);
  Clock clock;
  clock.sweep_ns = rig.lidar.sweep_duration_ns();
  clock.t0_ns = scene.ego_poses.front().stamp - clock.sweep_ns;
  std::vector<Stamp> scan_stamps;
  for (const auto& s : scene.samples) scan_stamps.push_back(clock.scan(s.lidar));
  const Trajectory traj = trajectory_of(scene, clock, scan_stamps.front());
  SequenceInfo info;
  info.name = "nuscenes-" + scene.name;
  info.source = fmt::format("nuScenes {} {} (semfuse import nuscenes; stamps: ns since {} us)",
                            scene.version, scene.name, clock.t0_ns / 1000);
  info.duration_s = to_seconds(scan_stamps.back() - scan_stamps.front()) + 1.0 / rig.lidar.rate_hz;
  info.taxonomy = taxonomy.name();
  for (std::size_t i = 0; i < taxonomy.size(); ++i) info.class_names.push_back(taxonomy[i].name);
  SequenceWriter w(o.out, info, rig, traj, scan_stamps, image_stamps_of(scene, rig, clock));
  std::vector<std::size_t> per_camera(rig.cameras.size(), 0);
  for (std::size_t i = 0; i < scene.samples.size(); ++i) {
    const NuScenesSample& s = scene.samples[i];
    data::LidarScan scan;
    scan.index = i;
    scan.cloud = to_sequence_cloud(read_nuscenes_lidar(s.lidar.file), rig.lidar, scan_stamps[i]);
    w.write_scan(scan);
    for (const auto& c : s.cameras) {
      const std::size_t cam = *rig.find_camera(c.channel);
      w.write_image(cam, load_camera(c, per_camera[cam]++, clock.image(c)));
      ++sum.images;
    }
  }
  write_file_atomic(o.out / "nuscenes_samples.csv", samples_csv(scene));
  w.finish(nullptr);
  sum.scans = scene.samples.size();
  sum.cameras = rig.cameras.size();
  return sum;
}

}  // namespace semfuse::io
