#include "naive_cloud_scene.hpp"

#include <cmath>
#include <numbers>
#include <random>

#include "semfuse/core/lidar_model.hpp"

namespace semfuse::fusion::testing {

Pose camera_looking(double yaw, double pitch, const Eigen::Vector3d& t_B) {
  // Camera axes (x right, y down, z forward) for a camera looking along base +x.
  Eigen::Matrix3d R_B_C0;
  R_B_C0.col(0) = -Eigen::Vector3d::UnitY();
  R_B_C0.col(1) = -Eigen::Vector3d::UnitZ();
  R_B_C0.col(2) = Eigen::Vector3d::UnitX();
  const Eigen::Matrix3d R = (Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()) *
                             Eigen::AngleAxisd(-pitch, Eigen::Vector3d::UnitY()))
                                .toRotationMatrix() *
                            R_B_C0;
  return {Eigen::Quaterniond(R), t_B};
}

std::unique_ptr<CloudScene> make_cloud_scene(const CloudSceneOptions& o) {
  auto scene = std::make_unique<CloudScene>();
  std::mt19937 rng(o.seed);
  std::uniform_real_distribution<float> unit(0.f, 1.f);
  const std::size_t C = o.classes;
  const Stamp t0 = from_seconds(100.0);

  // Scan: ring-major like Ouster's point order, one time offset per column.
  PointCloud& pc = scene->points_L;
  pc.stamp = t0;
  pc.reserve(static_cast<std::size_t>(o.rings) * o.columns);
  for (int r = 0; r < o.rings; ++r) {
    const double elev = (45.0 - 90.0 * (r + 0.5) / o.rings) * std::numbers::pi / 180.0;
    for (int c = 0; c < o.columns; ++c) {
      const double az = std::numbers::pi - 2.0 * std::numbers::pi * (c + 0.5) / o.columns;
      // Walls of a yard (radius varying with azimuth), ground 1.5 m below, random objects.
      double range = 12.0 + 5.0 * std::sin(3.0 * az) + 0.05 * unit(rng);
      if (elev < 0) range = std::min(range, 1.5 / std::sin(-elev));
      // Objects: pillars in every fifth 11° sector, boxes on the ground in others.
      const int sector = c * 32 / o.columns;
      if (sector % 5 == 0) range = std::min(range, 6.0 + 0.5 * (sector % 3));
      if (sector % 7 == 3 && elev < -0.05 && elev > -0.35) range = std::min(range, 4.5);
      if (unit(rng) < 0.01f) range *= 0.3 + 0.6 * unit(rng);          // sparse clutter
      if (elev > 0.5) range = std::min(range, 4.0 / std::sin(elev));  // a roof
      const auto t_ns = static_cast<std::int32_t>(o.sweep_s * 1e9 * c / o.columns);
      pc.push_back(static_cast<float>(range * std::cos(elev) * std::cos(az)),
                   static_cast<float>(range * std::cos(elev) * std::sin(az)),
                   static_cast<float>(range * std::sin(elev)), 100.f, t_ns,
                   static_cast<std::uint16_t>(r), static_cast<std::uint16_t>(c));
    }
  }
  const std::size_t n = pc.size();
  scene->lidar.resize(n, C);
  for (std::size_t i = 0; i < n; ++i) {
    float* row = scene->lidar.row(i);
    float sum = 0.f;
    for (std::size_t k = 0; k < C; ++k) sum += row[k] = unit(rng) + 1e-3f;
    for (std::size_t k = 0; k < C; ++k) row[k] /= sum;
  }

  // Platform: yawing and moving forward, poses at 100 Hz around the scan.
  for (int j = -20; j <= 40; ++j) {
    const double t = 0.01 * j;
    scene->T_W_B.push_back(
        t0 + from_seconds(t),
        Pose::from_rpy(0, 0, o.yaw_rate_rad_s * t, Eigen::Vector3d(o.speed_m_s * t, 0.0, 1.5)));
  }
  scene->T_B_L = Pose::translation_only(Eigen::Vector3d(0.0, 0.0, 0.1));

  // Cameras: two stacked RGB (forward, 45° down), a thermal camera forward.
  const double deg = std::numbers::pi / 180.0;
  const Distortion lens =
      o.distortion ? Distortion{-0.055, 0.065, 0.0007, -0.0004, -0.02} : Distortion{};
  const PinholeCamera rgb(848, 480, 425.0, 424.0, 421.5, 241.2, lens);
  const PinholeCamera thermal = PinholeCamera::from_fov(640, 512, 50.0 * deg);
  const Pose poses[3] = {camera_looking(0.0, 0.0, Eigen::Vector3d(0.1, 0.0, 0.0)),
                         camera_looking(0.0, -45.0 * deg, Eigen::Vector3d(0.1, 0.0, -0.05)),
                         camera_looking(0.0, -10.0 * deg, Eigen::Vector3d(0.1, 0.05, 0.0))};
  scene->images.resize(2);
  std::minstd_rand fast(o.seed + 7);
  for (auto& image : scene->images) {
    image.resize(848 / o.probability_downscale, 480 / o.probability_downscale, C);
    float* p = image.data();
    for (std::size_t px = 0; px < image.pixels(); ++px, p += C) {
      float sum = 0.f;
      for (std::size_t k = 0; k < C; ++k) sum += p[k] = static_cast<float>(fast() % 1024) + 1.f;
      for (std::size_t k = 0; k < C; ++k) p[k] /= sum;
    }
  }
  scene->detections.resize(3);
  for (int k = 0; k < 3; ++k) {
    const PinholeCamera& cam = k < 2 ? rgb : thermal;
    for (int b = 0; b < o.boxes_per_camera; ++b) {
      const float w = 30.f + 120.f * unit(rng), h = 40.f + 160.f * unit(rng);
      const float x0 = unit(rng) * (cam.width() - w), y0 = unit(rng) * (cam.height() - h);
      Detection d;
      d.box = {x0, y0, x0 + w, y0 + h};
      d.label =
          static_cast<Label>(std::min<std::size_t>(C - 1, static_cast<std::size_t>(unit(rng) * C)));
      d.score = 0.5f + 0.5f * unit(rng);
      scene->detections[k].push_back(d);
    }
  }
  const Stamp tc = t0 + from_seconds(0.5 * o.sweep_s);
  scene->cameras.push_back({"rgb0", rgb, poses[0], tc, &scene->images[0], &scene->detections[0]});
  scene->cameras.push_back(
      {"rgb1", rgb, poses[1], tc + from_millis(3), &scene->images[1], &scene->detections[1]});
  scene->cameras.push_back(
      {"thermal", thermal, poses[2], tc - from_millis(20), nullptr, &scene->detections[2]});
  if (o.compact_images) {
    scene->compact.resize(2);
    for (int k = 0; k < 2; ++k) {
      scene->compact[k].assign(scene->images[k]);
      scene->cameras[k].probabilities = nullptr;
      scene->cameras[k].compact_probabilities = &scene->compact[k];
    }
  }
  return scene;
}

}  // namespace semfuse::fusion::testing
