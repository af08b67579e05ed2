#include <gtest/gtest.h>

#include <random>

#include "semfuse/core/pose.hpp"

namespace semfuse {
namespace {

Pose random_pose(std::mt19937& rng) {
  std::normal_distribution<double> n(0.0, 1.0);
  Eigen::Quaterniond q(n(rng), n(rng), n(rng), n(rng));
  return {q.normalized(), Eigen::Vector3d(n(rng), n(rng), n(rng)) * 5.0};
}

TEST(Pose, InverseComposesToIdentity) {
  std::mt19937 rng(1);
  for (int i = 0; i < 100; ++i) {
    const Pose T = random_pose(rng);
    EXPECT_TRUE(is_approx(T * T.inverse(), Pose(), 1e-12, 1e-12));
    EXPECT_TRUE(is_approx(T.inverse() * T, Pose(), 1e-12, 1e-12));
  }
}

TEST(Pose, ComposeMatchesMatrixProduct) {
  std::mt19937 rng(2);
  const Pose a = random_pose(rng), b = random_pose(rng);
  const Eigen::Vector3d p(0.3, -1.2, 4.0);
  EXPECT_TRUE(((a * b) * p).isApprox(a * (b * p), 1e-12));
  EXPECT_TRUE((a * b).matrix().isApprox(a.matrix() * b.matrix(), 1e-12));
  EXPECT_TRUE(is_approx(Pose::from_matrix(a.matrix()), a, 1e-12, 1e-12));
}

TEST(Pose, InterpolationEndpointsAndMidpoint) {
  std::mt19937 rng(3);
  for (int i = 0; i < 50; ++i) {
    const Pose a = random_pose(rng), b = random_pose(rng);
    EXPECT_TRUE(is_approx(interpolate(a, b, 0.0), a, 1e-9, 1e-12));
    EXPECT_TRUE(is_approx(interpolate(a, b, 1.0), b, 1e-9, 1e-12));
    const Pose m = interpolate(a, b, 0.5);
    // The midpoint is equally far (in rotation angle) from both ends, and its translation is the
    // mean.
    const double da = (a.inverse() * m).angle(), db = (m.inverse() * b).angle();
    EXPECT_NEAR(da, db, 1e-9);
    EXPECT_TRUE(m.translation().isApprox(0.5 * (a.translation() + b.translation()), 1e-12));
  }
}

TEST(Pose, InterpolationIsConsistentUnderInverse) {
  // Interpolating between inverses of the relative motion walks the same geodesic backwards.
  std::mt19937 rng(4);
  const Pose a = random_pose(rng), b = random_pose(rng);
  for (double s : {0.1, 0.25, 0.6, 0.9}) {
    const Pose fwd = interpolate(a, b, s);
    const Pose bwd = interpolate(b, a, 1.0 - s);
    EXPECT_TRUE(is_approx(fwd, bwd, 1e-9, 1e-9)) << "s=" << s;
  }
}

TEST(Pose, RotationInterpolationHasConstantAngularRate) {
  const Pose a;
  const Pose b = Pose::from_rpy(0, 0, 1.2, Eigen::Vector3d::Zero());
  for (double s : {0.25, 0.5, 0.75}) {
    EXPECT_NEAR(interpolate(a, b, s).angle(), 1.2 * s, 1e-12);
  }
  // Extrapolation continues the same rotation.
  EXPECT_NEAR(interpolate(a, b, 1.5).angle(), 1.8, 1e-9);
}

}  // namespace
}  // namespace semfuse
