#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "input_error_of.hpp"
#include "semfuse/core/error.hpp"
#include "semfuse/io/kitti.hpp"
#include "semfuse/io/nuscenes.hpp"
#include "semfuse/io/taxonomy_yaml.hpp"

namespace semfuse::io {
namespace {
namespace fs = std::filesystem;

fs::path write_floats(const std::string& name, const std::vector<float>& v) {
  const fs::path p = fs::temp_directory_path() / name;
  std::ofstream out(p, std::ios::binary);
  out.write(reinterpret_cast<const char*>(v.data()), static_cast<std::streamsize>(v.size() * 4));
  return p;
}

/// Four nuScenes points (x y z intensity ring): 80 bytes, also a multiple of 16.
std::vector<float> four_nuscenes_points() {
  return {1, 2, 3, 255, 7, -4, 5, 0.5f, 12, 31, 10, -1, -2, 0, 0, 0.5f, 0.5f, 0.5f, 100, 16};
}

std::string error_of(const auto& f) { return testing::input_error_of(f); }

TEST(NuScenes, LidarFileIsReadIntoOurAxes) {
  const fs::path p = write_floats("semfuse_nu.pcd.bin", four_nuscenes_points());
  const PointCloud c = read_nuscenes_lidar(p);
  ASSERT_EQ(c.size(), 4u);
  // nuScenes x right, y forward: our x (forward) = y_N, our y (left) = -x_N.
  EXPECT_FLOAT_EQ(c.x[0], 2.f);
  EXPECT_FLOAT_EQ(c.y[0], -1.f);
  EXPECT_FLOAT_EQ(c.z[0], 3.f);
  EXPECT_FLOAT_EQ(c.intensity[0], 1.f);  // 255 -> remission 1
  EXPECT_FLOAT_EQ(c.x[1], 5.f);
  EXPECT_FLOAT_EQ(c.y[1], 4.f);
  // The same through the pose: p_N = T_N_L p_L.
  const Eigen::Vector3d p_N = nuscenes_T_N_L() * Eigen::Vector3d(c.x[1], c.y[1], c.z[1]);
  EXPECT_NEAR(p_N.x(), -4, 1e-6);
  EXPECT_NEAR(p_N.y(), 5, 1e-6);
  fs::remove(p);
}

TEST(NuScenes, LidarFileOfWrongSizeNamesFileAndLayout) {
  std::vector<float> v = four_nuscenes_points();
  v.pop_back();
  const fs::path p = write_floats("semfuse_nu_short.pcd.bin", v);
  const std::string e = error_of([&] { (void)read_nuscenes_lidar(p); });
  EXPECT_NE(e.find("semfuse_nu_short.pcd.bin"), std::string::npos) << e;
  EXPECT_NE(e.find("intensity ring"), std::string::npos) << e;
  fs::remove(p);
}

TEST(NuScenes, KittiReaderRefusesANuScenesScanWhoseSizeFits16Bytes) {
  const fs::path p = write_floats("semfuse_nu_as_kitti.bin", four_nuscenes_points());
  ASSERT_EQ(fs::file_size(p) % 16, 0u);
  const std::string e = error_of([&] { (void)read_kitti_velodyne(p); });
  EXPECT_NE(e.find("semfuse_nu_as_kitti.bin"), std::string::npos) << e;
  EXPECT_NE(e.find("not KITTI (size fits 5 floats per point: nuScenes? use import nuscenes)"),
            std::string::npos)
      << e;
  fs::remove(p);
}

TEST(NuScenes, KittiReaderStillReadsKitti) {
  const fs::path p = write_floats("semfuse_kitti_ok.bin", {1, 2, 3, 0.5f, 4, 5, 6, 0.f});
  const PointCloud c = read_kitti_velodyne(p);
  ASSERT_EQ(c.size(), 2u);
  EXPECT_FLOAT_EQ(c.intensity[0], 0.5f);
  fs::remove(p);
  // Reflectance out of [0, 1] and no 5-float fit: not KITTI, without the nuScenes hint.
  const fs::path q = write_floats("semfuse_kitti_bad.bin", {1, 2, 3, 40, 4, 5, 6, 0.f});
  const std::string e = error_of([&] { (void)read_kitti_velodyne(q); });
  EXPECT_NE(e.find("reflectance 40"), std::string::npos) << e;
  EXPECT_EQ(e.find("nuScenes"), std::string::npos) << e;
  fs::remove(q);
}

TEST(NuScenes, BoxLengthIsAlongTheBoxXAxis) {
  NuScenesBox b;
  b.center_G = {10, 20, 1};
  b.size_wlh = {2, 4, 1.5};  // width 2, length 4
  b.q_G_O = Eigen::Quaterniond(Eigen::AngleAxisd(M_PI / 2, Eigen::Vector3d::UnitZ()));
  // Turned by 90 deg: the length lies along global y.
  EXPECT_TRUE(b.contains({10, 21.9, 1}));
  EXPECT_FALSE(b.contains({11.9, 20, 1}));
  EXPECT_TRUE(b.contains({10.9, 20, 1.7}));
  EXPECT_FALSE(b.contains({10.9, 20, 1.8}));
  EXPECT_TRUE(b.contains({10.9, 20, 1.8}, 0.1));
}

TEST(NuScenes, MissingFieldNamesTableRecordAndField) {
  const fs::path root = fs::temp_directory_path() / "semfuse_nu_bad_root";
  fs::remove_all(root);
  fs::create_directories(root / "v1.0-mini");
  const auto write = [&](const char* name, const char* text) {
    std::ofstream(root / "v1.0-mini" / name) << text;
  };
  for (const char* t : {"sample.json", "sample_data.json", "calibrated_sensor.json", "sensor.json",
                        "ego_pose.json"}) {
    write(t, "[]");
  }
  write("scene.json", R"([{"token": "s1", "name": "scene-1"}])");
  const std::string e = error_of([&] { (void)read_nuscenes(root); });
  EXPECT_NE(e.find("scene.json"), std::string::npos) << e;
  EXPECT_NE(e.find("first_sample_token"), std::string::npos) << e;
  EXPECT_NE(error_of([&] { (void)read_nuscenes(root, "scene-7"); }).find("scene-1"),
            std::string::npos);
  fs::remove(root / "v1.0-mini" / "ego_pose.json");
  EXPECT_NE(error_of([&] { (void)read_nuscenes(root); }).find("ego_pose.json"), std::string::npos);
  EXPECT_TRUE(is_nuscenes_root(root));
  EXPECT_FALSE(is_nuscenes_root(root / "v1.0-mini"));
  fs::remove_all(root);
}

TEST(NuScenes, ShippedMappingCoversTheDevkitCategories) {
  const Taxonomy tax = default_taxonomy();
  const LabelMapping m = load_label_mapping(config_dir() / "mappings" / "nuscenes.yaml", tax);
  EXPECT_EQ(m.native_size(), 23u);
  std::vector<NuScenesBox> boxes(3);
  boxes[0].category = "vehicle.car";
  boxes[1].category = "human.pedestrian.child";
  boxes[2].category = "animal";
  const auto labels = map_box_classes(boxes, m);
  EXPECT_EQ(labels[0], tax.index_of("car"));
  EXPECT_EQ(labels[1], tax.index_of("person"));
  EXPECT_FALSE(labels[2].has_value());
  boxes[2].category = "vehicle.hovercraft";
  EXPECT_NE(error_of([&] { (void)map_box_classes(boxes, m); }).find("vehicle.hovercraft"),
            std::string::npos);
}

}  // namespace
}  // namespace semfuse::io
