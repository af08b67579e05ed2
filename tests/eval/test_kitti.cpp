#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include "semfuse/core/error.hpp"
#include "semfuse/io/kitti.hpp"
#include "semfuse/io/semantickitti.hpp"
#include "semfuse/io/taxonomy_yaml.hpp"

namespace semfuse::io {
namespace {
namespace fs = std::filesystem;

fs::path data_dir() { return fs::path(SEMFUSE_TEST_DATA_DIR); }

#define REQUIRE_DATA(sub)                                       \
  if (!fs::exists(data_dir() / (sub)))                          \
  GTEST_SKIP() << "test data " << (data_dir() / (sub)).string() \
               << " is absent (see ../shared/data/README.md)"

TEST(Kitti, CalibProjectionEqualsTheKittiMatrixProduct) {
  REQUIRE_DATA("kitti_object_samples");
  const auto calib = read_kitti_calib(data_dir() / "kitti_object_samples/calib/000002.txt");
  const PinholeCamera cam = calib.camera2(1242, 375);
  const Pose T = calib.T_C2_L();
  // Reference: P2 · [R0 0; 0 1] · [Tr; 0 0 0 1] · p.
  Eigen::Matrix4d R0 = Eigen::Matrix4d::Identity();
  R0.block<3, 3>(0, 0) = calib.R0_rect;
  const Eigen::Matrix4d Tr = calib.T_C0_L.matrix();
  for (const Eigen::Vector3d& p : {Eigen::Vector3d(10, 1, -1), Eigen::Vector3d(30, -5, 0.5)}) {
    const Eigen::Vector3d h = calib.P2 * (R0 * (Tr * p.homogeneous()));
    Eigen::Vector2d uv;
    ASSERT_TRUE(cam.project(Eigen::Vector3d(T * p), &uv));
    // Tr is re-orthonormalised on reading: allow a small fraction of a pixel.
    EXPECT_NEAR(uv.x(), h.x() / h.z(), 0.05);
    EXPECT_NEAR(uv.y(), h.y() / h.z(), 0.05);
  }
}

TEST(Kitti, ObjectFolderFramesScansAndLabels) {
  REQUIRE_DATA("kitti_object_samples");
  const fs::path dir = data_dir() / "kitti_object_samples";
  EXPECT_EQ(detect_format(dir), DatasetFormat::kKittiObject);
  const auto frames = list_kitti_object(dir);
  ASSERT_EQ(frames.size(), 3u);
  EXPECT_EQ(frames[0].id, "000000");
  ASSERT_TRUE(frames[1].label.has_value());
  const PointCloud scan = read_kitti_velodyne(frames[0].velodyne);
  EXPECT_EQ(scan.size(), 115384u);
  EXPECT_TRUE(scan.has_intensity());
  const auto objects = read_kitti_labels(*frames[1].label);
  ASSERT_EQ(objects.size(), 7u);
  EXPECT_EQ(objects[1].type, "Car");
  EXPECT_NEAR(objects[1].location_R.z(), 58.49, 1e-9);
  EXPECT_EQ(objects[3].type, "DontCare");
}

// SOURCE.md: the car of frame 000002 (z = 34.4 m) holds LiDAR points at a median depth of 33.7 m;
// our box test must find points inside that 3D box and they must project into its 2D box.
TEST(Kitti, PointsInsideThe3DBoxProjectIntoTheLabelled2DBox) {
  REQUIRE_DATA("kitti_object_samples");
  const fs::path dir = data_dir() / "kitti_object_samples";
  const auto calib = read_kitti_calib(dir / "calib/000002.txt");
  const auto objects = read_kitti_labels(dir / "label_2/000002.txt");
  const PointCloud scan = read_kitti_velodyne(dir / "velodyne/000002.bin");
  const auto car = std::find_if(objects.begin(), objects.end(),
                                [](const KittiObject& o) { return o.type == "Car"; });
  ASSERT_NE(car, objects.end());
  const Pose T_R_L = calib.T_R_L(), T_C_L = calib.T_C2_L();
  const PinholeCamera cam = calib.camera2(1242, 375);
  int inside = 0, in_2d = 0;
  for (std::size_t i = 0; i < scan.size(); ++i) {
    const Eigen::Vector3d p = scan.point(i).cast<double>();
    if (!car->contains(T_R_L * p)) continue;
    ++inside;
    Eigen::Vector2d uv;
    if (cam.project(Eigen::Vector3d(T_C_L * p), &uv) && uv.x() >= car->x0 - 3 &&
        uv.x() <= car->x1 + 3 && uv.y() >= car->y0 - 3 && uv.y() <= car->y1 + 3) {
      ++in_2d;
    }
  }
  EXPECT_GT(inside, 20);
  EXPECT_GE(in_2d, inside * 9 / 10);
}

TEST(Kitti, TruncatedScanIsAnInputErrorNamingTheFile) {
  const fs::path tmp = fs::temp_directory_path() / "semfuse_test_truncated.bin";
  {
    std::ofstream out(tmp, std::ios::binary);
    out << "0123456789";
  }
  try {
    (void)read_kitti_velodyne(tmp);
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("semfuse_test_truncated.bin"), std::string::npos);
  }
  fs::remove(tmp);
}

TEST(Kitti, UnknownFolderLayoutSaysWhatWasExpected) {
  const fs::path tmp = fs::temp_directory_path() / "semfuse_test_empty_dataset";
  fs::create_directories(tmp);
  try {
    (void)detect_format(tmp);
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("--format"), std::string::npos);
  }
  EXPECT_THROW((void)parse_format("kitti"), InputError);
  EXPECT_EQ(parse_format("semantic-kitti"), DatasetFormat::kSemanticKitti);
  fs::remove_all(tmp);
}

TEST(SemanticKitti, LabelsAreRemappedIntoTheTaxonomy) {
  REQUIRE_DATA("mmdet3d_testdata_tiny");
  REQUIRE_DATA("semantickitti_config");
  const Taxonomy tax = default_taxonomy();
  const auto mapping =
      load_semantickitti_mapping(data_dir() / "semantickitti_config/semantic-kitti.yaml", tax);
  EXPECT_EQ(mapping.map(10u), tax.index_of("car"));
  EXPECT_EQ(mapping.map(252u | (7u << 16)), tax.index_of("car"));  // moving-car, instance 7
  EXPECT_EQ(mapping.map(40u), tax.index_of("road"));
  EXPECT_EQ(mapping.map(71u), tax.index_of("vegetation"));  // trunk
  EXPECT_EQ(mapping.map(0u), *tax.ignore_label());
  const fs::path seq = data_dir() / "mmdet3d_testdata_tiny/semantickitti/sequences/00";
  EXPECT_EQ(detect_format(seq), DatasetFormat::kSemanticKitti);
  const KittiSequence s = read_kitti_sequence(seq);
  ASSERT_EQ(s.frames.size(), 1u);
  ASSERT_TRUE(s.frames[0].label.has_value());
  const PointCloud scan = read_kitti_velodyne(s.frames[0].velodyne);
  const auto raw = read_semantickitti_label(*s.frames[0].label, scan.size());
  EXPECT_EQ(raw.size(), 50u);
  EXPECT_THROW((void)read_semantickitti_label(*s.frames[0].label, 51), InputError);
}

}  // namespace
}  // namespace semfuse::io
