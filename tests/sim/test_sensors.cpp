// Sensors: LiDAR timing and motion distortion against the trajectory, consistency of LiDAR GT
// with camera GT (projections land on pixels of the same class), depth, thermal, boxes,
// determinism, and the GT voxel map against a naive reference.

#include <gtest/gtest.h>

#include <map>
#include <tuple>

#include "semfuse/core/error.hpp"
#include "semfuse/eval/gt_voxel_map.hpp"
#include "semfuse/sim/random.hpp"
#include "sim_test_util.hpp"

namespace semfuse::sim {
namespace {

using test::small_config;

const Simulator& shared_sim() {
  static const Simulator sim(small_config(), io::default_taxonomy());  // built once for this file
  return sim;
}

TEST(Lidar, PointsCarryColumnTimesRingsAndLabels) {
  const Simulator& sim = shared_sim();
  const LidarModel& lm = sim.calibration().lidar;
  ASSERT_EQ(sim.num_scans(), 20u);  // 2 s at 10 Hz, complete sweeps only
  const data::LidarScan scan = sim.render_scan(5);
  const PointCloud& c = scan.cloud;
  EXPECT_EQ(c.stamp, sim.scan_stamps()[5]);
  ASSERT_TRUE(c.has_time() && c.has_ring() && c.has_column() && c.has_intensity());
  ASSERT_EQ(scan.gt_labels.size(), c.size());
  EXPECT_GT(c.size(), 30000u);  // half the beams look at the sky from 4–15 m
  EXPECT_LT(c.size(), static_cast<std::size_t>(lm.rings() * lm.columns));
  for (std::size_t i = 0; i < c.size(); ++i) {
    ASSERT_EQ(c.time_offset_ns[i], lm.column_time_offset_ns(c.column[i]));
    const float r = c.point(i).norm();
    ASSERT_GE(r, lm.min_range_m - 0.1);
    ASSERT_LE(r, lm.max_range_m + 0.1);
    ASSERT_GE(c.intensity[i], 0.f);
    ASSERT_LE(c.intensity[i], 1.f);
    // Direction matches the beam of (ring, column).
    const double el = std::asin(c.z[i] / r);
    ASSERT_NEAR(el, lm.beam_elevation_rad[c.ring[i]], 1e-3);
    ASSERT_EQ(lm.column_of(std::atan2(c.y[i], c.x[i])), c.column[i]);
    ASSERT_NE(scan.gt_labels[i], sim.scene().sky_label);
  }
  EXPECT_GT(c.time_offset_ns.back(), 90'000'000);  // the sweep spans ~100 ms
}

TEST(Lidar, PointsAreMotionDistortedLikeARealSweep) {
  // Each point, placed with the pose at its own capture time, lies on the surface the simulator
  // hit; placed with the sweep-start pose instead (no motion compensation) it does not.
  const Simulator& sim = shared_sim();
  const std::size_t i = 10;
  const data::LidarScan scan = sim.render_scan(i);
  auto view = sim.ray_caster().make_view();
  const Pose& T_B_L = sim.calibration().T_B_L;
  const PointCloud& c = scan.cloud;
  const Pose T_W_L0 = sim.trajectory().at(c.stamp) * T_B_L;
  int checked = 0, on_surface = 0;
  double displacement = 0;
  for (std::size_t k = 0; k < c.size(); k += 97) {
    const Stamp t = c.point_stamp(k);
    view->set_time(static_cast<double>(t - sim.config().start_stamp) * 1e-9);
    const Pose T_W_L = sim.trajectory().at(t) * T_B_L;
    const Eigen::Vector3d p_W = T_W_L * c.point(k).cast<double>();
    const Eigen::Vector3d o = T_W_L.translation();
    const Eigen::Vector3f d = (p_W - o).normalized().cast<float>();
    const RayHit h = view->intersect1(o.cast<float>(), d, 0.2f, 100.f);
    ++checked;
    if (h.hit &&
        std::abs(h.t - c.point(k).norm()) < 5 * sim.config().lidar.range_noise_sigma_m + 0.02) {
      ++on_surface;
    }
    displacement += (T_W_L0 * c.point(k).cast<double>() - p_W).norm();
  }
  EXPECT_GT(on_surface, checked * 97 / 100) << on_surface << " of " << checked;
  // The UAV flies ≥ 1.5 m/s and turns: over a 100 ms sweep points move cm to dm if uncompensated.
  EXPECT_GT(displacement / checked, 0.03);
}

TEST(Sensors, LidarGroundTruthProjectsOntoCameraPixelsOfTheSameClass) {
  // Paper eq. 1: T_C_L = T_C_B · T_B(tc)_B(ts) · T_B_L per point. Visible points (depth agrees
  // with the rendered depth) must land on a pixel with the same GT label, for every camera.
  const Simulator& sim = shared_sim();
  const data::LidarScan scan = sim.render_scan(8);
  const Pose& T_B_L = sim.calibration().T_B_L;
  for (std::size_t cam = 0; cam < sim.num_cameras(); ++cam) {
    const data::CameraCalibration& cc = sim.calibration().cameras[cam];
    // The frame closest to the sweep middle.
    const Stamp mid = scan.cloud.stamp + 50'000'000;
    std::size_t best = 0;
    for (std::size_t k = 0; k < sim.num_images(cam); ++k) {
      if (std::abs(sim.image_stamps(cam)[k] - mid) < std::abs(sim.image_stamps(cam)[best] - mid))
        best = k;
    }
    const data::CameraFrame img = sim.render_image(cam, best);
    const Pose T_C_B = cc.T_B_C.inverse();
    int tested = 0, agree = 0;
    for (std::size_t k = 0; k < scan.cloud.size(); ++k) {
      const Stamp ts = scan.cloud.point_stamp(k);
      const Pose T_C_L = T_C_B * sim.trajectory().relative(img.stamp, ts) * T_B_L;
      const Eigen::Vector3d p_C = T_C_L * scan.cloud.point(k).cast<double>();
      Eigen::Vector2d uv;
      if (!cc.camera.project(p_C, &uv) || !cc.camera.in_image(uv, 1.0)) continue;
      const int u = static_cast<int>(std::lround(uv.x())),
                v = static_cast<int>(std::lround(uv.y()));
      // Only points the camera sees (not occluded, not on a moving object that moved).
      const Label obs = img.gt_labels.at<std::uint8_t>(v, u);
      if (!img.depth_mm.empty()) {
        const double z = img.depth_mm.at<std::uint16_t>(v, u) * 1e-3;
        if (z <= 0 || std::abs(z - p_C.z()) > 0.05 * p_C.z() + 0.1) continue;
      }
      ++tested;
      agree += obs == scan.gt_labels[k];
    }
    EXPECT_GT(tested, 100) << cc.name;
    // Without depth (thermal) occluded points are included: allow more disagreement there.
    const double need = img.depth_mm.empty() ? 0.85 : 0.97;
    EXPECT_GT(agree, need * tested) << cc.name << ": " << agree << " of " << tested;
  }
}

TEST(Sensors, CameraImagesDepthThermalAndBoxesAreWellFormed) {
  const Simulator& sim = shared_sim();
  const Taxonomy& tax = sim.taxonomy();
  std::size_t boxes = 0;
  for (std::size_t cam = 0; cam < sim.num_cameras(); ++cam) {
    const data::CameraCalibration& cc = sim.calibration().cameras[cam];
    for (std::size_t i = 0; i < sim.num_images(cam); i += 5) {
      const data::CameraFrame img = sim.render_image(cam, i);
      EXPECT_EQ(img.stamp, sim.image_stamps(cam)[i]);
      ASSERT_EQ(img.gt_labels.cols, cc.camera.width());
      ASSERT_EQ(img.gt_labels.rows, cc.camera.height());
      if (cc.kind == SensorKind::kThermal) {
        ASSERT_EQ(img.image.type(), CV_8UC1);
        ASSERT_EQ(img.thermal_raw.type(), CV_16UC1);
        double lo, hi;
        cv::minMaxLoc(img.image, &lo, &hi);
        EXPECT_LE(lo, 5);  // AGC uses the full 8-bit range
        EXPECT_GE(hi, 250);
        // People are warmer than the road they walk next to (raw = centi-Kelvin).
        for (const data::GtBox& b : img.gt_boxes) {
          if (b.label != tax.index_of("person")) continue;
          const int u = static_cast<int>(b.box.cx()), v = static_cast<int>(b.box.cy());
          if (img.gt_labels.at<std::uint8_t>(v, u) != b.label) continue;
          EXPECT_GT(img.thermal_raw.at<std::uint16_t>(v, u), (273.15 + 28.0) * 100);
        }
      } else {
        ASSERT_EQ(img.image.type(), CV_8UC3);
        ASSERT_EQ(img.depth_mm.type(), CV_16UC1);
        int valid = 0;
        for (int v = 0; v < img.depth_mm.rows; ++v) {
          for (int u = 0; u < img.depth_mm.cols; ++u) {
            const std::uint16_t z = img.depth_mm.at<std::uint16_t>(v, u);
            valid += z > 0;
            ASSERT_LE(z, cc.depth_max_m * 1000 * 1.2);
            if (img.gt_labels.at<std::uint8_t>(v, u) == sim.scene().sky_label) {
              ASSERT_EQ(z, 0);
            }
          }
        }
        EXPECT_GT(valid, img.depth_mm.total() / 10);  // sky and > 20 m are invalid
      }
      for (const data::GtBox& b : img.gt_boxes) {
        ++boxes;
        EXPECT_GE(b.box.x0, 0.f);
        EXPECT_LE(b.box.x1, static_cast<float>(cc.camera.width()));
        EXPECT_LE(static_cast<float>(b.visible_pixels), b.box.area());
        EXPECT_GE(b.visible_pixels, static_cast<std::uint32_t>(sim.config().min_box_pixels));
      }
    }
  }
  EXPECT_GT(boxes, 10u);
}

TEST(Sensors, SameSeedRendersIdenticalFramesOtherSeedDiffers) {
  const Simulator& a = shared_sim();
  const Simulator b(small_config(7), io::default_taxonomy());
  const Simulator c(small_config(8), io::default_taxonomy());
  const data::LidarScan sa = a.render_scan(3), sb = b.render_scan(3), sc = c.render_scan(3);
  EXPECT_EQ(sa.cloud.x, sb.cloud.x);
  EXPECT_EQ(sa.cloud.intensity, sb.cloud.intensity);
  EXPECT_EQ(sa.gt_labels, sb.gt_labels);
  EXPECT_NE(sa.cloud.x, sc.cloud.x);
  for (std::size_t cam = 0; cam < a.num_cameras(); ++cam) {
    const data::CameraFrame ia = a.render_image(cam, 4), ib = b.render_image(cam, 4);
    EXPECT_EQ(cv::norm(ia.image, ib.image, cv::NORM_INF), 0.0);
    EXPECT_EQ(cv::norm(ia.gt_labels, ib.gt_labels, cv::NORM_INF), 0.0);
    if (!ia.depth_mm.empty()) {
      EXPECT_EQ(cv::norm(ia.depth_mm, ib.depth_mm, cv::NORM_INF), 0.0);
    }
  }
  // Rendering order must not matter (frames are pure functions of their index).
  const data::LidarScan again = a.render_scan(3);
  EXPECT_EQ(again.cloud.y, sa.cloud.y);
}

TEST(GtVoxelMap, MatchesNaiveMajorityVote) {
  const Simulator& sim = shared_sim();
  eval::GtVoxelAccumulator acc(0.25, sim.taxonomy().size());
  std::map<std::tuple<int, int, int>, std::map<int, int>> naive;
  const Pose& T_B_L = sim.calibration().T_B_L;
  for (std::size_t i : {2u, 9u}) {
    const data::LidarScan s = sim.render_scan(i);
    acc.add(s, sim.trajectory(), T_B_L);
    for (std::size_t k = 0; k < s.cloud.size(); ++k) {
      const Pose T_W_L = sim.trajectory().at(s.cloud.point_stamp(k)) * T_B_L;
      const Eigen::Vector3d p =
          T_W_L.rotation_matrix() * s.cloud.point(k).cast<double>() + T_W_L.translation();
      const auto key = std::make_tuple(static_cast<int>(std::floor(p.x() / 0.25)),
                                       static_cast<int>(std::floor(p.y() / 0.25)),
                                       static_cast<int>(std::floor(p.z() / 0.25)));
      ++naive[key][s.gt_labels[k]];
    }
  }
  const data::GtVoxelMap map = acc.result();
  ASSERT_EQ(map.voxels.size(), naive.size());
  std::size_t mismatches = 0;
  for (const data::GtVoxel& v : map.voxels) {
    const auto it = naive.find(std::make_tuple(v.ix, v.iy, v.iz));
    ASSERT_NE(it, naive.end());
    int best = -1, best_n = 0, total = 0;
    for (const auto& [label, n] : it->second) {
      total += n;
      if (n > best_n) {
        best_n = n;
        best = label;
      }
    }
    mismatches += (v.label != best) || (static_cast<int>(v.points) != total);
  }
  EXPECT_EQ(mismatches, 0u);
  EXPECT_TRUE(std::is_sorted(map.voxels.begin(), map.voxels.end(),
                             [](const data::GtVoxel& a, const data::GtVoxel& b) {
                               return std::tie(a.ix, a.iy, a.iz) < std::tie(b.ix, b.iy, b.iz);
                             }));
}

}  // namespace
}  // namespace semfuse::sim
