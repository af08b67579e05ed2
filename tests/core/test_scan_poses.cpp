// The one deskew (TimeBins / ScanPoses) and the one voxel key.
#include <gtest/gtest.h>

#include <cstdint>
#include <limits>

#include "semfuse/core/error.hpp"
#include "semfuse/core/scan_poses.hpp"
#include "semfuse/core/voxel_key.hpp"

namespace semfuse {
namespace {

Trajectory straight_line(Stamp t0, Stamp t1, double speed_mps) {
  Trajectory t;
  t.push_back(t0, Pose());
  t.push_back(t1, Pose(Eigen::Quaterniond::Identity(),
                       Eigen::Vector3d(speed_mps * to_seconds(t1 - t0), 0, 0)));
  return t;
}

TEST(TimeBins, BinsOfASweepAreEqualAndExactIn64Bits) {
  const TimeBins b = TimeBins::over_sweep(from_millis(100), 64);
  EXPECT_EQ(b.of(0), 0);
  EXPECT_EQ(b.of(from_millis(100) - 1), 63);
  EXPECT_EQ(b.of(from_millis(50)), 32);
  EXPECT_EQ(b.of(-5), 0);                 // before the sweep: first bin
  EXPECT_EQ(b.of(from_millis(250)), 63);  // after: last bin
  EXPECT_EQ(b.centre(0), from_millis(100) / 128);
}

TEST(TimeBins, SweepsUpTo200msAndOffsetsAtTheInt32EdgeDoNotOverflow) {
  // 200 ms sweep, 65535 bins: offset × bins exceeds int32 by far (the c72122f overflow).
  const TimeBins b = TimeBins::over_sweep(from_millis(200), 65535);
  EXPECT_EQ(b.of(from_millis(200) - 1), 65534);
  EXPECT_EQ(b.of(from_millis(100)), 32767);
  const std::int64_t edge = std::numeric_limits<std::int32_t>::max();
  const TimeBins wide = TimeBins::over_range(0, edge, 1024);
  EXPECT_EQ(wide.of(edge), 1023);
  EXPECT_EQ(wide.of(edge / 2), 511);
  EXPECT_EQ(wide.of(0), 0);
  const TimeBins neg = TimeBins::over_range(std::numeric_limits<std::int32_t>::min(), edge, 4);
  EXPECT_EQ(neg.of(std::numeric_limits<std::int32_t>::min()), 0);
  EXPECT_EQ(neg.of(edge), 3);
}

TEST(TimeBins, RejectsBadBinCounts) {
  EXPECT_THROW((void)TimeBins::over_sweep(from_millis(100), 0), InputError);
  EXPECT_THROW((void)TimeBins::over_range(0, 10, 70000), InputError);
  EXPECT_THROW((void)TimeBins::over_range(10, 0, 4), InputError);
}

TEST(ScanPoses, EachBinGetsThePoseAtItsMeanCaptureTime) {
  // A 200 ms sweep: one point every 10 ms, the platform moving at 10 m/s.
  PointCloud c;
  c.stamp = from_seconds(1.0);
  for (int k = 0; k < 20; ++k)
    c.push_back(1.f, 0.f, 0.f, 0.f, k * 10'000'000, 0, static_cast<std::uint16_t>(k));
  const Trajectory traj = straight_line(from_seconds(0.5), from_seconds(2.0), 10.0);
  ScanPoses poses;
  poses.compute(c, TimeBins::over_points(c, 20), ScanPoses::BinTime::kMean, traj);
  ASSERT_EQ(poses.bins(), 20);
  for (int k = 0; k < 20; ++k) {
    EXPECT_EQ(poses.bin_of(static_cast<std::size_t>(k)), k);
    EXPECT_EQ(poses.stamp(k), c.stamp + k * 10'000'000);
    ASSERT_TRUE(poses.T_W_B(k).has_value());
    EXPECT_NEAR(poses.T_W_B(k)->translation().x(), 10.0 * (0.5 + 0.01 * k), 1e-9);
  }
}

TEST(ScanPoses, BinsOutsideTheTrajectoryHaveNoPose) {
  PointCloud c;
  c.stamp = from_seconds(1.95);
  for (int k = 0; k < 10; ++k)
    c.push_back(1.f, 0.f, 0.f, 0.f, k * 20'000'000, 0, static_cast<std::uint16_t>(k));
  const Trajectory traj = straight_line(from_seconds(0.5), from_seconds(2.0), 1.0);
  ScanPoses poses;
  poses.compute(c, TimeBins::over_points(c, 10), ScanPoses::BinTime::kMean, traj);
  EXPECT_TRUE(poses.T_W_B(0).has_value());   // 1.95 s
  EXPECT_FALSE(poses.T_W_B(9).has_value());  // 2.13 s
}

TEST(ScanPoses, CentreTimesIgnoreThePoints) {
  PointCloud c;
  c.stamp = 0;
  c.push_back(1.f, 0.f, 0.f, 0.f, 1, 0, 0);
  const Trajectory traj = straight_line(-from_seconds(1.0), from_seconds(1.0), 1.0);
  ScanPoses poses;
  poses.compute(c, TimeBins::over_sweep(from_millis(100), 4), ScanPoses::BinTime::kCentre, traj);
  EXPECT_EQ(poses.stamp(0), from_millis(100) / 8);
  EXPECT_EQ(poses.count(0), 1u);
  EXPECT_FALSE(poses.T_W_B(1).has_value());  // empty bins are not looked up
}

TEST(VoxelKey, PacksAndUnpacksTheWholeRange) {
  for (const std::int64_t v : {-(std::int64_t{1} << 20), std::int64_t{-1}, std::int64_t{0},
                               std::int64_t{7}, (std::int64_t{1} << 20) - 1}) {
    const std::uint64_t k = pack_voxel_key(v, -v - 1, v / 2);
    const VoxelIndex i = unpack_voxel_key(k);
    EXPECT_EQ(i.x(), v);
    EXPECT_EQ(i.y(), -v - 1);
    EXPECT_EQ(i.z(), v / 2);
  }
  EXPECT_NE(pack_voxel_key(1, 0, 0), pack_voxel_key(0, 1, 0));
}

TEST(VoxelKey, KeyOfAPointFloorsAndRejectsOutOfRange) {
  const auto k = voxel_key_of(Eigen::Vector3d(-0.01, 0.26, 0.0), 4.0);
  ASSERT_TRUE(k.has_value());
  EXPECT_EQ(unpack_voxel_key(*k), VoxelIndex(-1, 1, 0));
  EXPECT_FALSE(voxel_key_of(Eigen::Vector3d(1e9, 0, 0), 4.0).has_value());
  EXPECT_FALSE(voxel_key_of(Eigen::Vector3d(std::nan(""), 0, 0), 4.0).has_value());
  EXPECT_TRUE(voxel_key_of(Eigen::Vector3f(1.f, 2.f, 3.f), 4.0).has_value());
}

}  // namespace
}  // namespace semfuse
