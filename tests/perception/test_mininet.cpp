// 3D-MiniNet's 11-channel window input against values computed by hand on a small synthetic scan,
// the LiDAR-geometry check, and (with ../shared/data) the trained network on real KITTI scans:
// labels in the car boxes, the camera-FoV export against the full pass, reduced scans,
// SqueezeSeg's labelled range images.

#include <gtest/gtest.h>

#include <cmath>

#include "kitti_fixture.hpp"
#include "semfuse/config/model_manifest.hpp"
#include "semfuse/core/error.hpp"
#include "semfuse/io/taxonomy_yaml.hpp"
#include "semfuse/perception/lidar_geometry.hpp"
#include "semfuse/perception/lidar_segmenter.hpp"
#include "semfuse/perception/mininet_input.hpp"
#include "semfuse/perception/squeezeseg_samples.hpp"
#include "test_support.hpp"

namespace semfuse::perception {
namespace {

namespace fs = std::filesystem;

// ----------------------------------------------------------------------------- input tensors

/// 4 rows (+3°..−25°, 7° each) × 8 columns (45° each, column 0 at azimuth 180°, clockwise).
RangeProjectionConfig tiny_projection() {
  RangeProjectionConfig c;
  c.height = 4;
  c.width = 8;
  c.min_range_m = 0.01;
  return c;
}

float at(const cv::Mat& m, int a, int b, int c) {  // m is [1, A, B, C]
  return m.ptr<float>()[(static_cast<std::size_t>(a) * m.size[2] + b) * m.size[3] + c];
}

TEST(MiniNetInput, MatchesAHandComputedSyntheticScan) {
  // A (−4, 1, 0): azimuth 166°, elevation 0°      → row 0, column 0 (window 0, pixel 0)
  // B (−3, 1, −1): azimuth 161.6°, elevation −17.5° → row 2, column 0 (window 0, pixel 8)
  // C (1, 4, 0): azimuth 76°, elevation 0°         → row 0, column 2 (window 0, pixel 2)
  // D (2, −1, 0): azimuth −26.6°, elevation 0°     → row 0, column 4 (window 1, pixel 0)
  // E (−8, 2, 0): behind A in the same pixel       → loses the pixel, takes no part
  PointCloud scan;
  scan.push_back(-4, 1, 0, 0.3f);
  scan.push_back(-3, 1, -1, 0.6f);
  scan.push_back(1, 4, 0, 0.0f);
  scan.push_back(2, -1, 0, 0.9f);
  scan.push_back(-8, 2, 0, 0.7f);
  const RangeImage img = RangeProjection(tiny_projection()).project(scan);
  ASSERT_EQ(img.point_index[0 * 8 + 0], 0);  // A (not E)
  ASSERT_EQ(img.point_index[2 * 8 + 0], 1);  // B
  ASSERT_EQ(img.point_index[0 * 8 + 2], 2);  // C
  ASSERT_EQ(img.point_index[0 * 8 + 4], 3);  // D
  ASSERT_EQ(img.filled(), 4u);

  MiniNetNormalisation norm;
  norm.mean = {1.f, 0.f, 0.f, 0.f, 0.5f};
  norm.std = {2.f, 4.f, 1.f, 0.5f, 0.25f};
  cv::Mat proj, points;
  make_mininet_blobs(img, norm, &proj, &points);
  ASSERT_EQ(proj.dims, 4);
  EXPECT_EQ(proj.size[1], 11);
  EXPECT_EQ(proj.size[2], 4);
  EXPECT_EQ(proj.size[3], 8);
  ASSERT_EQ(points.dims, 4);
  EXPECT_EQ(points.size[1], 11);
  EXPECT_EQ(points.size[2], 16);
  EXPECT_EQ(points.size[3], 2);  // (4/4) × (8/4) windows

  const float r17 = std::sqrt(17.f), r11 = std::sqrt(11.f), r5 = std::sqrt(5.f);
  // Window 0 holds A, B, C: mean range (√17 + √11 + √17) / 3, x (−4 − 3 + 1) / 3 = −2,
  // y (1 + 1 + 4) / 3 = 2, z (0 − 1 + 0) / 3 = −1/3, remission (0.3 + 0.6 + 0) / 3 = 0.3.
  const float mr = (2 * r17 + r11) / 3;
  struct Expected {
    int k, row, col;  // pixel inside the window, image pixel
    std::array<float, 11> v;
  };
  const std::vector<Expected> window0 = {
      // A: normalised ((√17 − 1)/2, −4/4, 1/1, 0/0.5, (0.3 − 0.5)/0.25);
      //    relative (√17 − mr, −2, −1, 1/3, 0); |(−2, −1, 1/3)| = √(46/9)
      {0,
       0,
       0,
       {(r17 - 1) / 2, -1.f, 1.f, 0.f, -0.8f, r17 - mr, -2.f, -1.f, 1.f / 3, 0.f,
        std::sqrt(46.f / 9)}},
      // B: ((√11 − 1)/2, −3/4, 1, −1/0.5, (0.6 − 0.5)/0.25); (√11 − mr, −1, −1, −2/3, 0.3)
      {8,
       2,
       0,
       {(r11 - 1) / 2, -0.75f, 1.f, -2.f, 0.4f, r11 - mr, -1.f, -1.f, -2.f / 3, 0.3f,
        std::sqrt(22.f / 9)}},
      // C: ((√17 − 1)/2, 1/4, 4, 0, −0.5/0.25); (√17 − mr, 3, 2, 1/3, −0.3)
      {2,
       0,
       2,
       {(r17 - 1) / 2, 0.25f, 4.f, 0.f, -2.f, r17 - mr, 3.f, 2.f, 1.f / 3, -0.3f,
        std::sqrt(118.f / 9)}},
  };
  for (const Expected& e : window0) {
    for (int c = 0; c < 11; ++c) {
      EXPECT_NEAR(at(points, c, e.k, 0), e.v[c], 1e-5) << "window 0 pixel " << e.k << " ch " << c;
      EXPECT_NEAR(at(proj, c, e.row, e.col), e.v[c], 1e-5) << "pixel " << e.row << "," << e.col;
    }
  }
  // Window 1 holds only D: normalised ((√5 − 1)/2, 2/4, −1, 0, (0.9 − 0.5)/0.25), relative 0.
  const std::array<float, 11> d = {(r5 - 1) / 2, 0.5f, -1.f, 0.f, 1.6f, 0, 0, 0, 0, 0, 0};
  for (int c = 0; c < 11; ++c) {
    EXPECT_NEAR(at(points, c, 0, 1), d[c], 1e-5) << "D ch " << c;
    EXPECT_NEAR(at(proj, c, 0, 4), d[c], 1e-5) << "D ch " << c;
  }
  // Every empty pixel is 0 in every channel, in both tensors.
  int nonzero_empty = 0;
  for (int r = 0; r < 4; ++r) {
    for (int col = 0; col < 8; ++col) {
      if (img.point_index[static_cast<std::size_t>(r) * 8 + col] >= 0) continue;
      const int l = col / 4, k = r * 4 + col % 4;
      for (int c = 0; c < 11; ++c) {
        nonzero_empty += at(proj, c, r, col) != 0.f;
        nonzero_empty += at(points, c, k, l) != 0.f;
      }
    }
  }
  EXPECT_EQ(nonzero_empty, 0);
}

TEST(MiniNetInput, IntensityScaleAppliesToBothHalves) {
  PointCloud scan;
  scan.push_back(-4, 1, 0, 30.f);
  scan.push_back(-3, 1, -1, 60.f);
  const RangeImage img = RangeProjection(tiny_projection()).project(scan);
  MiniNetNormalisation norm;
  norm.mean = {0, 0, 0, 0, 0.5f};
  norm.std = {1, 1, 1, 1, 0.25f};
  norm.intensity_scale = 0.01f;  // 30 → 0.3, 60 → 0.6
  cv::Mat proj, points;
  make_mininet_blobs(img, norm, &proj, &points);
  EXPECT_NEAR(at(points, 4, 0, 0), (0.3f - 0.5f) / 0.25f, 1e-5);
  EXPECT_NEAR(at(points, 9, 0, 0), 0.3f - 0.45f, 1e-5);  // window mean 0.45
  EXPECT_NEAR(at(points, 9, 8, 0), 0.6f - 0.45f, 1e-5);
}

TEST(MiniNetInput, RejectsSizesThatAreNotWindowMultiples) {
  RangeProjectionConfig c = tiny_projection();
  c.width = 10;
  const RangeImage img = RangeProjection(c).project(PointCloud{});
  cv::Mat proj, points;
  EXPECT_THROW(make_mininet_blobs(img, {}, &proj, &points), InputError);
}

// ----------------------------------------------------------------------------- sensor geometry

LidarSegmenterConfig hdl64_trained() {
  LidarSegmenterConfig c;
  c.files.name = "net";
  c.files.manifest = "models/net.yaml";
  c.trained_lidar = "velodyne-hdl64";
  return c;  // default projection: 64 rows, +3°..−25°
}

TEST(LidarGeometry, TheTrainingSensorIsAccepted) {
  EXPECT_TRUE(check_lidar_geometry(LidarModel::velodyne_hdl64(), hdl64_trained()).matches);
  EXPECT_EQ(require_lidar_geometry(LidarModel::velodyne_hdl64(), hdl64_trained()), "");
  // Same beams over the same field of view under another name: accepted.
  LidarModel twin = LidarModel::velodyne_hdl64();
  twin.name = "my-hdl64";
  EXPECT_TRUE(check_lidar_geometry(twin, hdl64_trained()).matches);
  // A network that declares no training sensor accepts anything.
  LidarSegmenterConfig any = hdl64_trained();
  any.trained_lidar.clear();
  EXPECT_TRUE(check_lidar_geometry(LidarModel::ouster_os0_128(), any).matches);
}

TEST(LidarGeometry, AnotherSensorIsRefusedWithTheReason) {
  const LidarGeometryCheck c = check_lidar_geometry(LidarModel::ouster_os0_128(), hdl64_trained());
  EXPECT_FALSE(c.matches);
  EXPECT_NE(c.message.find("os0-128"), std::string::npos) << c.message;
  EXPECT_NE(c.message.find("top / bottom row"), std::string::npos) << c.message;  // ±45° > +3/−25
  EXPECT_NE(c.message.find("rows left empty"), std::string::npos)
      << c.message;  // 40 beams, 64 rows
  EXPECT_THROW((void)require_lidar_geometry(LidarModel::ouster_os0_128(), hdl64_trained()),
               InputError);
  // Allowed explicitly: the reason comes back as a warning.
  EXPECT_EQ(require_lidar_geometry(LidarModel::ouster_os0_128(), hdl64_trained(), true), c.message);
  // A 32-beam sensor over the same field of view would leave rows empty.
  LidarModel sparse = LidarModel::velodyne_hdl64();
  sparse.name = "hdl32-like";
  std::vector<double> half;
  for (std::size_t i = 0; i < sparse.beam_elevation_rad.size(); i += 2) {
    half.push_back(sparse.beam_elevation_rad[i]);
  }
  sparse.beam_elevation_rad = half;
  const LidarGeometryCheck s = check_lidar_geometry(sparse, hdl64_trained());
  EXPECT_FALSE(s.matches);
  EXPECT_NE(s.message.find("rows left empty"), std::string::npos) << s.message;
}

// ----------------------------------------------------------------------------- real data

#define REQUIRE_SHARED_DATA()                                          \
  const fs::path data = testing::shared_data();                        \
  if (data.empty())                                                    \
  GTEST_SKIP() << "shared data not found at " << SEMFUSE_TEST_DATA_DIR \
               << " (real-model checks need ../shared/data)"

fs::path manifest(const std::string& name) {
  return fs::path(SEMFUSE_SOURCE_DIR) / "models" / (name + ".yaml");
}

/// The FoV manifest needs the 64x512 export the build generates (scripts/export_mininet3d.py).
bool fov_export_present(const fs::path& data) {
  try {
    (void)config::load_model_manifest(manifest("mininet3d-tiny-fov"), data, io::default_taxonomy());
    return true;
  } catch (const InputError&) {
    return false;
  }
}

/// Points inside labelled KITTI car boxes (that project into image 2) labelled car, and points
/// in the image away from every object labelled car, over frames 000000–000002.
struct BoxScore {
  int in_box = 0, in_box_car = 0, away = 0, away_car = 0;
};

BoxScore kitti_box_score(LidarSegmenter& seg, const fs::path& data, const Taxonomy& tax,
                         bool reduced_scan = false) {
  const fs::path k = data / "kitti_object_samples";
  const Label car = tax.index_of("car");
  BoxScore s;
  for (const char* frame : {"000000", "000001", "000002"}) {
    const std::string f(frame);
    const auto calib = testing::read_kitti_calib(k / "calib" / (f + ".txt"));
    const auto objects = testing::read_kitti_labels(k / "label_2" / (f + ".txt"));
    PointCloud scan = testing::read_kitti_scan(k / "velodyne" / (f + ".bin"));
    std::vector<std::uint8_t> in_image(scan.size(), 0);
    std::vector<Eigen::Vector3d> p_C(scan.size());
    for (std::size_t i = 0; i < scan.size(); ++i) {
      Eigen::Vector2d uv;
      in_image[i] = calib.project(scan.point(i).cast<double>(), &uv, &p_C[i]) && uv.x() >= 0 &&
                    uv.y() >= 0 && uv.x() < 1242 && uv.y() < 375;
    }
    if (reduced_scan) {  // the camera-FoV-only scans datasets ship (velodyne_reduced)
      PointCloud r;
      std::vector<Eigen::Vector3d> rp;
      for (std::size_t i = 0; i < scan.size(); ++i) {
        if (!in_image[i]) continue;
        r.push_back(scan.x[i], scan.y[i], scan.z[i], scan.intensity[i]);
        rp.push_back(p_C[i]);
      }
      scan = r;
      p_C = rp;
      in_image.assign(scan.size(), 1);
    }
    const std::vector<Label> labels = seg.segment(scan).argmax();
    for (std::size_t i = 0; i < scan.size(); ++i) {
      if (!in_image[i]) continue;
      bool in_car = false, near_any = false;
      for (const auto& o : objects) {
        if (o.type == "DontCare") continue;
        in_car = in_car || (o.type == "Car" && testing::inside_box(o, p_C[i], 0.0));
        near_any = near_any || testing::inside_box(o, p_C[i], -0.25);
      }
      if (in_car) {
        ++s.in_box;
        s.in_box_car += labels[i] == car;
      } else if (!near_any) {
        ++s.away;
        s.away_car += labels[i] == car;
      }
    }
  }
  return s;
}

TEST(MiniNetReal, LabelsMostLidarPointsInKittiCarBoxesCar) {
  REQUIRE_SHARED_DATA();
  const Taxonomy tax = io::default_taxonomy();
  const config::ModelManifest m =
      config::load_model_manifest(manifest("mininet3d-tiny"), data, tax);
  EXPECT_EQ(m.lidar_segmenter.input_encoding, LidarInputEncoding::kMiniNet11);
  EXPECT_EQ(m.lidar_segmenter.trained_lidar, "velodyne-hdl64");
  LidarSegmenter seg(m.lidar_segmenter);
  const BoxScore s = kitti_box_score(seg, data, tax);
  std::printf(
      "3D-MiniNet-tiny full turn: %d/%d in-box points car (%.1f %%), %d/%d away car (%.2f %%)\n",
      s.in_box_car, s.in_box, 100.0 * s.in_box_car / s.in_box, s.away_car, s.away,
      100.0 * s.away_car / s.away);
  ASSERT_GE(s.in_box, 60);  // 76 points in the two car boxes of 000001 / 000002
  EXPECT_GE(s.in_box_car, 0.70 * s.in_box);
  EXPECT_LE(s.away_car, 0.05 * s.away);
}

TEST(MiniNetReal, CameraFovExportAgreesWithTheFullPassAndCostsLess) {
  REQUIRE_SHARED_DATA();
  if (!fov_export_present(data)) {
    GTEST_SKIP() << "64x512 export not generated (the build runs scripts/export_mininet3d.py when "
                    "python3-torch, python3-onnx and python3-opencv are installed)";
  }
  const Taxonomy tax = io::default_taxonomy();
  LidarSegmenter full(
      config::load_model_manifest(manifest("mininet3d-tiny"), data, tax).lidar_segmenter);
  LidarSegmenter fov(
      config::load_model_manifest(manifest("mininet3d-tiny-fov"), data, tax).lidar_segmenter);
  const PointCloud scan =
      testing::read_kitti_scan(data / "kitti_object_samples" / "velodyne" / "000002.bin");
  const auto lf = full.segment(scan).argmax();
  const ClassProbabilities pv = fov.segment(scan);
  const auto lv = pv.argmax();
  const RangeImage& img = fov.last_range_image();
  std::size_t inside = 0, same = 0, outside_uniform = 0, outside = 0;
  for (std::size_t i = 0; i < scan.size(); ++i) {
    if (img.point_row[i] >= 0) {
      ++inside;
      same += lf[i] == lv[i];
    } else {
      ++outside;
      outside_uniform += std::abs(pv.row(i)[0] - 1.f / static_cast<float>(tax.size())) < 1e-6f;
    }
  }
  std::printf(
      "FoV export: %zu of %zu points in the front 90 deg, %.2f %% same label as the full "
      "pass\n",
      inside, scan.size(), 100.0 * same / inside);
  EXPECT_GT(inside, scan.size() / 6);
  EXPECT_LT(inside, scan.size() / 2);
  EXPECT_GE(same, 0.95 * inside);
  EXPECT_EQ(outside_uniform, outside);  // no LiDAR opinion outside the window
  // Same scores on the car boxes (they are all in front).
  const BoxScore s = kitti_box_score(fov, data, tax);
  std::printf("3D-MiniNet-tiny FoV: %d/%d in-box points car, %d/%d away car\n", s.in_box_car,
              s.in_box, s.away_car, s.away);
  EXPECT_GE(s.in_box_car, 0.70 * s.in_box);
}

TEST(MiniNetReal, WorksOnCameraFovOnlyReducedScans) {
  REQUIRE_SHARED_DATA();
  const Taxonomy tax = io::default_taxonomy();
  LidarSegmenter full(
      config::load_model_manifest(manifest("mininet3d-tiny"), data, tax).lidar_segmenter);
  const BoxScore s = kitti_box_score(full, data, tax, /*reduced_scan=*/true);
  std::printf("reduced scans, full turn: %d/%d in-box car, %d/%d away car\n", s.in_box_car,
              s.in_box, s.away_car, s.away);
  EXPECT_GE(s.in_box_car, 0.70 * s.in_box);
  EXPECT_LE(s.away_car, 0.05 * s.away);
  if (fov_export_present(data)) {  // a reduced scan is what the FoV export sees anyway
    LidarSegmenter fov(
        config::load_model_manifest(manifest("mininet3d-tiny-fov"), data, tax).lidar_segmenter);
    const BoxScore f = kitti_box_score(fov, data, tax, /*reduced_scan=*/true);
    std::printf("reduced scans, FoV: %d/%d in-box car, %d/%d away car\n", f.in_box_car, f.in_box,
                f.away_car, f.away);
    EXPECT_GE(f.in_box_car, 0.70 * f.in_box);
    EXPECT_LE(f.away_car, 0.05 * f.away);
  }
}

SqueezeSegScore squeezeseg_score(LidarSegmenterConfig cfg, const fs::path& data,
                                 const Taxonomy& tax) {
  LidarSegmenter seg(std::move(cfg));
  SqueezeSegScore total;
  int samples = 0;
  for (const auto& e : fs::directory_iterator(data / "squeezeseg_kitti_range_samples")) {
    if (e.path().extension() != ".npy") continue;
    const SqueezeSegSample s = read_squeezeseg_sample(e.path());
    EXPECT_EQ(s.height, 64);
    EXPECT_EQ(s.width, 512);
    total += score_squeezeseg(s, seg.segment(s.points).argmax(), tax);
    ++samples;
  }
  EXPECT_EQ(samples, 4);
  return total;
}

TEST(MiniNetReal, SqueezeSegCarIoUAndTheKnnCleanUp) {
  REQUIRE_SHARED_DATA();
  const Taxonomy tax = io::default_taxonomy();
  // SqueezeSeg's samples are the front 90 deg only: the camera-FoV export is the network for
  // them; the full turn sees a scan empty behind the sensor.
  const char* name = fov_export_present(data) ? "mininet3d-tiny-fov" : "mininet3d-tiny";
  LidarSegmenterConfig cfg = config::load_model_manifest(manifest(name), data, tax).lidar_segmenter;
  ASSERT_EQ(cfg.back_projection, BackProjection::kKnnVote);
  const SqueezeSegScore knn = squeezeseg_score(cfg, data, tax);
  cfg.back_projection = BackProjection::kNearestPixel;
  const SqueezeSegScore nearest = squeezeseg_score(cfg, data, tax);
  std::printf(
      "SqueezeSeg samples, %s: car IoU %.1f with kNN, %.1f nearest pixel; car+truck IoU "
      "%.1f (%zu points)\n",
      name, 100 * knn.car.iou(), 100 * nearest.car.iou(), 100 * knn.vehicle.iou(), knn.points);
  EXPECT_EQ(knn.points, 113899u);
  // Measured: FoV 67.7 (kNN) / 63.5 (nearest); full turn 57.7 / 54.1.
  EXPECT_GE(knn.car.iou(), std::string(name) == "mininet3d-tiny-fov" ? 0.60 : 0.55);
  EXPECT_GT(knn.car.iou(), nearest.car.iou());  // the clean-up helps points that lost a pixel
}

TEST(SimTrainedHdl64Real, FindsKittiCarsWithoutRealTrainingData) {
  // The project's RangeDSNet trained on the simulated HDL-64E only (tools/train/run.sh hdl64,
  // no intensity, real-sensor ring assignment): its sim-to-real car IoU on the SqueezeSeg
  // samples, through the same C++ stage the pipeline runs.
  REQUIRE_SHARED_DATA();
  const Taxonomy tax = io::default_taxonomy();
  const fs::path m = fs::path(SEMFUSE_SOURCE_DIR) / "models" / "rangeds-hdl64-64x1024" /
                     "rangeds-hdl64-64x1024.yaml";
  const LidarSegmenterConfig cfg = config::load_model_manifest(m, data, tax).lidar_segmenter;
  EXPECT_EQ(cfg.intensity_scale, 0.f);  // trained without intensity
  const SqueezeSegScore s = squeezeseg_score(cfg, data, tax);
  std::printf("SqueezeSeg samples, rangeds-hdl64-64x1024: car IoU %.1f, car+truck IoU %.1f\n",
              100 * s.car.iou(), 100 * s.vehicle.iou());
  EXPECT_EQ(s.points, 113899u);
  // Measured 61.6 (car+truck 50.7; MiniNet3D-tiny, trained on real data: 57.7). Issue target 40.
  EXPECT_GE(s.car.iou(), 0.55);
}

}  // namespace
}  // namespace semfuse::perception
