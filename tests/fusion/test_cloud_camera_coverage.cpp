#include <gtest/gtest.h>

#include <Eigen/Core>
#include <cmath>

#include "semfuse/core/error.hpp"
#include "semfuse/fusion/camera_coverage.hpp"

namespace semfuse::fusion {
namespace {

/// A rig with one forward-looking 90° camera (LiDAR frame = base frame).
data::RigCalibration forward_camera_rig() {
  data::RigCalibration rig;
  data::CameraCalibration cam;
  cam.name = "rgb0";
  cam.camera = PinholeCamera::from_fov(200, 100, M_PI / 2);
  Eigen::Matrix4d T = Eigen::Matrix4d::Identity();
  T.block<3, 3>(0, 0) << 0, 0, 1, -1, 0, 0, 0, -1, 0;  // camera z = base x, x = -y, y = -z
  cam.T_B_C = Pose::from_matrix(T);
  rig.cameras.push_back(cam);
  return rig;
}

SemanticCloud cloud_of(const std::vector<Eigen::Vector3f>& pts,
                       const std::vector<std::uint16_t>& sources) {
  SemanticCloud c;
  for (const auto& p : pts) {
    c.points.x.push_back(p.x());
    c.points.y.push_back(p.y());
    c.points.z.push_back(p.z());
  }
  c.sources = sources;
  return c;
}

TEST(CameraCoverage, CountsPointsInViewAndThoseACameraInformed) {
  const data::RigCalibration rig = forward_camera_rig();
  const std::uint16_t cam = camera_source_bit(0), lidar = kSourceLidar;
  const SemanticCloud c =
      cloud_of({{10, 0, 0},    // in view, informed by the camera
                {10, 2, 1},    // in view, LiDAR only
                {10, -3, 0},   // in view, camera + LiDAR
                {-10, 0, 0},   // behind the camera
                {10, 30, 0},   // outside the 90° field of view
                {0.1f, 0, 0},  // closer than min_range
                {NAN, 0, 0}},  // not finite
               {cam, lidar, static_cast<std::uint16_t>(cam | lidar), cam, cam, cam, cam});
  const CameraCoverage cov = camera_coverage(c, rig, {0}, 0.3f, 100.f, 0.1f);
  EXPECT_EQ(cov.in_fov, 3u);
  EXPECT_EQ(cov.covered, 2u);
  EXPECT_NEAR(cov.share(), 2.0 / 3.0, 1e-12);
}

TEST(CameraCoverage, NoCameraMeansNothingInViewAndNoShare) {
  const data::RigCalibration rig = forward_camera_rig();
  const SemanticCloud c = cloud_of({{10, 0, 0}}, {camera_source_bit(0)});
  const CameraCoverage cov = camera_coverage(c, rig, {}, 0.3f, 100.f, 0.1f);
  EXPECT_EQ(cov.in_fov, 0u);
  EXPECT_TRUE(std::isnan(cov.share()));
  EXPECT_THROW((void)camera_coverage(c, rig, {3}, 0.3f, 100.f, 0.1f), InputError);
  CameraCoverage sum;
  sum += CameraCoverage{4, 1};
  sum += CameraCoverage{6, 5};
  EXPECT_DOUBLE_EQ(sum.share(), 0.6);
}

TEST(CameraCoverage, CloudWithoutSourcesCountsViewButNoCoverage) {
  const data::RigCalibration rig = forward_camera_rig();
  const CameraCoverage cov =
      camera_coverage(cloud_of({{10, 0, 0}, {5, 1, 0}}, {}), rig, {0}, 0.3f, 100.f, 0.1f);
  EXPECT_EQ(cov.in_fov, 2u);
  EXPECT_EQ(cov.covered, 0u);
}

}  // namespace
}  // namespace semfuse::fusion
