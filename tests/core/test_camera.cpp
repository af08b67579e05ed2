#include <gtest/gtest.h>

#include <opencv2/calib3d.hpp>
#include <random>

#include "semfuse/core/camera.hpp"
#include "semfuse/core/error.hpp"

namespace semfuse {
namespace {

// KITTI-like intrinsics with a realistic plumb-bob lens.
PinholeCamera distorted_camera() {
  return {848, 480, 425.0, 424.0, 421.5, 241.2, Distortion{-0.055, 0.065, 0.0007, -0.0004, -0.02}};
}

TEST(Camera, ProjectMatchesOpenCvProjectPoints) {
  const PinholeCamera cam = distorted_camera();
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> xy(-0.8, 0.8), z(0.5, 40.0);
  std::vector<cv::Point3d> pts;
  for (int i = 0; i < 500; ++i) {
    const double d = z(rng);
    pts.emplace_back(xy(rng) * d, xy(rng) * d * 0.6, d);
  }
  cv::Mat K(3, 3, CV_64F), dist = (cv::Mat_<double>(1, 5) << -0.055, 0.065, 0.0007, -0.0004, -0.02);
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) K.at<double>(r, c) = cam.K()(r, c);
  std::vector<cv::Point2d> ref;
  cv::projectPoints(pts, cv::Vec3d(0, 0, 0), cv::Vec3d(0, 0, 0), K, dist, ref);
  for (std::size_t i = 0; i < pts.size(); ++i) {
    Eigen::Vector2d uv;
    ASSERT_TRUE(cam.project(Eigen::Vector3d(pts[i].x, pts[i].y, pts[i].z), &uv));
    EXPECT_NEAR(uv.x(), ref[i].x, 1e-6);
    EXPECT_NEAR(uv.y(), ref[i].y, 1e-6);
  }
}

TEST(Camera, UnprojectInvertsProjectWithDistortion) {
  const PinholeCamera cam = distorted_camera();
  for (int v = 0; v < cam.height(); v += 37) {
    for (int u = 0; u < cam.width(); u += 41) {
      const Eigen::Vector2d uv(u + 0.25, v + 0.75);
      const Eigen::Vector3d p = cam.unproject(uv, 7.5);
      EXPECT_NEAR(p.z(), 7.5, 1e-12);
      Eigen::Vector2d back;
      ASSERT_TRUE(cam.project(p, &back));
      EXPECT_NEAR((back - uv).norm(), 0.0, 1e-6) << u << "," << v;
    }
  }
}

TEST(Camera, BehindCameraAndOutsideImage) {
  const PinholeCamera cam = PinholeCamera::from_fov(640, 480, 1.5);
  Eigen::Vector2d uv;
  EXPECT_FALSE(cam.project(Eigen::Vector3d(0, 0, -1), &uv));
  EXPECT_FALSE(cam.project(Eigen::Vector3d(1, 0, 0), &uv));
  ASSERT_TRUE(cam.project(Eigen::Vector3d(0, 0, 5), &uv));
  EXPECT_TRUE(cam.in_image(uv));
  EXPECT_NEAR(uv.x(), 319.5, 1e-12);
  ASSERT_TRUE(cam.project(Eigen::Vector3d(100, 0, 1), &uv));
  EXPECT_FALSE(cam.in_image(uv));
  EXPECT_TRUE(cam.in_image(Eigen::Vector2d(-0.5, -0.5)));
  EXPECT_FALSE(cam.in_image(Eigen::Vector2d(639.5, 10)));
}

TEST(Camera, FarOffAxisRaysDoNotFoldBackIntoTheImage) {
  // Strong barrel distortion: without the monotonic-radius limit a point at 80° off axis would
  // be mapped back inside the image.
  const PinholeCamera cam(640, 480, 300, 300, 320, 240, Distortion{-0.35, 0.1, 0, 0, 0});
  Eigen::Vector2d uv;
  const bool ok = cam.project(Eigen::Vector3d(std::tan(1.4), 0, 1), &uv);
  EXPECT_TRUE(!ok || !cam.in_image(uv));
}

TEST(Camera, ScaledCameraKeepsRaysThroughPixelCorners) {
  const PinholeCamera cam = distorted_camera();
  const PinholeCamera half = cam.scaled(424, 240);
  const Eigen::Vector3d p(1.0, -0.4, 6.0);
  Eigen::Vector2d a, b;
  ASSERT_TRUE(cam.project(p, &a));
  ASSERT_TRUE(half.project(p, &b));
  EXPECT_NEAR((a.x() + 0.5) * 0.5, b.x() + 0.5, 1e-9);
  EXPECT_NEAR((a.y() + 0.5) * 0.5, b.y() + 0.5, 1e-9);
}

TEST(Camera, RejectsBadIntrinsics) {
  EXPECT_THROW(PinholeCamera(0, 480, 1, 1, 0, 0), InputError);
  EXPECT_THROW(PinholeCamera(640, 480, -1, 1, 0, 0), InputError);
}

}  // namespace
}  // namespace semfuse
