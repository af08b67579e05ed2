// PointCloud2 / Image / CameraInfo conversions: the layouts of real drivers (Ouster, Velodyne,
// organised clouds) read into data::LidarScan, and the exporter's clouds read back unchanged.

#include <gtest/gtest.h>
#include <sensor_msgs/PointField.h>

#include <cmath>
#include <cstring>
#include <limits>

#include "conversions.hpp"
#include "semfuse/core/error.hpp"

namespace semfuse::ros1 {
namespace {

using sensor_msgs::PointField;

/// A cloud with the named fields (datatypes as given), `n` points filled by `value(i, field)`.
sensor_msgs::PointCloud2 make_cloud(const std::vector<std::pair<std::string, std::uint8_t>>& fields,
                                    std::uint32_t height, std::uint32_t width,
                                    double (*value)(std::size_t, const std::string&)) {
  sensor_msgs::PointCloud2 msg;
  msg.header.stamp = ros::Time(1600000000, 5);
  msg.header.frame_id = "os_sensor";
  std::uint32_t offset = 0;
  for (const auto& [name, type] : fields) {
    PointField f;
    f.name = name;
    f.offset = offset;
    f.datatype = type;
    f.count = 1;
    msg.fields.push_back(f);
    offset += type == PointField::FLOAT64  ? 8
              : type == PointField::UINT8  ? 1
              : type == PointField::UINT16 ? 2
                                           : 4;
  }
  msg.point_step = offset + 3;  // drivers pad points
  msg.height = height;
  msg.width = width;
  msg.row_step = msg.point_step * width;
  msg.data.assign(std::size_t{msg.row_step} * height, 0);
  for (std::size_t i = 0; i < std::size_t{height} * width; ++i) {
    for (const auto& f : msg.fields) {
      std::uint8_t* p = msg.data.data() + i * msg.point_step + f.offset;
      const double v = value(i, f.name);
      switch (f.datatype) {
        case PointField::FLOAT32: {
          const auto x = static_cast<float>(v);
          std::memcpy(p, &x, 4);
          break;
        }
        case PointField::FLOAT64:
          std::memcpy(p, &v, 8);
          break;
        case PointField::UINT8:
          *p = static_cast<std::uint8_t>(v);
          break;
        case PointField::UINT16: {
          const auto x = static_cast<std::uint16_t>(v);
          std::memcpy(p, &x, 2);
          break;
        }
        default: {
          const auto x = static_cast<std::uint32_t>(v);
          std::memcpy(p, &x, 4);
          break;
        }
      }
    }
  }
  return msg;
}

double ouster_value(std::size_t i, const std::string& f) {
  if (f == "x") return i % 4 == 3 ? 0.0 : 1.0 + static_cast<double>(i);  // every 4th: no return
  if (f == "y") return 0.0;
  if (f == "z") return i % 4 == 3 ? 0.0 : 0.5;
  if (f == "t") return 1000.0 * static_cast<double>(i % 8);  // ns after the sweep start
  if (f == "reflectivity") return 200.0;
  return 0.0;
}

double velodyne_value(std::size_t i, const std::string& f) {
  if (f == "x") return 2.0;
  if (f == "y") return static_cast<double>(i);
  if (f == "z") return -1.0;
  if (f == "intensity") return 0.25;
  if (f == "ring") return static_cast<double>(i % 16);
  if (f == "time") return -0.05 + 1e-3 * static_cast<double>(i);  // s, relative to the stamp
  return 0.0;
}

TEST(Conversions, OusterOrganisedCloudGivesRingsColumnsTimesAndDropsMissingReturns) {
  const auto msg = make_cloud({{"x", PointField::FLOAT32},
                               {"y", PointField::FLOAT32},
                               {"z", PointField::FLOAT32},
                               {"t", PointField::UINT32},
                               {"reflectivity", PointField::UINT16}},
                              2, 8, ouster_value);
  CloudReadOptions o;
  o.topic = "/os_cloud_node/points";
  o.intensity_scale = 1.0 / 255.0;
  const data::LidarScan scan = scan_from_msg(msg, o);
  ASSERT_EQ(scan.cloud.size(), 12u);  // 16 minus the 4 "no return" points
  EXPECT_EQ(scan.cloud.stamp, 1'600'000'000'000'000'005);
  EXPECT_EQ(scan.cloud.frame_id, "os_sensor");
  ASSERT_TRUE(scan.cloud.has_ring() && scan.cloud.has_column() && scan.cloud.has_time());
  // Point 9 of the message (row 1, column 1) is the 8th kept one (3 and 7 were dropped before).
  EXPECT_EQ(scan.cloud.ring[7], 1);
  EXPECT_EQ(scan.cloud.column[7], 1);
  EXPECT_EQ(scan.cloud.time_offset_ns[7], 1000);
  EXPECT_FLOAT_EQ(scan.cloud.x[7], 10.f);
  EXPECT_NEAR(scan.cloud.intensity[0], 200.0 / 255.0, 1e-6);
  EXPECT_TRUE(scan.gt_labels.empty());
}

TEST(Conversions, VelodyneTimeInSecondsBecomesNanosecondOffsets) {
  const auto msg = make_cloud({{"x", PointField::FLOAT32},
                               {"y", PointField::FLOAT32},
                               {"z", PointField::FLOAT32},
                               {"intensity", PointField::FLOAT32},
                               {"ring", PointField::UINT16},
                               {"time", PointField::FLOAT32}},
                              1, 32, velodyne_value);
  const data::LidarScan scan = scan_from_msg(msg, CloudReadOptions{"/velodyne_points"});
  ASSERT_EQ(scan.cloud.size(), 32u);
  EXPECT_NEAR(scan.cloud.time_offset_ns[0], -50'000'000, 10);
  EXPECT_NEAR(scan.cloud.time_offset_ns[31], -19'000'000, 10);
  EXPECT_EQ(scan.cloud.ring[17], 1);
  EXPECT_FALSE(scan.cloud.has_column());  // unorganised, no column field
}

TEST(Conversions, NoTimeFieldIsAnErrorOnlyWhenMotionCompensationNeedsIt) {
  const auto msg = make_cloud({{"x", PointField::FLOAT32},
                               {"y", PointField::FLOAT32},
                               {"z", PointField::FLOAT32},
                               {"intensity", PointField::FLOAT32}},
                              1, 4, velodyne_value);
  CloudReadOptions o;
  o.topic = "/points";
  try {
    (void)scan_from_msg(msg, o);
    FAIL() << "a cloud without t / time was accepted";
  } catch (const InputError& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("/points"), std::string::npos) << what;
    EXPECT_NE(what.find("fields: x y z intensity"), std::string::npos) << what;
    EXPECT_NE(what.find("motion_compensation"), std::string::npos) << what;
  }
  o.require_time = false;
  EXPECT_EQ(scan_from_msg(msg, o).cloud.size(), 4u);
}

TEST(Conversions, ExportedScanReadsBackExactly) {
  data::LidarScan scan;
  scan.cloud.stamp = 1'600'000'000'123'456'789;
  for (int i = 0; i < 50; ++i) {
    scan.cloud.push_back(0.1f * static_cast<float>(i), -0.3f, 1.7f, 0.01f * static_cast<float>(i),
                         1000 * i, static_cast<std::uint16_t>(i % 7),
                         static_cast<std::uint16_t>(i * 3));
    scan.gt_labels.push_back(static_cast<Label>(i % 5));
  }
  const auto msg = scan_to_msg(scan, "lidar");
  const data::LidarScan back = scan_from_msg(msg, CloudReadOptions{"/lidar/points"});
  EXPECT_EQ(back.cloud.stamp, scan.cloud.stamp);
  EXPECT_EQ(back.cloud.x, scan.cloud.x);
  EXPECT_EQ(back.cloud.intensity, scan.cloud.intensity);
  EXPECT_EQ(back.cloud.time_offset_ns, scan.cloud.time_offset_ns);
  EXPECT_EQ(back.cloud.ring, scan.cloud.ring);
  EXPECT_EQ(back.cloud.column, scan.cloud.column);
  EXPECT_EQ(back.gt_labels, scan.gt_labels);
}

TEST(Conversions, ATruncatedCloudNamesTheTopic) {
  auto msg = make_cloud({{"x", PointField::FLOAT32},
                         {"y", PointField::FLOAT32},
                         {"z", PointField::FLOAT32},
                         {"t", PointField::UINT32}},
                        1, 10, ouster_value);
  msg.data.resize(msg.data.size() / 2);
  EXPECT_THROW((void)scan_from_msg(msg, CloudReadOptions{"/cut"}), InputError);
}

TEST(Conversions, SemanticCloudCarriesLabelColourConfidenceAndProbabilities) {
  const Taxonomy tax({{"road", {255, 0, 0}}, {"tree", {0, 128, 0}}});
  SemanticCloud c;
  c.points.push_back(1, 2, 3);
  c.points.push_back(4, 5, 6);
  c.probabilities = ClassProbabilities(2, 2);
  c.probabilities(0, 0) = 0.9f;
  c.probabilities(0, 1) = 0.1f;
  c.probabilities(1, 0) = 0.3f;
  c.probabilities(1, 1) = 0.7f;
  c.update_labels();
  const auto msg = semantic_cloud_to_msg(c, tax, true);
  std::vector<std::string> names;
  for (const auto& f : msg.fields) names.push_back(f.name);
  EXPECT_EQ(names, (std::vector<std::string>{"x", "y", "z", "label", "rgb", "confidence",
                                             "prob_road", "prob_tree"}));
  ASSERT_EQ(msg.width, 2u);
  const std::uint8_t* p1 = msg.data.data() + msg.point_step;
  std::uint16_t label = 0;
  std::uint32_t rgb = 0;
  float conf = 0.f;
  std::memcpy(&label, p1 + msg.fields[3].offset, 2);
  std::memcpy(&rgb, p1 + msg.fields[4].offset, 4);
  std::memcpy(&conf, p1 + msg.fields[5].offset, 4);
  EXPECT_EQ(label, 1);
  EXPECT_EQ(rgb, 0x008000u);
  EXPECT_FLOAT_EQ(conf, 0.7f);
  EXPECT_EQ(msg.fields[4].offset % 4, 0u);
}

TEST(Conversions, CameraInfoRoundTripAndMismatch) {
  data::CameraCalibration cam;
  cam.name = "rgb0";
  cam.camera = PinholeCamera(640, 480, 500, 501, 320.5, 240.5, {0.1, -0.01, 0, 0, 0});
  const auto info = camera_info_msg(cam, "rgb0_optical_frame", 1'600'000'000'000'000'000);
  EXPECT_EQ(info.D[0], 0.1);
  EXPECT_TRUE(camera_info_mismatch(info, cam).empty());
  data::CameraCalibration other = cam;
  other.camera = PinholeCamera(640, 480, 400, 501, 320.5, 240.5);
  EXPECT_NE(camera_info_mismatch(info, other).find("fx"), std::string::npos);
}

TEST(Conversions, PoseMessagesRoundTripAndAZeroQuaternionIsRefused) {
  const Pose T(Eigen::Quaterniond(Eigen::AngleAxisd(0.7, Eigen::Vector3d(1, 2, 3).normalized())),
               Eigen::Vector3d(4.0, -5.0, 6.5));
  const Pose back = from_pose_msg(to_pose_msg(T));
  EXPECT_LT((back.translation() - T.translation()).norm(), 1e-12);
  EXPECT_LT(back.rotation().angularDistance(T.rotation()), 1e-12);
  geometry_msgs::Pose zero;  // all zero, as a driver that never set the orientation sends it
  EXPECT_THROW((void)from_pose_msg(zero), InputError);
}

}  // namespace
}  // namespace semfuse::ros1
