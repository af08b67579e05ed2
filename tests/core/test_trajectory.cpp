#include <gtest/gtest.h>

#include "semfuse/core/error.hpp"
#include "semfuse/core/trajectory.hpp"

namespace semfuse {
namespace {

// The base moves along x at 1 m/s and yaws at 0.5 rad/s, poses every 100 ms from t = 0 to 1 s.
Trajectory line_trajectory(TrajectoryConfig config = {}) {
  Trajectory traj(config);
  for (int i = 0; i <= 10; ++i) {
    const double t = 0.1 * i;
    traj.push_back(from_seconds(t), Pose::from_rpy(0, 0, 0.5 * t, Eigen::Vector3d(t, 0, 0)));
  }
  return traj;
}

TEST(Trajectory, InterpolatesBetweenSamples) {
  const Trajectory traj = line_trajectory();
  const Pose p = traj.at(from_seconds(0.35));
  EXPECT_NEAR(p.translation().x(), 0.35, 1e-12);
  EXPECT_NEAR(p.angle(), 0.175, 1e-9);
  EXPECT_TRUE(is_approx(traj.at(from_seconds(0.3)), traj.poses()[3].T_W_B, 1e-12, 1e-12));
  EXPECT_TRUE(is_approx(traj.at(traj.end()), traj.poses().back().T_W_B, 1e-12, 1e-12));
}

TEST(Trajectory, RelativeMotionMapsBetweenBaseFrames) {
  const Trajectory traj = line_trajectory();
  const Stamp t0 = from_seconds(0.2), t1 = from_seconds(0.7);
  const Pose T_B1_B0 = traj.relative(t1, t0);
  const Eigen::Vector3d p_B0(1.0, 2.0, 0.5);
  const Eigen::Vector3d p_W = traj.at(t0) * p_B0;
  EXPECT_TRUE((traj.at(t1) * (T_B1_B0 * p_B0)).isApprox(p_W, 1e-12));
}

TEST(Trajectory, ErrorPolicyRejectsOutOfRange) {
  const Trajectory traj = line_trajectory();
  EXPECT_THROW((void)traj.at(from_seconds(-0.01)), RangeError);
  EXPECT_THROW((void)traj.at(from_seconds(1.01)), RangeError);
  EXPECT_FALSE(traj.try_at(from_seconds(1.5)).has_value());
  try {
    (void)traj.at(from_seconds(2.0));
  } catch (const RangeError& e) {
    EXPECT_NE(std::string(e.what()).find("covers [0.000000, 1.000000]"), std::string::npos)
        << e.what();
  }
}

TEST(Trajectory, ClampHoldsEndPoseWithinBound) {
  const Trajectory traj = line_trajectory({OutOfRangePolicy::kClamp, from_millis(50)});
  EXPECT_TRUE(is_approx(traj.at(from_seconds(1.04)), traj.poses().back().T_W_B, 1e-12, 1e-12));
  EXPECT_TRUE(is_approx(traj.at(from_seconds(-0.02)), traj.poses().front().T_W_B, 1e-12, 1e-12));
  EXPECT_THROW((void)traj.at(from_seconds(1.06)), RangeError);
}

TEST(Trajectory, ExtrapolateContinuesMotionWithinBound) {
  const Trajectory traj = line_trajectory({OutOfRangePolicy::kExtrapolate, from_millis(100)});
  const Pose p = traj.at(from_seconds(1.05));
  EXPECT_NEAR(p.translation().x(), 1.05, 1e-9);
  EXPECT_NEAR(p.angle(), 0.525, 1e-9);
  EXPECT_THROW((void)traj.at(from_seconds(1.2)), RangeError);
}

TEST(Trajectory, RejectsNonIncreasingStamps) {
  Trajectory traj;
  traj.push_back(10, Pose());
  EXPECT_THROW(traj.push_back(10, Pose()), InputError);
  EXPECT_THROW(Trajectory({{5, Pose()}, {3, Pose()}}), InputError);
  EXPECT_THROW((void)Trajectory().at(0), RangeError);
}

}  // namespace
}  // namespace semfuse
