#pragma once
// Readers for the KITTI object samples in ../shared/data (tests only): label_2 boxes, calib and
// velodyne scans, plus the 3D-box test "is this LiDAR point inside a labelled car?".

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <vector>

#include <opencv2/imgcodecs.hpp>

#include "semfuse/core/detection.hpp"
#include "semfuse/core/point_cloud.hpp"
#include "semfuse/core/probabilities.hpp"
#include "semfuse/io/kitti.hpp"

namespace semfuse::testing {

/// One line of a KITTI label_2 file.
struct KittiObject {
  std::string type;
  float truncation = 0;
  int occlusion = 0;
  Box2f box;
  float h = 0, w = 0, l = 0;        // metres
  Eigen::Vector3d bottom_center_C;  // rectified camera frame
  double ry = 0;
  /// KITTI "moderate" difficulty: box height ≥ 25 px, occlusion ≤ 1, truncation ≤ 0.3.
  [[nodiscard]] bool moderate() const {
    return box.height() >= 25.f && occlusion <= 1 && truncation <= 0.3f;
  }
};

inline std::vector<KittiObject> read_kitti_labels(const std::filesystem::path& p) {
  std::vector<KittiObject> out;
  std::ifstream in(p);
  std::string line;
  while (std::getline(in, line)) {
    std::istringstream ss(line);
    KittiObject o;
    float alpha = 0, x = 0, y = 0, z = 0;
    ss >> o.type >> o.truncation >> o.occlusion >> alpha >> o.box.x0 >> o.box.y0 >> o.box.x1 >>
        o.box.y1 >> o.h >> o.w >> o.l >> x >> y >> z >> o.ry;
    o.bottom_center_C = {x, y, z};
    if (!ss.fail()) out.push_back(o);
  }
  return out;
}

/// KITTI object calibration: P2 and the velodyne → rectified-camera transform.
struct KittiCalib {
  Eigen::Matrix<double, 3, 4> P2;
  Eigen::Matrix4d T_rect_velo = Eigen::Matrix4d::Identity();  // R0_rect · Tr_velo_to_cam
  /// Pixel of a velodyne point; false when behind the camera.
  [[nodiscard]] bool project(const Eigen::Vector3d& p_L, Eigen::Vector2d* uv,
                             Eigen::Vector3d* p_C = nullptr) const {
    const Eigen::Vector4d pc = T_rect_velo * p_L.homogeneous();
    if (p_C) *p_C = pc.head<3>();
    if (pc.z() < 0.5) return false;
    const Eigen::Vector3d q = P2 * pc;
    *uv = q.head<2>() / q.z();
    return true;
  }
};

inline KittiCalib read_kitti_calib(const std::filesystem::path& p) {
  std::map<std::string, std::vector<double>> rows;
  std::ifstream in(p);
  std::string line;
  while (std::getline(in, line)) {
    const auto colon = line.find(':');
    if (colon == std::string::npos) continue;
    std::istringstream ss(line.substr(colon + 1));
    std::vector<double> v;
    double d = 0;
    while (ss >> d) v.push_back(d);
    rows[line.substr(0, colon)] = v;
  }
  KittiCalib c;
  for (int i = 0; i < 12; ++i) c.P2(i / 4, i % 4) = rows.at("P2")[static_cast<std::size_t>(i)];
  Eigen::Matrix4d R0 = Eigen::Matrix4d::Identity(), Tr = Eigen::Matrix4d::Identity();
  for (int i = 0; i < 9; ++i) R0(i / 3, i % 3) = rows.at("R0_rect")[static_cast<std::size_t>(i)];
  for (int i = 0; i < 12; ++i) {
    Tr(i / 4, i % 4) = rows.at("Tr_velo_to_cam")[static_cast<std::size_t>(i)];
  }
  c.T_rect_velo = R0 * Tr;
  return c;
}

/// A KITTI velodyne .bin (float32 x, y, z, reflectance), read by the project's own reader.
inline PointCloud read_kitti_scan(const std::filesystem::path& p) {
  return io::read_kitti_velodyne(p);
}

/// True when a rectified-camera point lies inside the object's 3D box (shrunk by `margin_m`).
inline bool inside_box(const KittiObject& o, const Eigen::Vector3d& p_C, double margin_m = 0.1) {
  // KITTI: box bottom centre (x, y, z), y down; ry rotates about the camera y axis.
  const Eigen::Vector3d d = p_C - o.bottom_center_C;
  const double c = std::cos(o.ry), s = std::sin(o.ry);
  const double x_obj = c * d.x() - s * d.z();  // along the length
  const double z_obj = s * d.x() + c * d.z();  // along the width
  return std::abs(x_obj) <= o.l / 2 - margin_m && std::abs(z_obj) <= o.w / 2 - margin_m &&
         d.y() <= -margin_m && d.y() >= -o.h + margin_m;
}

/// The argmax label of the segmented camera image at every LiDAR point of KITTI object frame
/// `frame` (under `kitti`) that lies inside a labelled Car box; `segment` maps the image to
/// probabilities at camera resolution.
template <typename Segment>
std::vector<Label> car_point_labels(const std::filesystem::path& kitti, const std::string& frame,
                                    Segment&& segment) {
  const cv::Mat img = cv::imread((kitti / "image_2" / (frame + ".png")).string());
  const ProbabilityImage p = segment(img);
  if (p.width() != img.cols || p.height() != img.rows) return {};  // callers check the size
  const auto calib = read_kitti_calib(kitti / "calib" / (frame + ".txt"));
  const auto objects = read_kitti_labels(kitti / "label_2" / (frame + ".txt"));
  const PointCloud scan = read_kitti_scan(kitti / "velodyne" / (frame + ".bin"));
  std::vector<Label> labels;
  for (std::size_t i = 0; i < scan.size(); ++i) {
    Eigen::Vector2d uv;
    Eigen::Vector3d p_C;
    if (!calib.project(scan.point(i).cast<double>(), &uv, &p_C)) continue;
    const int u = static_cast<int>(std::lround(uv.x())), v = static_cast<int>(std::lround(uv.y()));
    if (u < 0 || v < 0 || u >= p.width() || v >= p.height()) continue;
    for (const auto& o : objects) {
      if (o.type == "Car" && inside_box(o, p_C)) labels.push_back(argmax(p.at(u, v), p.classes()));
    }
  }
  return labels;
}

}  // namespace semfuse::testing
