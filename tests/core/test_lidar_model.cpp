#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

#include "semfuse/core/error.hpp"
#include "semfuse/core/lidar_model.hpp"

namespace semfuse {
namespace {

TEST(LidarModel, Os0PresetGeometry) {
  const LidarModel m = LidarModel::ouster_os0_128();
  EXPECT_EQ(m.rings(), 128);
  EXPECT_EQ(m.columns, 1024);
  EXPECT_NEAR(m.fov_up_rad() - m.fov_down_rad(), std::numbers::pi / 2, 1e-12);
  EXPECT_NO_THROW(m.validate());
  EXPECT_EQ(m.column_time_offset_ns(512), 50'000'000);
}

TEST(LidarModel, ColumnAndRingRoundTrip) {
  for (const std::string& name : LidarModel::preset_names()) {
    const LidarModel m = LidarModel::preset(name);
    for (int c = 0; c < m.columns; c += 7) EXPECT_EQ(m.column_of(m.column_azimuth(c)), c) << name;
    for (int r = 0; r < m.rings(); ++r) EXPECT_EQ(m.ring_of(m.beam_elevation_rad[r]), r) << name;
    EXPECT_EQ(m.ring_of(1.0), 0);
    EXPECT_EQ(m.ring_of(-1.5), m.rings() - 1);
  }
  // Straight ahead (azimuth 0) is the middle of the sweep.
  EXPECT_EQ(LidarModel::ouster_os0_128().column_of(0.0), 512);
}

TEST(LidarModel, UnknownPresetNamesTheKnownOnes) {
  try {
    (void)LidarModel::preset("vlp-16");
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("os0-128"), std::string::npos);
  }
}

}  // namespace
}  // namespace semfuse
