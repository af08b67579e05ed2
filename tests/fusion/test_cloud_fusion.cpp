#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <random>
#include <vector>

#include "naive_cloud_fusion.hpp"
#include "naive_cloud_scene.hpp"
#include "semfuse/core/error.hpp"
#include "semfuse/fusion/cloud_fusion.hpp"
#include "semfuse/fusion/depth_cluster.hpp"

namespace semfuse::fusion {
namespace {

using testing::camera_looking;

constexpr std::size_t kC = 4;  // building, road, person, pole in these small worlds
constexpr Label kBuilding = 0, kPerson = 2, kPole = 3;

PinholeCamera test_camera() { return {640, 480, 500.0, 500.0, 319.5, 239.5}; }

Trajectory static_trajectory() {
  Trajectory t;
  t.push_back(0, Pose());
  t.push_back(from_seconds(100.0), Pose());
  return t;
}

PointCloud cloud_of(const std::vector<Eigen::Vector3f>& pts, Stamp stamp = from_seconds(1.0)) {
  PointCloud pc;
  pc.stamp = stamp;
  for (const auto& p : pts) pc.push_back(p.x(), p.y(), p.z());
  return pc;
}

ProbabilityImage constant_image(int w, int h, const std::vector<float>& row) {
  ProbabilityImage img(w, h, row.size());
  for (int v = 0; v < h; ++v)
    for (int u = 0; u < w; ++u) std::copy(row.begin(), row.end(), img.at(u, v));
  return img;
}

ClassProbabilities rows_of(std::size_t n, const std::vector<float>& row) {
  ClassProbabilities p(n, row.size());
  for (std::size_t i = 0; i < n; ++i) std::copy(row.begin(), row.end(), p.row(i));
  return p;
}

CameraObservation observation(const PinholeCamera& cam, const ProbabilityImage* image,
                              const std::vector<Detection>* dets = nullptr,
                              const Pose& T_B_C = camera_looking(0, 0, Eigen::Vector3d::Zero()),
                              Stamp stamp = from_seconds(1.0)) {
  return {"cam", cam, T_B_C, stamp, image, dets};
}

// 3 classes with p1 = u / 1000, p2 = v / 1000: bilinear sampling returns (u, v) exactly.
ProbabilityImage gradient_image(int w, int h) {
  ProbabilityImage img(w, h, 3);
  for (int v = 0; v < h; ++v) {
    for (int u = 0; u < w; ++u) {
      float* p = img.at(u, v);
      p[1] = static_cast<float>(u) / 1000.f;
      p[2] = static_cast<float>(v) / 1000.f;
      p[0] = 1.f - p[1] - p[2];
    }
  }
  return img;
}

CloudFusionConfig image_only_config() {
  CloudFusionConfig c;
  c.w_img = 1.f;
  c.occlusion = false;
  return c;
}

// ---------------------------------------------------------------------------------------------
// Eq. 1 and projection

TEST(CloudFusion, MotionCompensatedTransformIsTheEq1Chain) {
  const double omega = std::numbers::pi / 2;  // 90°/s
  Trajectory traj;
  for (int j = 0; j <= 10; ++j) {
    const double t = 0.1 * j;
    traj.push_back(from_seconds(t), Pose::from_rpy(0, 0, omega * t, Eigen::Vector3d(t, 0, 0)));
  }
  const Pose T_B_C = camera_looking(0.3, -0.1, Eigen::Vector3d(0.2, 0.1, -0.1));
  const Pose T_B_L = Pose::from_rpy(0.01, 0.02, 0.5, Eigen::Vector3d(0, 0, 0.2));
  const double ts = 0.23, tc = 0.31;
  const Pose T_W_Bs = Pose::from_rpy(0, 0, omega * ts, Eigen::Vector3d(ts, 0, 0));
  const Pose T_W_Bc = Pose::from_rpy(0, 0, omega * tc, Eigen::Vector3d(tc, 0, 0));
  const Pose expected = T_B_C.inverse() * T_W_Bc.inverse() * T_W_Bs * T_B_L;
  const Pose got = motion_compensated_T_C_L(traj, T_B_C, T_B_L, from_seconds(tc), from_seconds(ts));
  EXPECT_TRUE(is_approx(got, expected, 1e-9, 1e-9));
  EXPECT_THROW((void)motion_compensated_T_C_L(traj, T_B_C, T_B_L, from_seconds(2.0), 0),
               RangeError);
}

TEST(CloudFusion, ProjectsOntoTheHandComputedPixel) {
  // p_L = (5, 1.013, −0.5) → p_C = (−1.013, 0.5, 5) → u = 500·(−0.2026) + 319.5 = 218.2,
  // v = 500·0.1 + 239.5 = 289.5.
  const PointCloud pc = cloud_of({{5.f, 1.013f, -0.5f}});
  const ProbabilityImage img = gradient_image(640, 480);
  const CameraObservation cams[] = {observation(test_camera(), &img)};
  CloudFusion fusion(image_only_config(), 3);
  const CloudFusionResult r = fusion.fuse(pc, nullptr, static_trajectory(), Pose(), cams);
  ASSERT_EQ(r.stats.cameras[0].sampled, 1u);
  EXPECT_NEAR(r.cloud.probabilities(0, 1) * 1000.f, 218.2f, 2e-3f);
  EXPECT_NEAR(r.cloud.probabilities(0, 2) * 1000.f, 289.5f, 2e-3f);
  EXPECT_EQ(r.cloud.sources[0], camera_source_bit(0));
}

TEST(CloudFusion, ProjectsThroughTheLensDistortion) {
  const PinholeCamera cam(848, 480, 425.0, 424.0, 421.5, 241.2,
                          Distortion{-0.055, 0.065, 0.0007, -0.0004, -0.02});
  const Eigen::Vector3d p_C(1.4, -0.9, 3.0);
  Eigen::Vector2d uv = Eigen::Vector2d::Zero();
  ASSERT_TRUE(cam.project(p_C, &uv));
  // Base = camera looking along +x: p_B = (z, −x, −y).
  const PointCloud pc = cloud_of({Eigen::Vector3f(3.f, -1.4f, 0.9f)});
  const ProbabilityImage img = gradient_image(848, 480);
  const CameraObservation cams[] = {observation(cam, &img)};
  CloudFusion fusion(image_only_config(), 3);
  const CloudFusionResult r = fusion.fuse(pc, nullptr, static_trajectory(), Pose(), cams);
  EXPECT_NEAR(r.cloud.probabilities(0, 1) * 1000.f, uv.x(), 3e-3);
  EXPECT_NEAR(r.cloud.probabilities(0, 2) * 1000.f, uv.y(), 3e-3);
}

TEST(CloudFusion, BilinearInterpolationMatchesHandValues) {
  // 2×2 image, sample at (u, v) = (0.25, 0.75): weights 0.1875, 0.0625, 0.5625, 0.1875.
  ProbabilityImage img(2, 2, 2);
  const float px[4][2] = {{1.f, 0.f}, {0.f, 1.f}, {0.5f, 0.5f}, {0.2f, 0.8f}};
  for (int i = 0; i < 4; ++i) std::copy(px[i], px[i] + 2, img.at(i % 2, i / 2));
  const PinholeCamera cam(2, 2, 100.0, 100.0, 0.5, 0.5);
  // u = 100·x/z + 0.5 = 0.25 → x/z = −0.0025; v = 0.75 → y/z = 0.0025; at z = 10.
  const PointCloud pc = cloud_of({Eigen::Vector3f(10.f, 0.025f, -0.025f)});
  const CameraObservation cams[] = {observation(cam, &img)};
  CloudFusion fusion(image_only_config(), 2);
  const CloudFusionResult r = fusion.fuse(pc, nullptr, static_trajectory(), Pose(), cams);
  EXPECT_NEAR(r.cloud.probabilities(0, 1), 0.0625f + 0.5625f * 0.5f + 0.1875f * 0.8f, 1e-5f);
  EXPECT_NEAR(r.cloud.probabilities(0, 0), 0.1875f + 0.5625f * 0.5f + 0.1875f * 0.2f, 1e-5f);
}

TEST(CloudFusion, SamplesALowerResolutionProbabilityImage) {
  // The 320×240 image of a 640×480 camera: pixel (218.2, 289.5) maps to
  // ((218.2 + 0.5)/2 − 0.5, (289.5 + 0.5)/2 − 0.5) = (108.85, 144.5).
  const PointCloud pc = cloud_of({{5.f, 1.013f, -0.5f}});
  const ProbabilityImage img = gradient_image(320, 240);
  const CameraObservation cams[] = {observation(test_camera(), &img)};
  CloudFusion fusion(image_only_config(), 3);
  const CloudFusionResult r = fusion.fuse(pc, nullptr, static_trajectory(), Pose(), cams);
  EXPECT_NEAR(r.cloud.probabilities(0, 1) * 1000.f, 108.85f, 2e-3f);
  EXPECT_NEAR(r.cloud.probabilities(0, 2) * 1000.f, 144.5f, 2e-3f);
}

TEST(CloudFusion, CompactImagesSampleWithinTheQuantisationError) {
  // Random 15-class image: 8-bit sampling stays within 2/255 of the float sampling, rows sum to 1.
  ProbabilityImage img(64, 48, 15);
  std::mt19937 rng(3);
  std::uniform_real_distribution<float> unit(0.f, 1.f);
  for (std::size_t px = 0; px < img.pixels(); ++px) {
    float* p = img.data() + px * 15;
    float sum = 0.f;
    for (int c = 0; c < 15; ++c) sum += p[c] = unit(rng) * unit(rng);
    for (int c = 0; c < 15; ++c) p[c] /= sum;
  }
  CompactProbabilityImage compact;
  compact.assign(img);
  EXPECT_EQ(compact.stride(), 16u);
  PointCloud pc;
  for (int i = 0; i < 200; ++i) pc.push_back(5.f, unit(rng) * 4.f - 2.f, unit(rng) * 3.f - 1.5f);
  const PinholeCamera cam = test_camera();
  CameraObservation with_float = observation(cam, &img);
  CameraObservation with_compact = observation(cam, nullptr);
  with_compact.compact_probabilities = &compact;
  CloudFusion fusion(image_only_config(), 15);
  const CloudFusionResult a =
      fusion.fuse(pc, nullptr, static_trajectory(), Pose(), {&with_float, 1});
  const CloudFusionResult b =
      fusion.fuse(pc, nullptr, static_trajectory(), Pose(), {&with_compact, 1});
  ASSERT_GT(a.stats.cameras[0].sampled, 100u);
  EXPECT_EQ(a.stats.cameras[0].sampled, b.stats.cameras[0].sampled);
  float worst = 0.f;
  for (std::size_t i = 0; i < pc.size(); ++i) {
    float sum = 0.f;
    for (int c = 0; c < 15; ++c) {
      worst = std::max(worst, std::abs(a.cloud.probabilities(i, c) - b.cloud.probabilities(i, c)));
      sum += b.cloud.probabilities(i, c);
    }
    EXPECT_NEAR(sum, 1.f, 1e-5f);
  }
  EXPECT_LT(worst, 2.f / 255.f);
  EXPECT_GT(worst, 0.f);  // it is quantised
}

TEST(CloudFusion, RejectsPointsBehindOutsideOrOutOfRange) {
  const PointCloud pc = cloud_of({{-5.f, 0.f, 0.f},   // behind the camera
                                  {5.f, 20.f, 0.f},   // outside the image
                                  {0.1f, 0.f, 0.f},   // closer than min_range_m
                                  {300.f, 0.f, 0.f},  // beyond max_range_m
                                  {5.f, 0.f, 0.f}});  // seen
  const ProbabilityImage img = constant_image(640, 480, {0.f, 1.f, 0.f, 0.f});
  const ClassProbabilities lidar = rows_of(5, {1.f, 0.f, 0.f, 0.f});
  const CameraObservation cams[] = {observation(test_camera(), &img)};
  CloudFusion fusion(CloudFusionConfig{}, kC);
  const CloudFusionResult r = fusion.fuse(pc, &lidar, static_trajectory(), Pose(), cams);
  EXPECT_EQ(r.stats.skipped_out_of_range, 2u);
  EXPECT_EQ(r.stats.cameras[0].in_view, 1u);
  EXPECT_EQ(r.stats.seen_by_camera, 1u);
  for (int i = 0; i < 4; ++i) {
    EXPECT_EQ(r.cloud.sources[i], kSourceLidar) << i;
    EXPECT_EQ(r.cloud.labels[i], kBuilding) << i;
  }
  EXPECT_EQ(r.cloud.sources[4], kSourceLidar | camera_source_bit(0));
}

// ---------------------------------------------------------------------------------------------
// Eq. 2 and eq. 3

TEST(CloudFusion, Eq2LinearCombinationWithLidar) {
  const PointCloud pc = cloud_of({{5.f, 0.f, 0.f}, {-5.f, 0.f, 0.f}});
  const ProbabilityImage img = constant_image(640, 480, {0.1f, 0.1f, 0.8f});
  const ClassProbabilities lidar = rows_of(2, {0.7f, 0.2f, 0.1f});
  const CameraObservation cams[] = {observation(test_camera(), &img)};
  CloudFusionConfig config;
  config.w_img = 0.3f;
  CloudFusion fusion(config, 3);
  const CloudFusionResult r = fusion.fuse(pc, &lidar, static_trajectory(), Pose(), cams);
  EXPECT_NEAR(r.cloud.probabilities(0, 0), 0.7f * 0.7f + 0.3f * 0.1f, 1e-6f);
  EXPECT_NEAR(r.cloud.probabilities(0, 1), 0.7f * 0.2f + 0.3f * 0.1f, 1e-6f);
  EXPECT_NEAR(r.cloud.probabilities(0, 2), 0.7f * 0.1f + 0.3f * 0.8f, 1e-6f);
  EXPECT_EQ(r.cloud.labels[0], 0);
  // The point behind the camera keeps its LiDAR row.
  EXPECT_FLOAT_EQ(r.cloud.probabilities(1, 0), 0.7f);
  EXPECT_EQ(r.cloud.sources[1], kSourceLidar);
}

TEST(CloudFusion, Eq2LogLinearPoolingIsTheNormalisedWeightedProduct) {
  const PointCloud pc = cloud_of({{5.f, 0.f, 0.f}});
  const ProbabilityImage img = constant_image(640, 480, {0.1f, 0.1f, 0.8f});
  const ClassProbabilities lidar = rows_of(1, {0.7f, 0.2f, 0.1f});
  const CameraObservation cams[] = {observation(test_camera(), &img)};
  CloudFusionConfig config;
  config.w_img = 0.3f;
  config.pooling = Pooling::kLogLinear;
  CloudFusion fusion(config, 3);
  const CloudFusionResult r = fusion.fuse(pc, &lidar, static_trajectory(), Pose(), cams);
  const double l[3] = {0.7, 0.2, 0.1}, m[3] = {0.1, 0.1, 0.8};
  double q[3], sum = 0;
  for (int c = 0; c < 3; ++c) sum += q[c] = std::pow(l[c], 0.7) * std::pow(m[c], 0.3);
  for (int c = 0; c < 3; ++c) EXPECT_NEAR(r.cloud.probabilities(0, c), q[c] / sum, 1e-5) << c;
  // 0.528 / 0.220 / 0.252 where the linear eq. 2 gives 0.52 / 0.17 / 0.31: the class that only
  // the image backs gains less.
  EXPECT_NEAR(r.cloud.probabilities(0, 0), 0.5280, 1e-3);
  EXPECT_NEAR(r.cloud.probabilities(0, 2), 0.2523, 1e-3);
  EXPECT_EQ(r.cloud.labels[0], 0);
  // A zero on one side does not veto a class outright (floor 1e-6), and rows stay normalised.
  const ClassProbabilities hard = rows_of(1, {1.f, 0.f, 0.f});
  const CloudFusionResult h = fusion.fuse(pc, &hard, static_trajectory(), Pose(), cams);
  float total = 0.f;
  for (int c = 0; c < 3; ++c) total += h.cloud.probabilities(0, c);
  EXPECT_NEAR(total, 1.f, 1e-5f);
  EXPECT_GT(h.cloud.probabilities(0, 2), 0.f);
  EXPECT_EQ(h.cloud.labels[0], 0);
}

TEST(CloudFusion, Eq2PerClassImageWeights) {
  const PointCloud pc = cloud_of({{5.f, 0.f, 0.f}});
  const ProbabilityImage img = constant_image(640, 480, {0.1f, 0.1f, 0.8f});
  const ClassProbabilities lidar = rows_of(1, {0.7f, 0.2f, 0.1f});
  const CameraObservation cams[] = {observation(test_camera(), &img)};
  const double l[3] = {0.7, 0.2, 0.1}, m[3] = {0.1, 0.1, 0.8}, w[3] = {0.2, 0.5, 0.9};
  for (const Pooling pooling : {Pooling::kLinear, Pooling::kLogLinear}) {
    CloudFusionConfig config;
    config.pooling = pooling;
    config.w_img_per_class = {0.2f, 0.5f, 0.9f};
    CloudFusion fusion(config, 3);
    const CloudFusionResult r = fusion.fuse(pc, &lidar, static_trajectory(), Pose(), cams);
    double q[3], sum = 0;
    for (int c = 0; c < 3; ++c) {
      q[c] = pooling == Pooling::kLinear ? (1 - w[c]) * l[c] + w[c] * m[c]
                                         : std::pow(l[c], 1 - w[c]) * std::pow(m[c], w[c]);
      sum += q[c];
    }
    for (int c = 0; c < 3; ++c) EXPECT_NEAR(r.cloud.probabilities(0, c), q[c] / sum, 1e-5) << c;
    // Class 2, weighted towards the image, wins.
    EXPECT_EQ(r.cloud.labels[0], 2);
  }
  CloudFusionConfig bad;
  bad.w_img_per_class = {0.2f, 0.5f};  // two weights for three classes
  EXPECT_THROW(CloudFusion(bad, 3), InputError);
  bad.w_img_per_class = {0.2f, 0.5f, 1.5f};
  EXPECT_THROW(CloudFusion(bad, 3), InputError);
}

TEST(CloudFusion, WithoutLidarTheImageAloneAndUnseenPointsUniform) {
  const PointCloud pc = cloud_of({{5.f, 0.f, 0.f}, {-5.f, 0.f, 0.f}});
  const ProbabilityImage img = constant_image(640, 480, {0.1f, 0.1f, 0.8f});
  const CameraObservation cams[] = {observation(test_camera(), &img)};
  CloudFusionConfig config;
  config.unobserved_label = 1;
  CloudFusion fusion(config, 3);
  const CloudFusionResult r = fusion.fuse(pc, nullptr, static_trajectory(), Pose(), cams);
  EXPECT_FLOAT_EQ(r.cloud.probabilities(0, 2), 0.8f);
  EXPECT_EQ(r.cloud.labels[0], 2);
  EXPECT_FLOAT_EQ(r.cloud.probabilities(1, 0), 1.f / 3.f);
  EXPECT_EQ(r.cloud.sources[1], 0);
  EXPECT_EQ(r.cloud.labels[1], 1);  // unobserved_label
}

TEST(CloudFusion, SeveralCamerasMeanIsOrderFreeSequentialIsNot) {
  const PointCloud pc = cloud_of({{5.f, 0.f, 0.f}});
  const ProbabilityImage a = constant_image(640, 480, {0.1f, 0.1f, 0.8f});
  const ProbabilityImage b = constant_image(640, 480, {0.6f, 0.3f, 0.1f});
  const ClassProbabilities lidar = rows_of(1, {0.7f, 0.2f, 0.1f});
  const CameraObservation ab[] = {observation(test_camera(), &a), observation(test_camera(), &b)};
  const CameraObservation ba[] = {ab[1], ab[0]};
  CloudFusion mean(CloudFusionConfig{}, 3);
  const CloudFusionResult r_ab = mean.fuse(pc, &lidar, static_trajectory(), Pose(), ab);
  const CloudFusionResult r_ba = mean.fuse(pc, &lidar, static_trajectory(), Pose(), ba);
  const float expected_mean[3] = {0.525f, 0.2f, 0.275f};  // ½·lidar + ½·mean(a, b)
  for (int c = 0; c < 3; ++c) {
    EXPECT_NEAR(r_ab.cloud.probabilities(0, c), expected_mean[c], 1e-6f);
    EXPECT_NEAR(r_ba.cloud.probabilities(0, c), expected_mean[c], 1e-6f);
  }
  EXPECT_EQ(r_ab.cloud.sources[0], kSourceLidar | camera_source_bit(0) | camera_source_bit(1));

  CloudFusionConfig seq_config;
  seq_config.camera_combination = CameraCombination::kSequential;
  CloudFusion seq(seq_config, 3);
  const CloudFusionResult s_ab = seq.fuse(pc, &lidar, static_trajectory(), Pose(), ab);
  const float expected_seq[3] = {0.5f, 0.225f, 0.275f};  // ½(½ lidar + ½ a) + ½ b
  for (int c = 0; c < 3; ++c) EXPECT_NEAR(s_ab.cloud.probabilities(0, c), expected_seq[c], 1e-6f);
}

TEST(CloudFusion, Eq3GaussianDetectionWeight) {
  // The point projects to (319.5, 289.5). Box 1 is centred there; box 2 has its centre 25 px
  // (half a σ) to the left of it.
  const PointCloud pc = cloud_of({{5.f, 0.f, -0.5f}});
  const ClassProbabilities lidar = rows_of(1, {0.7f, 0.2f, 0.1f, 0.f});
  std::vector<Detection> centred(1), offset(1);
  centred[0].box = {269.5f, 239.5f, 369.5f, 339.5f};
  centred[0].label = kPerson;
  centred[0].score = 0.8f;
  offset[0] = centred[0];
  offset[0].box.x0 += 25.f;
  offset[0].box.x1 += 25.f;
  CloudFusion fusion(CloudFusionConfig{}, kC);
  for (const auto* dets : {&centred, &offset}) {
    const CameraObservation cams[] = {observation(test_camera(), nullptr, dets)};
    const CloudFusionResult r = fusion.fuse(pc, &lidar, static_trajectory(), Pose(), cams);
    const float w = dets == &centred ? 0.8f : 0.8f * std::exp(-0.5f * 0.25f);
    EXPECT_NEAR(r.cloud.probabilities(0, 0), (1 - w) * 0.7f, 1e-6f);
    EXPECT_NEAR(r.cloud.probabilities(0, kPerson), (1 - w) * 0.1f + w, 1e-6f);
    EXPECT_EQ(r.cloud.labels[0], kPerson);
    EXPECT_EQ(r.cloud.sources[0], kSourceLidar | camera_source_bit(0));
    EXPECT_EQ(r.stats.cameras[0].detection_points, 1u);
  }
}

TEST(CloudFusion, Eq3AfterEq2AndStrongestBoxLast) {
  // Image then two overlapping boxes of two cameras: the weaker box is applied first, whatever
  // the camera order.
  const PointCloud pc = cloud_of({{5.f, 0.f, -0.5f}});
  const ProbabilityImage img = constant_image(640, 480, {0.f, 1.f, 0.f, 0.f});
  const ClassProbabilities lidar = rows_of(1, {1.f, 0.f, 0.f, 0.f});
  std::vector<Detection> strong(1), weak(1);
  strong[0].box = {269.5f, 239.5f, 369.5f, 339.5f};
  strong[0].label = kPerson;
  strong[0].score = 0.9f;
  weak[0] = strong[0];
  weak[0].label = kPole;
  weak[0].score = 0.4f;
  const CameraObservation order1[] = {observation(test_camera(), &img, &strong),
                                      observation(test_camera(), nullptr, &weak)};
  const CameraObservation order2[] = {order1[1], order1[0]};
  CloudFusion fusion(CloudFusionConfig{}, kC);
  // c = ½ lidar + ½ img = (0.5, 0.5, 0, 0); weak: ·0.6 + 0.4 pole; strong: ·0.1 + 0.9 person.
  const float expected[4] = {0.03f, 0.03f, 0.9f, 0.04f};
  for (const auto& cams :
       {std::span<const CameraObservation>(order1), std::span<const CameraObservation>(order2)}) {
    const CloudFusionResult r = fusion.fuse(pc, &lidar, static_trajectory(), Pose(), cams);
    for (int c = 0; c < 4; ++c) EXPECT_NEAR(r.cloud.probabilities(0, c), expected[c], 1e-6f);
  }
}

// ---------------------------------------------------------------------------------------------
// Foreground selection

TEST(DepthCluster, ClusterHoldingTheQuantile) {
  const std::vector<float> d = {2.0f, 2.1f, 2.3f, 5.0f, 5.2f, 5.3f, 5.4f, 9.0f};
  // q = 0.25 → index floor(0.25·7) = 1 → the first cluster.
  DepthCluster c = foreground_cluster(d, 0.25f, 0.5f);
  EXPECT_EQ(c.begin, 0u);
  EXPECT_EQ(c.end, 3u);
  // A smaller gap splits 2.1 | 2.3.
  c = foreground_cluster(d, 0.25f, 0.15f);
  EXPECT_EQ(c.begin, 0u);
  EXPECT_EQ(c.end, 2u);
  // q = 0.5 → index 3 → 5.0 … 5.4.
  c = foreground_cluster(d, 0.5f, 0.5f);
  EXPECT_EQ(c.begin, 3u);
  EXPECT_EQ(c.end, 7u);
  // The far outlier is its own cluster at q = 1.
  c = foreground_cluster(d, 1.f, 0.5f);
  EXPECT_EQ(c.begin, 7u);
  EXPECT_EQ(c.end, 8u);
  EXPECT_TRUE(foreground_cluster({}, 0.25f, 0.5f).empty());
  EXPECT_EQ(foreground_cluster(std::vector<float>{3.f}, 0.25f, 0.5f).size(), 1u);
}

// Ray casting of a small world seen from the base origin: a person (head, torso, two legs;
// front face at x = 4.9) in front of a wall at x = 8, optionally a ground plane 1.5 m below.
enum class Truth { kPerson, kWall, kGround };
struct PersonWorld {
  PointCloud points;
  std::vector<Truth> truth;
  Box2f box;  ///< tight box around the person in test_camera()
};

bool in_person(double y, double z) {
  const bool head = std::abs(y) <= 0.1 && z >= 0.05 && z <= 0.3;
  const bool torso = std::abs(y) <= 0.25 && z >= -0.7 && z < 0.05;
  const bool legs = std::abs(y) >= 0.05 && std::abs(y) <= 0.22 && z >= -1.5 && z < -0.7;
  return head || torso || legs;
}

PersonWorld person_world(bool ground) {
  PersonWorld world;
  world.points.stamp = from_seconds(1.0);
  for (int r = 0; r < 128; ++r) {
    const double elev = (45.0 - 90.0 * (r + 0.5) / 128) * std::numbers::pi / 180.0;
    for (int c = 0; c < 1024; ++c) {
      const double az = std::numbers::pi - 2.0 * std::numbers::pi * (c + 0.5) / 1024;
      const Eigen::Vector3d d(std::cos(elev) * std::cos(az), std::cos(elev) * std::sin(az),
                              std::sin(elev));
      if (d.x() < 0.3) continue;
      double t_best = 1e9;
      Truth what = Truth::kWall;
      const Eigen::Vector3d at_person = d * (4.9 / d.x());
      if (in_person(at_person.y(), at_person.z())) {
        t_best = 4.9 / d.x();
        what = Truth::kPerson;
      } else if (const Eigen::Vector3d at_wall = d * (8.0 / d.x());
                 at_wall.z() >= -1.5 && at_wall.z() < 3.0 && std::abs(at_wall.y()) < 8.0) {
        t_best = 8.0 / d.x();
      }
      if (ground && d.z() < 0 && -1.5 / d.z() < t_best) {
        t_best = -1.5 / d.z();
        what = Truth::kGround;
      }
      if (t_best > 1e8) continue;
      const Eigen::Vector3d p = d * t_best;
      world.points.push_back(static_cast<float>(p.x()), static_cast<float>(p.y()),
                             static_cast<float>(p.z()));
      world.truth.push_back(what);
    }
  }
  // Tight box: the projection of the person's extent (y ∈ ±0.25, z ∈ [−1.5, 0.3]) at x = 4.9.
  const PinholeCamera cam = test_camera();
  Eigen::Vector2d lo = Eigen::Vector2d::Zero(), hi = Eigen::Vector2d::Zero();
  (void)cam.project(Eigen::Vector3d(-0.25, -0.3, 4.9), &lo);
  (void)cam.project(Eigen::Vector3d(0.25, 1.5, 4.9), &hi);
  world.box = {static_cast<float>(lo.x()), static_cast<float>(lo.y()), static_cast<float>(hi.x()),
               static_cast<float>(hi.y())};
  return world;
}

struct LabelCounts {
  std::size_t person_total = 0, person_as_person = 0, wall_as_person = 0, ground_as_person = 0;
};

LabelCounts fuse_person(const PersonWorld& world, const CloudFusionConfig& config) {
  // A poor LiDAR segmentation that sees no person; one camera with a person box only.
  const ClassProbabilities lidar = rows_of(world.points.size(), {0.4f, 0.2f, 0.2f, 0.2f});
  std::vector<Detection> dets(1);
  dets[0].box = world.box;
  dets[0].label = kPerson;
  dets[0].score = 0.9f;
  const CameraObservation cams[] = {observation(test_camera(), nullptr, &dets)};
  CloudFusion fusion(config, kC);
  const CloudFusionResult r = fusion.fuse(world.points, &lidar, static_trajectory(), Pose(), cams);
  LabelCounts counts;
  for (std::size_t i = 0; i < world.truth.size(); ++i) {
    const bool person = r.cloud.labels[i] == kPerson;
    switch (world.truth[i]) {
      case Truth::kPerson:
        ++counts.person_total;
        counts.person_as_person += person;
        break;
      case Truth::kWall:
        counts.wall_as_person += person;
        break;
      case Truth::kGround:
        counts.ground_as_person += person;
        break;
    }
  }
  return counts;
}

TEST(CloudFusion, Fig7PlainBoxProjectionLabelsTheWall) {
  const PersonWorld world = person_world(false);
  CloudFusionConfig config;
  config.foreground_clustering = false;
  const LabelCounts counts = fuse_person(world, config);
  ASSERT_GT(counts.person_total, 200u);
  EXPECT_EQ(counts.person_as_person, counts.person_total);
  EXPECT_GT(counts.wall_as_person, 30u);  // beside the head and between the legs
}

TEST(CloudFusion, Fig7ForegroundClusterLabelsThePersonNotTheWall) {
  const PersonWorld world = person_world(false);
  const LabelCounts counts = fuse_person(world, CloudFusionConfig{});
  ASSERT_GT(counts.person_total, 200u);
  EXPECT_EQ(counts.person_as_person, counts.person_total);
  EXPECT_EQ(counts.wall_as_person, 0u);
}

TEST(CloudFusion, GroundTestCutsGroundContinuousInDepth) {
  // With a ground plane, the ground between the legs runs in depth from the feet to the wall:
  // clustering alone chains person, ground and wall. The ground test cuts the chain.
  const PersonWorld world = person_world(true);
  const LabelCounts plain = fuse_person(world, CloudFusionConfig{});
  EXPECT_GT(plain.ground_as_person, 0u);
  CloudFusionConfig config;
  config.ground_test = true;
  const LabelCounts cut = fuse_person(world, config);
  EXPECT_EQ(cut.ground_as_person, 0u);
  EXPECT_EQ(cut.wall_as_person, 0u);
  // Only the feet (within ground_margin_m of the lowest in-box point) are lost.
  EXPECT_GT(cut.person_as_person, cut.person_total * 85 / 100);
}

// ---------------------------------------------------------------------------------------------
// Occlusion

TEST(CloudFusion, PointBehindAPoleIsNotLabelledPole) {
  // LiDAR at the base origin, camera 0.3 m to its left: the camera sees the pole (x = 5,
  // |y| ≤ 0.05) in front of wall points that the LiDAR sees beside it.
  PointCloud pc;
  pc.stamp = from_seconds(1.0);
  std::vector<bool> is_pole;
  for (int r = 0; r < 128; ++r) {
    const double elev = (45.0 - 90.0 * (r + 0.5) / 128) * std::numbers::pi / 180.0;
    for (int c = 0; c < 1024; ++c) {
      const double az = std::numbers::pi - 2.0 * std::numbers::pi * (c + 0.5) / 1024;
      const Eigen::Vector3d d(std::cos(elev) * std::cos(az), std::cos(elev) * std::sin(az),
                              std::sin(elev));
      if (d.x() < 0.3) continue;
      const Eigen::Vector3d at_pole = d * (5.0 / d.x());
      const bool pole = std::abs(at_pole.y()) <= 0.05 && std::abs(at_pole.z()) < 1.5;
      const Eigen::Vector3d p = d * ((pole ? 5.0 : 10.0) / d.x());
      if (std::abs(p.z()) > 3.0) continue;
      pc.push_back(static_cast<float>(p.x()), static_cast<float>(p.y()), static_cast<float>(p.z()));
      is_pole.push_back(pole);
    }
  }
  // Image segmentation: the pole's exact silhouette in the camera, building elsewhere.
  const PinholeCamera cam = test_camera();
  const Pose T_B_C = camera_looking(0, 0, Eigen::Vector3d(0, 0.3, 0));
  ProbabilityImage img = constant_image(640, 480, {0.94f, 0.02f, 0.02f, 0.02f});
  for (int v = 0; v < 480; ++v) {
    for (int u = 0; u < 640; ++u) {
      const Eigen::Vector3d ray_C = cam.unproject(Eigen::Vector2d(u, v));
      const Eigen::Vector3d ray_B = T_B_C.rotation() * ray_C;
      const Eigen::Vector3d at = T_B_C.translation() + ray_B * ((5.0 - 0.0) / ray_B.x());
      if (std::abs(at.y()) <= 0.05 && std::abs(at.z()) < 1.5) {
        const float pole[4] = {0.02f, 0.02f, 0.02f, 0.94f};
        std::copy(pole, pole + 4, img.at(u, v));
      }
    }
  }
  const ClassProbabilities lidar = rows_of(pc.size(), {0.55f, 0.15f, 0.15f, 0.15f});
  const CameraObservation cams[] = {observation(cam, &img, nullptr, T_B_C)};
  const auto count = [&](bool occlusion) {
    CloudFusionConfig config;
    config.occlusion = occlusion;
    CloudFusion fusion(config, kC);
    const CloudFusionResult r = fusion.fuse(pc, &lidar, static_trajectory(), Pose(), cams);
    std::size_t wall_as_pole = 0, pole_as_pole = 0, poles = 0;
    for (std::size_t i = 0; i < pc.size(); ++i) {
      const bool labelled_pole = r.cloud.labels[i] == kPole;
      if (is_pole[i]) {
        ++poles;
        pole_as_pole += labelled_pole;
      } else {
        wall_as_pole += labelled_pole;
      }
    }
    return std::tuple{wall_as_pole, pole_as_pole, poles, r.stats.cameras[0].occluded};
  };
  const auto [wall_without, pole_without, poles, occluded_without] = count(false);
  const auto [wall_with, pole_with, poles_with, occluded_with] = count(true);
  ASSERT_GT(poles, 50u);
  EXPECT_GT(wall_without, 10u);  // the wall behind the pole in the camera's view
  EXPECT_EQ(wall_with, 0u);
  EXPECT_GT(occluded_with, wall_without);
  EXPECT_EQ(occluded_without, 0u);
  EXPECT_GT(pole_with, poles * 9 / 10);  // the pole itself still takes its label
}

// ---------------------------------------------------------------------------------------------
// Motion compensation: 90°/s yaw

TEST(CloudFusion, MotionCompensationAt90DegPerSecondYaw) {
  const double omega = std::numbers::pi / 2;
  const Stamp t0 = from_seconds(10.0);
  Trajectory traj;
  for (int j = -5; j <= 30; ++j) {
    const double t = 0.01 * j;
    traj.push_back(t0 + from_seconds(t), Pose::from_rpy(0, 0, omega * t, Eigen::Vector3d(t, 0, 1)));
  }
  const Pose T_B_L = Pose::translation_only(Eigen::Vector3d(0, 0, 0.2));
  const Pose T_B_C = camera_looking(0, 0, Eigen::Vector3d(0.1, 0, 0));
  const PinholeCamera cam = test_camera();
  const Stamp t_image = t0 + from_millis(60);

  // 1024 columns, one time offset each (0.1 s sweep). The marker is in column 102 (≈ 10 ms);
  // the other points lie behind the camera. The image is 50 ms after the marker: 4.5° of yaw.
  PointCloud pc;
  pc.stamp = t0;
  const Eigen::Vector3d p_W(6.0, 1.0, 1.5);
  Eigen::Vector2d expected_uv = Eigen::Vector2d::Zero(), uncompensated_uv = expected_uv;
  for (int c = 0; c < 1024; ++c) {
    const auto offset = static_cast<std::int32_t>(100'000'000LL * c / 1024);
    if (c == 102) {
      const Pose T_W_L = traj.at(t0 + offset) * T_B_L;
      const Eigen::Vector3d p_L = T_W_L.inverse() * p_W;
      pc.push_back(static_cast<float>(p_L.x()), static_cast<float>(p_L.y()),
                   static_cast<float>(p_L.z()), 0.f, offset);
      ASSERT_TRUE(cam.project(Eigen::Vector3d((T_B_C.inverse() * traj.at(t_image).inverse()) * p_W),
                              &expected_uv));
      ASSERT_TRUE(cam.project(Eigen::Vector3d(T_B_C.inverse() * T_B_L * p_L), &uncompensated_uv));
    } else {
      pc.push_back(-5.f, 0.f, 0.f, 0.f, offset);
    }
  }
  const ProbabilityImage img = gradient_image(640, 480);
  const CameraObservation cams[] = {observation(cam, &img, nullptr, T_B_C, t_image)};
  const auto fused_uv = [&](bool compensation) {
    CloudFusionConfig config = image_only_config();
    config.motion_compensation = compensation;
    CloudFusion fusion(config, 3);
    const CloudFusionResult r = fusion.fuse(pc, nullptr, traj, T_B_L, cams);
    EXPECT_EQ(r.stats.cameras[0].sampled, 1u);
    return Eigen::Vector2d(r.cloud.probabilities(102, 1) * 1000.0,
                           r.cloud.probabilities(102, 2) * 1000.0);
  };
  const Eigen::Vector2d with = fused_uv(true), without = fused_uv(false);
  EXPECT_LT((with - expected_uv).norm(), 0.01);
  // Without compensation the point lands where 4.5° of yaw (≈ 39 px at f = 500) move it.
  EXPECT_LT((without - uncompensated_uv).norm(), 0.01);
  EXPECT_GT((without - expected_uv).norm(), 35.0);
}

// ---------------------------------------------------------------------------------------------
// Bad input

TEST(CloudFusion, BadCamerasAreSkippedTheRestStillFuses) {
  const PointCloud pc = cloud_of({{5.f, 0.f, 0.f}, {-5.f, 0.f, 0.f}});
  const ClassProbabilities lidar = rows_of(2, {0.7f, 0.2f, 0.1f, 0.f});
  const ProbabilityImage good = constant_image(640, 480, {0.f, 0.f, 1.f, 0.f});
  const ProbabilityImage wrong_classes = constant_image(640, 480, {0.5f, 0.5f});
  const ProbabilityImage empty(0, 0, kC);
  ProbabilityImage ragged(640, 480, kC);
  ragged.storage().resize(100);
  std::vector<Detection> bad_boxes(6);
  bad_boxes[0].box = {10, 10, 5, 50};  // x1 < x0
  bad_boxes[1].box = {10, 10, 50, 50};
  bad_boxes[1].label = 9;  // no such class
  bad_boxes[2].box = {10, 10, 50, 50};
  bad_boxes[2].score = 1.5f;
  bad_boxes[3].box = {std::nanf(""), 10, 50, 50};
  bad_boxes[4].box = {10, 10, 50, 50};  // usable (far from the point)
  bad_boxes[4].score = 0.5f;
  bad_boxes[5].box = {900, 10, 1000, 50};  // outside the 640×480 image
  bad_boxes[5].score = 0.5f;
  std::vector<CameraObservation> cams = {
      observation(test_camera(), &wrong_classes),
      observation(test_camera(), &empty),
      observation(test_camera(), &ragged),
      observation(test_camera(), &good, nullptr, camera_looking(0, 0, {0, 0, 0}),
                  from_seconds(500.0)),
      observation(test_camera(), nullptr, nullptr),
      observation(PinholeCamera{}, &good),
      observation(test_camera(), nullptr, &bad_boxes),
      observation(test_camera(), &good)};
  CloudFusion fusion(CloudFusionConfig{}, kC);
  const CloudFusionResult r = fusion.fuse(pc, &lidar, static_trajectory(), Pose(), cams);
  const CameraSkip expected[] = {CameraSkip::kWrongClassCount,
                                 CameraSkip::kBadProbabilityImage,
                                 CameraSkip::kBadProbabilityImage,
                                 CameraSkip::kStampOutsideTrajectory,
                                 CameraSkip::kNoInput,
                                 CameraSkip::kBadCamera,
                                 CameraSkip::kNone,
                                 CameraSkip::kNone};
  for (std::size_t k = 0; k < cams.size(); ++k) {
    EXPECT_EQ(r.stats.cameras[k].skipped, expected[k])
        << k << ": " << to_string(r.stats.cameras[k].skipped);
  }
  EXPECT_EQ(r.stats.cameras[6].detections_rejected, 5u);
  EXPECT_EQ(r.stats.cameras[6].detections_used, 0u);  // the usable box holds no point
  // The good camera still fused; the point it does not see keeps the LiDAR result.
  EXPECT_NEAR(r.cloud.probabilities(0, 2), 0.55f, 1e-6f);
  EXPECT_EQ(r.cloud.sources[0], kSourceLidar | camera_source_bit(7));
  EXPECT_FLOAT_EQ(r.cloud.probabilities(1, 0), 0.7f);
}

TEST(CloudFusion, BadPointsAreCountedAndKeepTheirLidarRow) {
  PointCloud pc = cloud_of({{5.f, 0.f, 0.f}, {std::nanf(""), 0.f, 0.f}, {5.f, 0.1f, 0.f}});
  pc.time_offset_ns = {0, 0, 0};
  pc.time_offset_ns[2] = 200'000'000;  // 1.2 s: beyond the trajectory below
  Trajectory traj;
  traj.push_back(from_seconds(0.9), Pose());
  traj.push_back(from_seconds(1.1), Pose());
  const ClassProbabilities lidar = rows_of(3, {0.7f, 0.2f, 0.1f, 0.f});
  const ProbabilityImage img = constant_image(640, 480, {0.f, 0.f, 1.f, 0.f});
  const CameraObservation cams[] = {observation(test_camera(), &img)};
  CloudFusion fusion(CloudFusionConfig{}, kC);
  const CloudFusionResult r = fusion.fuse(pc, &lidar, traj, Pose(), cams);
  EXPECT_EQ(r.stats.skipped_non_finite, 1u);
  EXPECT_EQ(r.stats.skipped_out_of_trajectory, 1u);
  EXPECT_EQ(r.stats.seen_by_camera, 1u);
  for (int i : {1, 2}) {
    EXPECT_FLOAT_EQ(r.cloud.probabilities(i, 0), 0.7f);
    EXPECT_EQ(r.cloud.labels[i], 0);
    EXPECT_EQ(r.cloud.sources[i], kSourceLidar);
  }
}

TEST(CloudFusion, InvalidArgumentsThrow) {
  const PointCloud pc = cloud_of({{5.f, 0.f, 0.f}});
  const ProbabilityImage img = constant_image(640, 480, {0.f, 0.f, 1.f, 0.f});
  const CameraObservation cam = observation(test_camera(), &img);
  CloudFusion fusion(CloudFusionConfig{}, kC);
  const ClassProbabilities wrong_rows = rows_of(2, {1.f, 0.f, 0.f, 0.f});
  const ClassProbabilities wrong_classes = rows_of(1, {1.f, 0.f, 0.f});
  EXPECT_THROW((void)fusion.fuse(pc, &wrong_rows, static_trajectory(), Pose(), {&cam, 1}),
               InputError);
  EXPECT_THROW((void)fusion.fuse(pc, &wrong_classes, static_trajectory(), Pose(), {&cam, 1}),
               InputError);
  const std::vector<CameraObservation> fifteen(15, cam);
  EXPECT_THROW((void)fusion.fuse(pc, nullptr, static_trajectory(), Pose(), fifteen), InputError);
  EXPECT_THROW((void)fusion.fuse(pc, nullptr, Trajectory{}, Pose(), {&cam, 1}), InputError);
  PointCloud ragged = pc;
  ragged.intensity = {1.f, 2.f};
  EXPECT_THROW((void)fusion.fuse(ragged, nullptr, static_trajectory(), Pose(), {&cam, 1}),
               InputError);
  // Without cameras an empty trajectory is fine: the LiDAR result comes out.
  const ClassProbabilities lidar = rows_of(1, {0.f, 1.f, 0.f, 0.f});
  EXPECT_EQ(fusion.fuse(pc, &lidar, Trajectory{}, Pose(), {}).cloud.labels[0], 1);

  CloudFusionConfig bad;
  bad.w_img = 1.5f;
  EXPECT_THROW(CloudFusion(bad, kC), InputError);
  bad = {};
  bad.occlusion_cell_px = 0;
  EXPECT_THROW(CloudFusion(bad, kC), InputError);
  bad = {};
  bad.threads = 0;
  EXPECT_THROW(CloudFusion(bad, kC), InputError);
  EXPECT_THROW(CloudFusion(CloudFusionConfig{}, 0), InputError);
  EXPECT_THROW(CloudFusion(CloudFusionConfig{}, 300), InputError);
}

TEST(CloudFusion, EmptyScanGivesAnEmptyCloud) {
  const ProbabilityImage img = constant_image(640, 480, {0.f, 0.f, 1.f, 0.f});
  const CameraObservation cams[] = {observation(test_camera(), &img)};
  CloudFusion fusion(CloudFusionConfig{}, kC);
  const ClassProbabilities none(0, kC);
  const CloudFusionResult r = fusion.fuse(PointCloud{}, &none, static_trajectory(), Pose(), cams);
  EXPECT_EQ(r.cloud.size(), 0u);
  EXPECT_EQ(r.cloud.probabilities.rows(), 0u);
  EXPECT_EQ(r.stats.cameras[0].in_view, 0u);
}

TEST(CloudFusion, ValidationRejectsBadProbabilityValuesWhenAskedTo) {
  const PointCloud pc = cloud_of({{5.f, 0.f, 0.f}});
  ProbabilityImage img = constant_image(640, 480, {0.f, 0.f, 1.f, 0.f});
  img.at(3, 3)[0] = std::nanf("");
  const CameraObservation cams[] = {observation(test_camera(), &img)};
  CloudFusionConfig config;
  config.validate_probabilities = true;
  CloudFusion fusion(config, kC);
  EXPECT_EQ(fusion.fuse(pc, nullptr, static_trajectory(), Pose(), cams).stats.cameras[0].skipped,
            CameraSkip::kBadProbabilityImage);
  ClassProbabilities lidar = rows_of(1, {0.5f, 0.f, 0.f, 0.f});
  EXPECT_THROW((void)fusion.fuse(pc, &lidar, static_trajectory(), Pose(), {}), InputError);
}

// ---------------------------------------------------------------------------------------------
// Fast path against the naive per-point reference

void expect_same(const CloudFusionResult& fast, const CloudFusionResult& ref,
                 std::size_t allowed_mismatches) {
  ASSERT_EQ(fast.cloud.size(), ref.cloud.size());
  const std::size_t n = fast.cloud.size(), C = fast.cloud.probabilities.classes();
  std::size_t mismatches = 0;
  for (std::size_t i = 0; i < n; ++i) {
    bool same = fast.cloud.sources[i] == ref.cloud.sources[i];
    for (std::size_t c = 0; c < C && same; ++c) {
      same = std::abs(fast.cloud.probabilities(i, c) - ref.cloud.probabilities(i, c)) < 2e-4f;
    }
    same = same && fast.cloud.labels[i] == ref.cloud.labels[i];
    mismatches += !same;
  }
  EXPECT_LE(mismatches, allowed_mismatches) << "of " << n << " points";
  EXPECT_EQ(fast.stats.skipped_non_finite, ref.stats.skipped_non_finite);
  EXPECT_EQ(fast.stats.skipped_out_of_range, ref.stats.skipped_out_of_range);
  EXPECT_EQ(fast.stats.skipped_out_of_trajectory, ref.stats.skipped_out_of_trajectory);
  ASSERT_EQ(fast.stats.cameras.size(), ref.stats.cameras.size());
  for (std::size_t k = 0; k < fast.stats.cameras.size(); ++k) {
    const CameraFusionStats &a = fast.stats.cameras[k], &b = ref.stats.cameras[k];
    EXPECT_EQ(a.skipped, b.skipped) << k;
    EXPECT_NEAR(static_cast<double>(a.sampled), static_cast<double>(b.sampled),
                static_cast<double>(allowed_mismatches))
        << k;
    EXPECT_EQ(a.detections_used, b.detections_used) << k;
    EXPECT_NEAR(static_cast<double>(a.detection_points), static_cast<double>(b.detection_points),
                static_cast<double>(allowed_mismatches))
        << k;
  }
}

struct NaiveCase {
  const char* name;
  CloudFusionConfig config;
  bool with_lidar = true;
  bool distortion = true;
  int downscale = 2;
  bool compact = false;
};

std::vector<NaiveCase> naive_cases() {
  std::vector<NaiveCase> cases;
  cases.push_back({"default", CloudFusionConfig{}});
  CloudFusionConfig seq;
  seq.camera_combination = CameraCombination::kSequential;
  seq.ground_test = true;
  seq.w_img = 0.7f;
  cases.push_back({"sequential_ground", seq, false, false, 1});
  CloudFusionConfig plain;
  plain.foreground_clustering = false;
  plain.occlusion = false;
  plain.motion_compensation = false;
  cases.push_back({"plain_no_motion", plain});
  CloudFusionConfig compact;
  cases.push_back({"compact_images", compact, true, true, 2, true});
  CloudFusionConfig log_linear;
  log_linear.pooling = Pooling::kLogLinear;
  log_linear.w_img = 0.4f;
  cases.push_back({"log_linear", log_linear});
  CloudFusionConfig log_seq = log_linear;
  log_seq.camera_combination = CameraCombination::kSequential;
  cases.push_back({"log_linear_sequential", log_seq, true, false, 1});
  CloudFusionConfig per_class = log_linear;
  per_class.w_img_per_class.assign(testing::CloudSceneOptions{}.classes, 0.4f);
  per_class.w_img_per_class[1] = 0.8f;
  per_class.w_img_per_class[2] = 0.1f;
  cases.push_back({"log_linear_per_class_weights", per_class});
  CloudFusionConfig linear_per_class = per_class;
  linear_per_class.pooling = Pooling::kLinear;
  linear_per_class.camera_combination = CameraCombination::kSequential;
  cases.push_back({"linear_per_class_sequential", linear_per_class, true, false, 1});
  CloudFusionConfig threads;
  threads.threads = 2;
  threads.occlusion_cell_px = 5;
  cases.push_back({"two_threads", threads, true, true, 4});
  return cases;
}

TEST(CloudFusion, FastPathEqualsNaiveReferenceOnRandomScenes) {
  for (const NaiveCase& c : naive_cases()) {
    SCOPED_TRACE(c.name);
    testing::CloudSceneOptions o;
    o.rings = 32;
    o.columns = 512;
    o.probability_downscale = c.downscale;
    o.distortion = c.distortion;
    o.compact_images = c.compact;
    o.yaw_rate_rad_s = 1.5;
    o.seed = 11;
    const auto scene = testing::make_cloud_scene(o);
    // A few bad points too.
    scene->points_L.x[7] = std::nanf("");
    scene->points_L.y[99] = std::numeric_limits<float>::infinity();
    const ClassProbabilities* lidar = c.with_lidar ? &scene->lidar : nullptr;
    CloudFusion fusion(c.config, o.classes);
    const CloudFusionResult fast =
        fusion.fuse(scene->points_L, lidar, scene->T_W_B, scene->T_B_L, scene->cameras);
    const CloudFusionResult ref = testing::naive_cloud_fusion(
        c.config, o.classes, scene->points_L, lidar, scene->T_W_B, scene->T_B_L, scene->cameras);
    EXPECT_GT(fast.stats.seen_by_camera, scene->points_L.size() / 10);
    EXPECT_GT(fast.stats.cameras[2].detection_points, 0u);
    expect_same(fast, ref, scene->points_L.size() / 2000);
  }
}

TEST(CloudFusion, ReusedBuffersAndThreadCountGiveTheSameResult) {
  testing::CloudSceneOptions o;
  o.rings = 64;
  o.columns = 1024;
  o.probability_downscale = 2;
  const auto scene = testing::make_cloud_scene(o);
  CloudFusionConfig one;
  CloudFusionConfig two;
  two.threads = 2;
  CloudFusion f1(one, o.classes), f2(two, o.classes);
  const CloudFusionResult a =
      f1.fuse(scene->points_L, &scene->lidar, scene->T_W_B, scene->T_B_L, scene->cameras);
  CloudFusionResult b;
  for (int rep = 0; rep < 2; ++rep) {
    f2.fuse_into(scene->points_L, &scene->lidar, scene->T_W_B, scene->T_B_L, scene->cameras, &b);
  }
  EXPECT_EQ(a.cloud.probabilities.storage(), b.cloud.probabilities.storage());
  EXPECT_EQ(a.cloud.labels, b.cloud.labels);
  EXPECT_EQ(a.cloud.sources, b.cloud.sources);
  EXPECT_EQ(a.stats.seen_by_camera, b.stats.seen_by_camera);
  EXPECT_EQ(b.stats.cameras[0].name, "rgb0");
  // In place (the scan and its LiDAR rows moved in): the same result.
  PointCloud points = scene->points_L;
  ClassProbabilities lidar = scene->lidar;
  CloudFusionResult c;
  f1.fuse_in_place(std::move(points), std::move(lidar), scene->T_W_B, scene->T_B_L, scene->cameras,
                   &c);
  EXPECT_EQ(a.cloud.probabilities.storage(), c.cloud.probabilities.storage());
  EXPECT_EQ(a.cloud.labels, c.cloud.labels);
  EXPECT_EQ(a.cloud.sources, c.cloud.sources);
  EXPECT_EQ(a.cloud.points.x, c.cloud.points.x);
  // Fusing a different scan into the same result replaces it completely.
  const auto other = testing::make_cloud_scene({.rings = 16, .columns = 256, .seed = 3});
  f2.fuse_into(other->points_L, nullptr, other->T_W_B, other->T_B_L, other->cameras, &b);
  EXPECT_EQ(b.cloud.size(), other->points_L.size());
  EXPECT_EQ(b.cloud.probabilities.rows(), other->points_L.size());
}

}  // namespace
}  // namespace semfuse::fusion
