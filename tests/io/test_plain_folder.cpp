#include <gtest/gtest.h>

#include <cstring>
#include <filesystem>
#include <fstream>
#include <string>

#include <fmt/format.h>

#include <opencv2/imgcodecs.hpp>

#include "input_error_of.hpp"
#include "semfuse/core/error.hpp"
#include "semfuse/io/plain_folder.hpp"
#include "semfuse/io/sources.hpp"

namespace semfuse::io {
namespace {
namespace fs = std::filesystem;

fs::path tmp_dir(const std::string& name) {
  const fs::path d = fs::temp_directory_path() / name;
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

void write_text(const fs::path& p, const std::string& text) { std::ofstream(p) << text; }

std::string error_of(const auto& f) { return testing::input_error_of(f); }

const char* kRig = R"(lidar:
  beam_elevation_deg: [10, 0, -10]
  columns: 360
  rate_hz: 10
  fields: [x, y, z, intensity, _, ring, time]
  types: [float32, float32, float32, uint8, uint8, uint16, float64]
  intensity_scale: 0.5
  time_unit: ms
cameras:
  - {name: cam, width: 64, height: 48, fx: 50, fy: 50, cx: 31.5, cy: 23.5}
)";

TEST(PlainFolder, RigDeclaresLayoutBeamsAndCameras) {
  const fs::path d = tmp_dir("semfuse_plain_rig");
  write_text(d / "rig.yaml", kRig);
  const PlainRig rig = load_plain_rig(d / "rig.yaml");
  EXPECT_EQ(rig.calibration.lidar.rings(), 3);
  EXPECT_EQ(rig.calibration.lidar.columns, 360);
  EXPECT_EQ(rig.layout.point_bytes(), 4u * 3 + 1 + 1 + 2 + 8);
  EXPECT_EQ(rig.time_to_ns, 1e6);
  ASSERT_EQ(rig.calibration.cameras.size(), 1u);
  EXPECT_EQ(rig.calibration.cameras[0].camera.width(), 64);
  EXPECT_TRUE(rig.poses.empty());
  fs::remove_all(d);
}

TEST(PlainFolder, RigErrorsNameFileAndField) {
  const fs::path d = tmp_dir("semfuse_plain_rig_bad");
  write_text(d / "rig.yaml", "lidar:\n  preset: velodyne-hdl32e\n  colums: 5\n");
  std::string e = error_of([&] { (void)load_plain_rig(d / "rig.yaml"); });
  EXPECT_NE(e.find("rig.yaml"), std::string::npos) << e;
  EXPECT_NE(e.find("colums"), std::string::npos) << e;
  write_text(d / "rig.yaml",
             "lidar:\n  preset: velodyne-hdl32e\n  fields: [x, y, z]\n"
             "  types: [float32, float32]\n");
  e = error_of([&] { (void)load_plain_rig(d / "rig.yaml"); });
  EXPECT_NE(e.find("2 entries for 3 fields"), std::string::npos) << e;
  write_text(d / "rig.yaml", "lidar:\n  preset: velodyne-hdl32e\n  beam_elevation_deg: [1, 0]\n");
  e = error_of([&] { (void)load_plain_rig(d / "rig.yaml"); });
  EXPECT_NE(e.find("either 'preset'"), std::string::npos) << e;
  write_text(d / "rig.yaml",
             "lidar:\n  preset: velodyne-hdl32e\nposes: {file: p.txt, format: tum}\n");
  e = error_of([&] { (void)load_plain_rig(d / "rig.yaml"); });
  EXPECT_NE(e.find("p.txt"), std::string::npos) << e;
  fs::remove_all(d);
}

TEST(PlainFolder, BinScanWithMixedTypesDecodes) {
  const fs::path d = tmp_dir("semfuse_plain_bin");
  write_text(d / "rig.yaml", kRig);
  const PlainRig rig = load_plain_rig(d / "rig.yaml");
  std::string bytes;
  const auto put = [&bytes](const auto& v) {
    bytes.append(reinterpret_cast<const char*>(&v), sizeof(v));
  };
  for (int i = 0; i < 2; ++i) {
    put(1.5f + i), put(-2.f), put(0.25f), put(std::uint8_t{200}), put(std::uint8_t{9});
    put(std::uint16_t(i + 1)), put(12.5);
  }
  std::ofstream(d / "s.bin", std::ios::binary) << bytes;
  const PointCloud c = read_bin_scan(d / "s.bin", rig);
  ASSERT_EQ(c.size(), 2u);
  EXPECT_FLOAT_EQ(c.x[1], 2.5f);
  EXPECT_FLOAT_EQ(c.intensity[0], 100.f);  // 200 × 0.5
  EXPECT_EQ(c.ring[1], 2);
  EXPECT_EQ(c.time_offset_ns[0], 12'500'000);  // 12.5 ms
  std::ofstream(d / "s.bin", std::ios::binary | std::ios::app) << "x";
  const std::string e = error_of([&] { (void)read_bin_scan(d / "s.bin", rig); });
  EXPECT_NE(e.find("s.bin"), std::string::npos) << e;
  EXPECT_NE(e.find("49 bytes is not a whole number of 24-byte points"), std::string::npos) << e;
  EXPECT_NE(e.find("ring:uint16"), std::string::npos) << e;
  fs::remove_all(d);
}

TEST(PlainFolder, PcdAsciiAndBinary) {
  const fs::path d = tmp_dir("semfuse_plain_pcd");
  write_text(d / "rig.yaml", kRig);
  const PlainRig rig = load_plain_rig(d / "rig.yaml");
  write_text(d / "a.pcd",
             "# .PCD v0.7\nVERSION 0.7\nFIELDS x y z intensity t\nSIZE 4 4 4 4 4\n"
             "TYPE F F F F F\nCOUNT 1 1 1 1 1\nWIDTH 2\nHEIGHT 1\nPOINTS 2\nDATA ascii\n"
             "1 2 3 4 0.5\n5 6 7 8 1\n");
  PointCloud c = read_pcd_scan(d / "a.pcd", rig);
  ASSERT_EQ(c.size(), 2u);
  EXPECT_FLOAT_EQ(c.y[1], 6.f);
  EXPECT_FLOAT_EQ(c.intensity[1], 4.f);     // × 0.5
  EXPECT_EQ(c.time_offset_ns[0], 500'000);  // ms
  std::string b = "FIELDS x y z ring\nSIZE 4 4 4 2\nTYPE F F F U\nPOINTS 1\nDATA binary\n";
  const float xyz[3] = {7, 8, 9};
  const std::uint16_t ring = 2;
  b.append(reinterpret_cast<const char*>(xyz), 12).append(reinterpret_cast<const char*>(&ring), 2);
  std::ofstream(d / "b.pcd", std::ios::binary) << b;
  c = read_pcd_scan(d / "b.pcd", rig);
  ASSERT_EQ(c.size(), 1u);
  EXPECT_FLOAT_EQ(c.z[0], 9.f);
  EXPECT_EQ(c.ring[0], 2);
  std::ofstream(d / "b.pcd", std::ios::binary) << b.substr(0, b.size() - 3);
  EXPECT_NE(error_of([&] { (void)read_pcd_scan(d / "b.pcd", rig); }).find("truncated"),
            std::string::npos);
  fs::remove_all(d);
}

TEST(PlainFolder, TumAndKittiPoses) {
  const fs::path d = tmp_dir("semfuse_plain_poses");
  write_text(d / "tum.txt", "# t tx ty tz qx qy qz qw\n0.0 0 0 0 0 0 0 1\n1.0 2 0 0 0 0 0 1\n");
  const Trajectory t = read_tum_poses(d / "tum.txt");
  EXPECT_NEAR(t.at(from_seconds(0.5)).translation().x(), 1.0, 1e-9);
  write_text(d / "kitti.txt", "1 0 0 0 0 1 0 0 0 0 1 0\n1 0 0 4 0 1 0 0 0 0 1 0\n");
  const Trajectory k = read_kitti_poses(d / "kitti.txt", {0, 100'000'000});
  EXPECT_NEAR(k.at(50'000'000).translation().x(), 2.0, 1e-9);
  EXPECT_NE(error_of([&] { (void)read_kitti_poses(d / "kitti.txt", {0}); }).find("2 poses for 1"),
            std::string::npos);
  write_text(d / "bad.txt", "0.0 0 0 0 0 0 0\n");
  EXPECT_NE(error_of([&] { (void)read_tum_poses(d / "bad.txt"); }).find("expected 8"),
            std::string::npos);
  fs::remove_all(d);
}

}  // namespace
}  // namespace semfuse::io

namespace semfuse::io {
namespace {

/// rig.yaml, an ASCII PCD scan (one point non-finite) and an ASCII PLY scan, lidar/times.txt and
/// one camera image per scan.
fs::path plain_folder(const std::string& name) {
  const fs::path d = tmp_dir(name);
  fs::create_directories(d / "lidar");
  fs::create_directories(d / "cam");
  write_text(d / "rig.yaml", kRig);
  write_text(d / "lidar" / "000000.pcd",
             "FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nPOINTS 2\nDATA ascii\n5 0 0\n0 5 nan\n");
  write_text(d / "lidar" / "000001.ply",
             "ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\nproperty float y\n"
             "property float z\nend_header\n5 0 0\n0 5 1\n");
  for (int i = 0; i < 2; ++i) {
    cv::imwrite((d / "cam" / fmt::format("{:06d}.png", i)).string(),
                cv::Mat(48, 64, CV_8UC3, cv::Scalar(10, 20, 30)));
  }
  write_text(d / "lidar" / "times.txt", "10.0\n10.1\n");
  return d;
}

TEST(PlainFolder, SourcePairsImagesWithScansAndAssumesAStaticSensor) {
  const fs::path d = plain_folder("semfuse_plain_source");
  auto src = make_plain_folder_source(d);
  EXPECT_FALSE(src->simulated());
  std::vector<data::SourceMessage> msgs;
  while (auto m = src->next()) msgs.push_back(std::move(*m));
  ASSERT_EQ(msgs.size(), 4u);
  // The image of scan 0 is stamped mid-sweep (10.05 s), before the scan arrives at 10.1 s.
  EXPECT_TRUE(msgs[0].image);
  EXPECT_EQ(msgs[0].stamp, from_seconds(10.05));
  ASSERT_TRUE(msgs[1].scan);
  EXPECT_EQ(msgs[1].scan->cloud.stamp, from_seconds(10.0));
  EXPECT_EQ(msgs[1].scan->cloud.size(), 1u);  // the non-finite point is dropped
  EXPECT_TRUE(msgs[1].scan->cloud.has_column());
  ASSERT_TRUE(msgs[3].scan);
  EXPECT_EQ(msgs[3].scan->cloud.size(), 2u);
  EXPECT_EQ(msgs[3].frame_id, "000001");
  EXPECT_TRUE(src->trajectory().at(from_seconds(10.05)).translation().isZero());
  fs::remove_all(d);
}

TEST(PlainFolder, SourceRefusesWhatItCannotPair) {
  const fs::path d = plain_folder("semfuse_plain_source_bad");
  cv::imwrite((d / "cam" / "000009.png").string(), cv::Mat(48, 64, CV_8UC3));
  std::string e = error_of([&] { (void)make_plain_folder_source(d); });
  EXPECT_NE(e.find("000009.png"), std::string::npos) << e;
  fs::remove(d / "cam" / "000009.png");
  write_text(d / "lidar" / "times.txt", "10.0\n");
  e = error_of([&] { (void)make_plain_folder_source(d); });
  EXPECT_NE(e.find("1 times for 2 scans"), std::string::npos) << e;
  fs::remove(d / "lidar" / "times.txt");
  // An image of the wrong size is one skipped frame, named in the log, not the end of the run.
  cv::imwrite((d / "cam" / "000001.png").string(), cv::Mat(40, 64, CV_8UC3));
  auto src = make_plain_folder_source(d);
  std::size_t n = 0;
  while (src->next()) ++n;
  EXPECT_EQ(n, 3u);
  EXPECT_EQ(src->skipped(), 1u);
  fs::remove_all(d);
}

}  // namespace
}  // namespace semfuse::io
