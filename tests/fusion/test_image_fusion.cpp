#include <fmt/format.h>
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "naive_image_fusion.hpp"
#include "naive_image_scene.hpp"
#include "semfuse/core/error.hpp"
#include "semfuse/fusion/detection_weight.hpp"
#include "semfuse/fusion/image_fusion.hpp"

namespace semfuse::fusion {
namespace {

using testing::NaiveImageFusion;
using testing::PlaneScene;
using testing::SceneObject;

constexpr std::size_t kClasses = 15;
constexpr Label kPerson = 6, kCar = 8;
constexpr Stamp kFrame = 100'000'000;  // 10 Hz

std::vector<float> uav15_alphas() {
  return {0.3f, 0.3f, 0.3f, 0.3f, 0.35f, 0.3f, 0.8f, 0.8f,
          0.7f, 0.7f, 0.4f, 0.4f, 0.4f,  0.5f, 0.5f};
}

PinholeCamera small_camera(bool distorted = false) {
  if (distorted)
    return {320, 240, 170.0, 169.0, 161.2, 118.7, Distortion{-0.05, 0.06, 7e-4, -4e-4, -0.02}};
  return {320, 240, 170.0, 170.0, 159.5, 119.5};
}

PlaneScene street() {
  PlaneScene s;
  s.objects.push_back({{-1.2, -0.3, 6.0}, {-0.6, 1.5, 6.4}, kPerson});
  s.objects.push_back({{1.0, 0.2, 8.0}, {3.0, 1.5, 10.0}, kCar});
  return s;
}

/// Fraction of pixels whose label differs.
double label_difference(const std::vector<Label>& a, const std::vector<Label>& b) {
  std::size_t diff = 0;
  for (std::size_t i = 0; i < a.size(); ++i) diff += a[i] != b[i];
  return static_cast<double>(diff) / static_cast<double>(a.size());
}

/// Compares fast-path probabilities with the naive reference: returns the fraction of pixels
/// whose largest class difference exceeds tol.
double fraction_differing(const ProbabilityImage& a, const ProbabilityImage& b, float tol,
                          float* max_diff = nullptr, double* mean_diff = nullptr) {
  EXPECT_EQ(a.width(), b.width());
  EXPECT_EQ(a.height(), b.height());
  EXPECT_EQ(a.classes(), b.classes());
  std::size_t bad = 0;
  float worst = 0.f;
  double sum = 0.0;
  for (std::size_t i = 0; i < a.pixels(); ++i) {
    float m = 0.f;
    for (std::size_t k = 0; k < a.classes(); ++k) {
      const float d = std::abs(a.data()[i * a.classes() + k] - b.data()[i * b.classes() + k]);
      m = std::max(m, d);
      sum += d;
    }
    worst = std::max(worst, m);
    bad += m > tol;
  }
  if (max_diff != nullptr) *max_diff = worst;
  if (mean_diff != nullptr) *mean_diff = sum / static_cast<double>(a.pixels() * a.classes());
  return static_cast<double>(bad) / static_cast<double>(a.pixels());
}

/// A moving-camera sequence with depth, distortion, RGB + thermal boxes.
struct Sequence {
  PinholeCamera cam = small_camera(true);
  PinholeCamera thermal_cam{256, 204, 200.0, 200.0, 127.5, 101.5, Distortion{-0.1, 0.02, 0, 0, 0}};
  Pose T_B_C = Pose::from_rpy(0.01, -0.02, 0.005, {0.02, -0.01, 0.0});
  Pose T_B_T = Pose::from_rpy(0.0, 0.03, 0.0, {0.08, 0.0, 0.0});
  PlaneScene scene = street();
  Trajectory trajectory;
  std::mt19937 rng{7};
  int prob_width = 320, prob_height = 240;

  struct Frame {
    ProbabilityImage probs;
    cv::Mat depth;
    std::vector<Detection> rgb, thermal;
    std::vector<Label> truth;
  };

  Pose T_W_B(int i) const {
    return Pose::from_rpy(0.0, 0.01 * i, 0.004 * i, {0.05 * i, 0.01 * i, 0.15 * i});
  }
  Sequence() {
    for (int i = -1; i < 40; ++i) trajectory.push_back(i * kFrame, T_W_B(i));
  }
  Frame frame(int i) {
    Frame f;
    const testing::SceneView view = testing::render(scene, cam, T_W_B(i) * T_B_C);
    f.depth = view.depth;
    f.truth = view.labels;
    std::vector<Label> truth_small = view.labels;
    if (prob_width != cam.width()) {  // nearest-neighbour labels at the probability resolution
      truth_small.assign(static_cast<std::size_t>(prob_width) * prob_height, 0);
      for (int v = 0; v < prob_height; ++v) {
        for (int u = 0; u < prob_width; ++u) {
          const int cu = u * cam.width() / prob_width, cv_ = v * cam.height() / prob_height;
          truth_small[static_cast<std::size_t>(v) * prob_width + u] =
              view.labels[static_cast<std::size_t>(cv_) * cam.width() + cu];
        }
      }
    }
    f.probs =
        testing::noisy_probabilities(truth_small, prob_width, prob_height, kClasses, 2.f, 1.f, rng);
    f.rgb = testing::project_objects(scene, cam, T_W_B(i) * T_B_C, 0.8f);
    f.thermal = testing::project_objects(scene, thermal_cam, T_W_B(i) * T_B_T, 0.9f);
    return f;
  }
  ImageFusionInput input(int i, const Frame& f, bool with_thermal = true) const {
    ImageFusionInput in;
    in.stamp = i * kFrame;
    in.rgb_camera = cam;
    in.T_B_Crgb = T_B_C;
    in.rgb_probabilities = &f.probs;
    in.depth = &f.depth;
    in.rgb_detections = &f.rgb;
    if (with_thermal) {
      in.thermal =
          ImageFusionInput::Thermal{thermal_cam, T_B_T, i * kFrame - 20'000'000, &f.thermal};
    }
    in.trajectory = &trajectory;
    return in;
  }
};

/// An input with the given camera, probabilities and optional depth / boxes / trajectory.
ImageFusionInput make_input(Stamp stamp, const PinholeCamera& cam, const ProbabilityImage* p,
                            const cv::Mat* depth = nullptr,
                            const std::vector<Detection>* boxes = nullptr,
                            const Trajectory* trajectory = nullptr) {
  ImageFusionInput in;
  in.stamp = stamp;
  in.rgb_camera = cam;
  in.rgb_probabilities = p;
  in.depth = depth;
  in.rgb_detections = boxes;
  in.trajectory = trajectory;
  return in;
}

Detection box(float x0, float y0, float x1, float y1, Label label, float score) {
  Detection d;
  d.box = {x0, y0, x1, y1};
  d.label = label;
  d.score = score;
  return d;
}

ImageFusionConfig default_config() {
  ImageFusionConfig c;
  c.smoothing_alpha = uav15_alphas();
  return c;
}

// ----- Temporal smoothing (eq. 4) -----

TEST(ImageFusion, StaticSceneConvergesAndJitterFalls) {
  // Static camera, static scene, independent noise each frame: the fused labels must agree with
  // the truth more often than the raw segmentation and flicker much less from frame to frame.
  const PinholeCamera cam = small_camera();
  const testing::SceneView view = testing::render(street(), cam, Pose());
  std::mt19937 rng(3);
  ImageFusionConfig cfg = default_config();
  cfg.warp = WarpMode::kNone;
  ImageFusion fusion(cfg, kClasses);
  std::vector<Label> prev_raw, prev_fused;
  double raw_flicker = 0, fused_flicker = 0, raw_error = 0, fused_error = 0;
  const std::size_t n = view.labels.size();
  // Per-pixel sum and sum of squares of the true class's probability (temporal jitter).
  std::vector<double> raw_s(n), raw_s2(n), fused_s(n), fused_s2(n);
  const int frames = 14, settle = 6;
  for (int i = 0; i < frames; ++i) {
    const ProbabilityImage p = testing::noisy_probabilities(view.labels, cam.width(), cam.height(),
                                                            kClasses, 2.5f, 1.f, rng);
    const ImageFusionResult r = fusion.fuse(make_input(i * kFrame, cam, &p));
    const std::vector<Label> raw = p.argmax();
    if (i >= settle) {
      raw_flicker += label_difference(raw, prev_raw);
      fused_flicker += label_difference(r.labels, prev_fused);
      raw_error += label_difference(raw, view.labels);
      fused_error += label_difference(r.labels, view.labels);
      EXPECT_EQ(r.counters.pixels_with_history, r.counters.pixels);
      for (std::size_t j = 0; j < n; ++j) {
        const double a = p.data()[j * kClasses + view.labels[j]];
        const double b = r.probabilities.data()[j * kClasses + view.labels[j]];
        raw_s[j] += a;
        raw_s2[j] += a * a;
        fused_s[j] += b;
        fused_s2[j] += b * b;
      }
    }
    prev_raw = raw;
    prev_fused = r.labels;
  }
  const double m = frames - settle;
  double raw_std = 0, fused_std = 0;
  for (std::size_t j = 0; j < n; ++j) {
    raw_std += std::sqrt(std::max(0.0, raw_s2[j] / m - raw_s[j] * raw_s[j] / (m * m))) / n;
    fused_std += std::sqrt(std::max(0.0, fused_s2[j] / m - fused_s[j] * fused_s[j] / (m * m))) / n;
  }
  // An exponential filter with α = 0.3 scales the noise std by sqrt(α / (2 − α)) ≈ 0.42.
  EXPECT_LT(fused_std, 0.6 * raw_std) << "raw " << raw_std << " fused " << fused_std;
  EXPECT_LT(fused_flicker, 0.3 * raw_flicker)
      << "raw " << raw_flicker << " fused " << fused_flicker;
  EXPECT_LT(fused_error, 0.3 * raw_error) << "raw " << raw_error << " fused " << fused_error;
}

TEST(ImageFusion, MovingPersonWithHighAlphaFollowsWithinTwoFrames) {
  // A person stands in front of a building, then steps 60 px to the side and stays. With the
  // taxonomy's α_person = 0.8 the fused mask must be on the new position two frames later and
  // the old position released; with a static-class α of 0.3 it would still lag behind.
  const int W = 200, H = 120;
  const PinholeCamera cam(W, H, 100, 100, 99.5, 59.5);
  const auto truth_at = [&](int x0) {
    std::vector<Label> t(static_cast<std::size_t>(W) * H, 0);
    for (int v = 30; v < 100; ++v)
      for (int u = x0; u < x0 + 20; ++u) t[static_cast<std::size_t>(v) * W + u] = kPerson;
    return t;
  };
  const auto iou_after = [&](float alpha_person, int frames_after_step) {
    ImageFusionConfig cfg = default_config();
    cfg.warp = WarpMode::kNone;
    cfg.smoothing_alpha[kPerson] = alpha_person;
    ImageFusion fusion(cfg, kClasses);
    std::mt19937 rng(11);
    ImageFusionResult r;
    std::vector<Label> truth = truth_at(40);
    for (int i = 0; i < 6 + frames_after_step; ++i) {
      if (i == 6) truth = truth_at(100);
      const ProbabilityImage p =
          testing::noisy_probabilities(truth, W, H, kClasses, 3.f, 0.5f, rng);
      fusion.fuse(make_input(i * kFrame, cam, &p), &r);
    }
    std::size_t inter = 0, uni = 0;
    for (std::size_t k = 0; k < truth.size(); ++k) {
      const bool a = truth[k] == kPerson, b = r.labels[k] == kPerson;
      inter += a && b;
      uni += a || b;
    }
    return static_cast<double>(inter) / static_cast<double>(uni);
  };
  EXPECT_GT(iou_after(0.8f, 2), 0.95);
  EXPECT_GT(iou_after(0.8f, 4), 0.97);
  EXPECT_LT(iou_after(0.3f, 2), 0.5);
}

TEST(ImageFusion, DepthWarpCarriesHistoryAcrossKnownMotion) {
  // Frame 0 sees a striped wall and the ground with confident probabilities; frame 1 (camera
  // moved and turned) gets uniform probabilities, so its fused labels are the warped history.
  // They must match the labels the camera really sees at frame 1; without the warp they do not.
  const PinholeCamera cam = small_camera(true);
  PlaneScene scene;
  scene.stripe_m = 0.5;
  scene.objects.push_back({{-1.0, -0.5, 5.0}, {0.0, 1.5, 5.5}, kCar});
  const Pose T_W_B0, T_W_B1 = Pose::from_rpy(0.0, 0.06, 0.0, {0.4, 0.0, 0.8});
  Trajectory traj;
  traj.push_back(0, T_W_B0);
  traj.push_back(kFrame, T_W_B1);
  const testing::SceneView v0 = testing::render(scene, cam, T_W_B0);
  const testing::SceneView v1 = testing::render(scene, cam, T_W_B1);
  std::mt19937 rng(5);
  const ProbabilityImage p0 =
      testing::noisy_probabilities(v0.labels, cam.width(), cam.height(), kClasses, 8.f, 0.1f, rng);
  const ProbabilityImage p1(cam.width(), cam.height(), kClasses, 1.f / kClasses);
  for (const WarpMode mode : {WarpMode::kDepth, WarpMode::kNone}) {
    ImageFusionConfig cfg = default_config();
    cfg.warp = mode;
    cfg.smoothing_alpha.assign(kClasses, 0.3f);
    ImageFusion fusion(cfg, kClasses);
    ImageFusionInput in = make_input(0, cam, &p0, &v0.depth, nullptr, &traj);
    (void)fusion.fuse(in);
    in.stamp = kFrame;
    in.rgb_probabilities = &p1;
    in.depth = &v1.depth;
    const ImageFusionResult r = fusion.fuse(in);
    std::size_t agree = 0, with_history = 0, interior = 0, interior_agree = 0;
    for (int v = 0; v < cam.height(); ++v) {
      for (int u = 0; u < cam.width(); ++u) {
        const std::size_t i = static_cast<std::size_t>(v) * cam.width() + u;
        // Pixels with history have a non-uniform fused vector.
        const float* c = r.probabilities.data() + i * kClasses;
        if (*std::max_element(c, c + kClasses) < 0.2f) continue;
        ++with_history;
        agree += r.labels[i] == v1.labels[i];
        // Away from label edges (one label in the 5×5 neighbourhood at t) nearest-neighbour
        // sampling cannot pick the neighbouring class.
        bool edge = u < 2 || v < 2 || u >= cam.width() - 2 || v >= cam.height() - 2;
        for (int dv = -2; dv <= 2 && !edge; ++dv)
          for (int du = -2; du <= 2 && !edge; ++du)
            edge = v1.labels[i + dv * cam.width() + du] != v1.labels[i];
        if (edge) continue;
        ++interior;
        interior_agree += r.labels[i] == v1.labels[i];
      }
    }
    const double agreement = static_cast<double>(agree) / static_cast<double>(with_history);
    if (mode == WarpMode::kDepth) {
      EXPECT_TRUE(r.warp_applied);
      EXPECT_EQ(with_history, r.counters.pixels_with_history);
      EXPECT_EQ(r.counters.pixels_warped, r.counters.pixels_with_history);
      // Most of the image stays in view, except what the motion uncovers.
      EXPECT_GT(with_history, r.labels.size() * 7 / 10);
      EXPECT_GT(agreement, 0.95) << "warped history does not match frame 1";
      EXPECT_GT(static_cast<double>(interior_agree) / static_cast<double>(interior), 0.999)
          << "warped history does not match frame 1 away from label edges";
    } else {
      EXPECT_FALSE(r.warp_applied);
      EXPECT_LT(agreement, 0.85) << "the test scene must make the warp matter";
    }
  }
}

TEST(ImageFusion, OcclusionTestDropsDisoccludedHistory) {
  // A car close to the camera moves out of the way between frames (static camera): pixels the car
  // covered at t−1 now see the wall behind it, so their depth disagrees and history is dropped.
  const PinholeCamera cam = small_camera();
  PlaneScene a, b;
  a.stripe_m = b.stripe_m = 0;
  a.objects.push_back({{-1.0, -0.5, 4.0}, {0.5, 1.5, 4.5}, kCar});
  const testing::SceneView v0 = testing::render(a, cam, Pose()),
                           v1 = testing::render(b, cam, Pose());
  const ProbabilityImage p(cam.width(), cam.height(), kClasses, 1.f / kClasses);
  ImageFusion fusion(default_config(), kClasses);
  ImageFusionInput in = make_input(0, cam, &p, &v0.depth);
  (void)fusion.fuse(in);
  in.stamp = kFrame;
  in.depth = &v1.depth;
  const ImageFusionResult r = fusion.fuse(in);
  // Expected: every pixel keeps its history unless its depth changed by more than 10 % (the car
  // pixels, except the ground just behind the car's lower edge).
  std::size_t dropped = 0, car_pixels = 0;
  for (int v = 0; v < cam.height(); ++v) {
    for (int u = 0; u < cam.width(); ++u) {
      const float z0 = v0.depth.at<float>(v, u), z1 = v1.depth.at<float>(v, u);
      dropped += std::abs(z1 - z0) > 0.1f * z1;
      car_pixels += v0.labels[static_cast<std::size_t>(v) * cam.width() + u] == kCar;
    }
  }
  ASSERT_GT(dropped, 0.8 * car_pixels);
  ASSERT_GT(car_pixels, 1000u);
  EXPECT_NEAR(static_cast<double>(r.counters.pixels_with_history),
              static_cast<double>(r.counters.pixels - dropped), 3.0);
  // With no trajectory the camera is assumed static, and that is said.
  ASSERT_EQ(r.warnings.size(), 1u);
  EXPECT_NE(r.warnings[0].find("no trajectory"), std::string::npos);
}

// ----- Detection fusion (eq. 5) -----

TEST(ImageFusion, ThermalBoxLandsOnTheRightRgbPixels) {
  // A wall at 6 m; the thermal camera sits 0.3 m to the right, turned 5°. A thermal person box
  // must change exactly the RGB pixels whose 3D point projects into it (computed here in double
  // precision from the geometry), with the Gaussian weight of eq. 5.
  const PinholeCamera cam = small_camera();
  const PinholeCamera tcam(256, 204, 200.0, 200.0, 127.5, 101.5);
  const Pose T_B_T = Pose::from_rpy(0.0, 0.087, 0.0, {0.3, 0.0, 0.0});
  cv::Mat depth(cam.height(), cam.width(), CV_16UC1, cv::Scalar(6000));  // mm
  const ProbabilityImage p(cam.width(), cam.height(), kClasses, 1.f / kClasses);
  const std::vector<Detection> boxes{box(100.f, 60.f, 140.f, 150.f, kPerson, 1.f)};
  ImageFusionConfig cfg = default_config();
  cfg.temporal_smoothing = false;
  ImageFusion fusion(cfg, kClasses);
  ImageFusionInput in = make_input(0, cam, &p, &depth);
  in.thermal = ImageFusionInput::Thermal{tcam, T_B_T, 0, &boxes};
  const ImageFusionResult r = fusion.fuse(in);
  EXPECT_TRUE(r.thermal_applied);
  const Pose T_T_C = T_B_T.inverse();
  std::size_t expected = 0;
  for (int v = 0; v < cam.height(); ++v) {
    for (int u = 0; u < cam.width(); ++u) {
      Eigen::Vector2d tuv;
      ASSERT_TRUE(
          tcam.project(Eigen::Vector3d(T_T_C * cam.unproject(Eigen::Vector2d(u, v), 6.0)), &tuv));
      const float w =
          detection_weight(boxes[0], static_cast<float>(tuv.x()), static_cast<float>(tuv.y()));
      const float* c = r.probabilities.at(u, v);
      const float expect_person = (1.f - w) / kClasses + w;
      EXPECT_NEAR(c[kPerson], expect_person, 1e-4f) << u << "," << v;
      expected += w > 0.f;
      if (w > 0.5f) {
        EXPECT_EQ(r.labels[static_cast<std::size_t>(v) * cam.width() + u], kPerson);
      }
    }
  }
  ASSERT_GT(expected, 2000u);
  EXPECT_NEAR(static_cast<double>(r.counters.thermal_pixels_transferred),
              static_cast<double>(expected), 0.002 * expected);
}

TEST(ImageFusion, RgbBoxesAtLowerProbabilityResolution) {
  // Probabilities at half the camera resolution: a box given in camera pixels must act on the
  // half-resolution pixels whose centres fall inside it.
  const PinholeCamera cam = small_camera();
  const ProbabilityImage p(160, 120, kClasses, 1.f / kClasses);
  const std::vector<Detection> boxes{box(40.f, 20.f, 80.f, 100.f, kCar, 0.9f)};
  ImageFusion fusion(default_config(), kClasses);
  ImageFusionInput in = make_input(0, cam, &p, nullptr, &boxes);
  const ImageFusionResult r = fusion.fuse(in);
  ASSERT_EQ(r.width, 160);
  for (int v = 0; v < 120; ++v) {
    for (int u = 0; u < 160; ++u) {
      const float w = detection_weight(boxes[0], 2.f * u + 0.5f, 2.f * v + 0.5f);
      EXPECT_NEAR(r.probabilities.at(u, v)[kCar], (1.f - w) / kClasses + w, 1e-5f);
    }
  }
  // Columns 20..39 (centres 40.5..78.5) and rows 10..49 are inside the box.
  EXPECT_EQ(r.counters.rgb_detection_pixels, 20u * 40u);
}

TEST(ImageFusion, ForegroundClusteringPaintsOnlyTheObjectNotWhatIsBehindIt) {
  // A person (depth 6 m) in front of a wall (20 m), a few pixels without depth: with
  // foreground_clustering a loose RGB box and a thermal box give their class to the person's
  // pixels only (the box's 25 % depth quantile lies on the person), the paper's eq. 5 to every
  // pixel of the box.
  const PinholeCamera cam = small_camera();
  const PinholeCamera tcam(256, 204, 200.0, 200.0, 127.5, 101.5);
  const Pose T_B_T = Pose::from_rpy(0.0, 0.0, 0.0, {0.05, 0.0, 0.0});
  cv::Mat depth(cam.height(), cam.width(), CV_16UC1, cv::Scalar(20000));  // mm
  const cv::Rect person(130, 70, 40, 120);  // inside both boxes, most of their area
  depth(person).setTo(6000);
  depth(cv::Rect(115, 60, 5, 5)).setTo(0);  // no depth, inside the RGB box
  const ProbabilityImage p(cam.width(), cam.height(), kClasses, 1.f / kClasses);
  const std::vector<Detection> rgb{box(110.f, 55.f, 190.f, 200.f, kPerson, 0.9f)};
  // The thermal box: where the person's corners land in the thermal image, widened by 12 px.
  const Pose T_T_C = T_B_T.inverse();
  Eigen::Vector2d a, b;
  ASSERT_TRUE(tcam.project(
      Eigen::Vector3d(T_T_C * cam.unproject(Eigen::Vector2d(person.x, person.y), 6.0)), &a));
  ASSERT_TRUE(tcam.project(
      Eigen::Vector3d(
          T_T_C *
          cam.unproject(Eigen::Vector2d(person.x + person.width, person.y + person.height), 6.0)),
      &b));
  const std::vector<Detection> thermal{
      box(static_cast<float>(a.x()) - 12.f, static_cast<float>(a.y()) - 12.f,
          static_cast<float>(b.x()) + 12.f, static_cast<float>(b.y()) + 12.f, kCar, 0.9f)};
  for (const bool fg : {false, true}) {
    for (const bool use_thermal : {false, true}) {
      SCOPED_TRACE(fmt::format("foreground_clustering {} thermal {}", fg, use_thermal));
      ImageFusionConfig cfg = default_config();
      cfg.temporal_smoothing = false;
      cfg.foreground_clustering = fg;
      ImageFusion fusion(cfg, kClasses);
      ImageFusionInput in = make_input(0, cam, &p, &depth, use_thermal ? nullptr : &rgb);
      if (use_thermal) in.thermal = ImageFusionInput::Thermal{tcam, T_B_T, 0, &thermal};
      const Label label = use_thermal ? kCar : kPerson;
      const ImageFusionResult r = fusion.fuse(in);
      std::size_t person_painted = 0, wall_painted = 0, wall_in_box = 0;
      for (int v = 0; v < cam.height(); ++v) {
        for (int u = 0; u < cam.width(); ++u) {
          const float c = r.probabilities.at(u, v)[label];
          const bool painted = c > 1.f / kClasses + 1e-4f;
          if (person.contains(cv::Point(u, v))) {
            person_painted += painted;
          } else {
            wall_painted += painted;
            if (!use_thermal && rgb[0].box.contains(u, v)) ++wall_in_box;
          }
        }
      }
      const auto person_px = static_cast<std::size_t>(person.area());
      EXPECT_GE(person_painted, person_px * 99 / 100);
      if (fg) {
        EXPECT_EQ(wall_painted, 0u);
      } else {
        EXPECT_GT(wall_painted, person_px / 4);  // the paper's eq. 5 paints the wall as well
        if (!use_thermal) {
          EXPECT_EQ(wall_painted, wall_in_box);
        }
      }
      EXPECT_EQ(
          r.counters.pixels_with_depth,
          static_cast<std::size_t>(cam.width()) * static_cast<std::size_t>(cam.height()) - 25u);
    }
  }
  ImageFusionConfig bad = default_config();
  bad.foreground_quantile = 1.5f;
  EXPECT_THROW(ImageFusion(bad, kClasses), InputError);
  bad = default_config();
  bad.depth_gap_m = 0.f;
  EXPECT_THROW(ImageFusion(bad, kClasses), InputError);
}

// ----- Fast path vs naive reference -----

struct NaiveCase {
  std::size_t classes;
  ImageStateStorage storage;
  int prob_width, prob_height;
  int threads;
};

class FastVsNaive : public ::testing::TestWithParam<NaiveCase> {};

TEST_P(FastVsNaive, FusedImagesAgree) {
  const NaiveCase tc = GetParam();
  Sequence seq;
  seq.prob_width = tc.prob_width;
  seq.prob_height = tc.prob_height;
  ImageFusionConfig cfg;
  std::mt19937 arng(1);
  std::uniform_real_distribution<float> ua(0.2f, 0.9f);
  for (std::size_t k = 0; k < tc.classes; ++k) cfg.smoothing_alpha.push_back(ua(arng));
  cfg.storage = tc.storage;
  cfg.threads = tc.threads;
  ImageFusion fast(cfg, tc.classes);
  NaiveImageFusion naive(cfg, tc.classes);
  for (int i = 0; i < 4; ++i) {
    Sequence::Frame f = seq.frame(i);
    if (tc.classes != kClasses) {  // re-draw probabilities with the case's class count
      std::vector<Label> t = f.probs.argmax();
      for (Label& l : t) l = static_cast<Label>(l % tc.classes);
      f.probs = testing::noisy_probabilities(t, f.probs.width(), f.probs.height(), tc.classes, 2.f,
                                             1.f, seq.rng);
      for (auto& d : f.rgb) d.label = static_cast<Label>(d.label % tc.classes);
      for (auto& d : f.thermal) d.label = static_cast<Label>(d.label % tc.classes);
    }
    const ImageFusionInput in = seq.input(i, f);
    const ImageFusionResult a = fast.fuse(in);
    const testing::NaiveImageFusionResult b = naive.fuse(in);
    EXPECT_EQ(a.reset, b.reset);
    EXPECT_EQ(a.warp_applied, b.warp_applied);
    // Float rounding may move a warp target across a pixel boundary or the occlusion threshold
    // for a handful of pixels; everything else must agree.
    const double n = static_cast<double>(a.counters.pixels);
    EXPECT_EQ(a.counters.pixels_with_depth, b.counters.pixels_with_depth);
    EXPECT_NEAR(a.counters.pixels_with_history, b.counters.pixels_with_history, 1e-3 * n);
    EXPECT_NEAR(a.counters.rgb_detection_pixels, b.counters.rgb_detection_pixels, 1e-3 * n);
    EXPECT_NEAR(a.counters.thermal_pixels_transferred, b.counters.thermal_pixels_transferred,
                1e-3 * n);
    if (i > 0) {
      EXPECT_GT(a.counters.pixels_with_history, 0.5 * n);
    }
    EXPECT_GT(a.counters.rgb_detection_pixels, 100u);
    EXPECT_GT(a.counters.thermal_pixels_transferred, 100u);
    const float tol = tc.storage == ImageStateStorage::kFloat32  ? 1e-5f
                      : tc.storage == ImageStateStorage::kUint16 ? 1e-4f
                                                                 : 1e-2f;
    EXPECT_LT(fraction_differing(a.probabilities, b.probabilities, tol), 2e-3) << "frame " << i;
    EXPECT_LT(label_difference(a.labels, b.labels), 3e-3) << "frame " << i;
  }
}

INSTANTIATE_TEST_SUITE_P(ImageFusion, FastVsNaive,
                         ::testing::Values(NaiveCase{15, ImageStateStorage::kFloat32, 320, 240, 1},
                                           NaiveCase{15, ImageStateStorage::kUint8, 320, 240, 2},
                                           NaiveCase{15, ImageStateStorage::kUint16, 160, 120, 1},
                                           NaiveCase{5, ImageStateStorage::kFloat32, 320, 240, 1},
                                           NaiveCase{20, ImageStateStorage::kFloat32, 200, 150, 3},
                                           NaiveCase{40, ImageStateStorage::kFloat32, 160, 120,
                                                     1}));

TEST(ImageFusion, ThreadCountDoesNotChangeTheResult) {
  Sequence seq;
  ImageFusionConfig c1 = default_config(), c3 = default_config();
  c3.threads = 3;
  ImageFusion f1(c1, kClasses), f3(c3, kClasses);
  for (int i = 0; i < 3; ++i) {
    const Sequence::Frame f = seq.frame(i);
    const ImageFusionResult a = f1.fuse(seq.input(i, f)), b = f3.fuse(seq.input(i, f));
    EXPECT_EQ(a.probabilities.storage(), b.probabilities.storage());
    EXPECT_EQ(a.labels, b.labels);
  }
}

TEST(ImageFusion, CompactStorageAccuracyCost) {
  // 20 frames of a moving camera: the 8- and 16-bit temporal state against the float naive
  // reference. These bounds are the documented accuracy cost (docs/image-fusion.md).
  struct Stats {
    float max_diff = 0.f;
    double mean_diff = 0.0, label_diff = 0.0, off_frac = 0.0;
  };
  const auto run = [](ImageStateStorage storage) {
    Sequence seq;
    ImageFusionConfig cfg = default_config();
    cfg.storage = storage;
    ImageFusion fast(cfg, kClasses);
    NaiveImageFusion naive(cfg, kClasses);
    Stats s;
    const int frames = 20;
    for (int i = 0; i < frames; ++i) {
      const Sequence::Frame f = seq.frame(i);
      const ImageFusionResult a = fast.fuse(seq.input(i, f));
      const testing::NaiveImageFusionResult b = naive.fuse(seq.input(i, f));
      float m = 0.f;
      double mean = 0.0;
      s.off_frac += fraction_differing(a.probabilities, b.probabilities, 0.01f, &m, &mean) / frames;
      s.max_diff = std::max(s.max_diff, m);
      s.mean_diff += mean / frames;
      s.label_diff += label_difference(a.labels, b.labels) / frames;
    }
    return s;
  };
  const Stats s8 = run(ImageStateStorage::kUint8), s16 = run(ImageStateStorage::kUint16);
  const Stats s32 = run(ImageStateStorage::kFloat32);  // baseline: float rounding only
  std::printf(
      "compact state vs float reference over 20 frames (max |dp| includes the few pixels whose\n"
      "warp target differs by float rounding, see float32):\n"
      "  uint8  : mean |dp| %.2e  pixels off > 0.01: %.3f%%  labels differing %.4f%%  max %.3f\n"
      "  uint16 : mean |dp| %.2e  pixels off > 0.01: %.3f%%  labels differing %.4f%%  max %.3f\n"
      "  float32: mean |dp| %.2e  pixels off > 0.01: %.3f%%  labels differing %.4f%%  max %.3f\n",
      s8.mean_diff, 100 * s8.off_frac, 100 * s8.label_diff, s8.max_diff, s16.mean_diff,
      100 * s16.off_frac, 100 * s16.label_diff, s16.max_diff, s32.mean_diff, 100 * s32.off_frac,
      100 * s32.label_diff, s32.max_diff);
  EXPECT_LT(s8.mean_diff, 1e-3);
  EXPECT_LT(s8.off_frac, 5e-4);
  EXPECT_LT(s8.label_diff, 3e-3);
  EXPECT_LT(s16.mean_diff, 1e-5);
  EXPECT_LT(s16.off_frac, 5e-4);
  EXPECT_LT(s16.label_diff, 3e-4);
  EXPECT_LT(s32.mean_diff, 5e-6);
  EXPECT_LT(s32.label_diff, 2e-4);
}

// ----- Missing inputs, resets, errors -----

TEST(ImageFusion, NoDepthMeansNoWarpNoThermalAndOneWarning) {
  Sequence seq;
  ImageFusion fusion(default_config(), kClasses);
  for (int i = 0; i < 3; ++i) {
    const Sequence::Frame f = seq.frame(i);
    ImageFusionInput in = seq.input(i, f);
    in.depth = nullptr;
    const ImageFusionResult r = fusion.fuse(in);
    EXPECT_FALSE(r.warp_applied);
    EXPECT_FALSE(r.thermal_applied);
    EXPECT_EQ(r.counters.thermal_pixels_transferred, 0u);
    EXPECT_GT(r.counters.rgb_detection_pixels, 0u);
    if (i == 0) {
      ASSERT_EQ(r.warnings.size(), 1u);
      EXPECT_EQ(r.warnings[0], "no depth: warp and thermal transfer off");
    } else {
      EXPECT_TRUE(r.warnings.empty());
      EXPECT_EQ(r.counters.pixels_with_history, r.counters.pixels);  // identity history
      EXPECT_EQ(r.counters.pixels_warped, 0u);
    }
  }
}

TEST(ImageFusion, TemporalStateResetsOnTimeJumpsReorderingAndSizeChange) {
  Sequence seq;
  ImageFusion fusion(default_config(), kClasses);
  const Sequence::Frame f = seq.frame(1);
  const auto at = [&](Stamp t, const Trajectory* traj = nullptr) {
    ImageFusionInput in = seq.input(1, f, false);
    in.stamp = t;
    in.trajectory = traj;
    return fusion.fuse(in);
  };
  EXPECT_EQ(at(kFrame).reset, TemporalReset::kFirstFrame);
  ImageFusionResult r = at(2 * kFrame);
  EXPECT_FALSE(r.temporal_reset());
  EXPECT_GT(r.counters.pixels_with_history, r.counters.pixels / 2);
  r = at(2 * kFrame);  // same stamp again
  EXPECT_EQ(r.reset, TemporalReset::kNonMonotonic);
  EXPECT_EQ(r.counters.pixels_with_history, 0u);
  r = at(kFrame + 2 * kFrame + 600'000'000);  // > 0.5 s gap
  EXPECT_EQ(r.reset, TemporalReset::kTimeJump);
  EXPECT_EQ(at(3 * kFrame + 700'000'000).reset, TemporalReset::kNone);
  Trajectory short_traj;
  short_traj.push_back(0, Pose());
  short_traj.push_back(5 * kFrame, Pose());
  r = at(3 * kFrame + 800'000'000, &short_traj);  // beyond the trajectory's end
  EXPECT_EQ(r.reset, TemporalReset::kNoPose);
  const ProbabilityImage small(160, 120, kClasses, 1.f / kClasses);
  ImageFusionInput in = seq.input(1, f, false);
  in.stamp = 5 * kFrame + 800'000'000;
  in.rgb_probabilities = &small;
  in.trajectory = nullptr;
  EXPECT_EQ(fusion.fuse(in).reset, TemporalReset::kResolutionChange);
  fusion.reset();
  in.stamp += kFrame;
  EXPECT_EQ(fusion.fuse(in).reset, TemporalReset::kFirstFrame);
}

TEST(ImageFusion, LabelsOnlyOutputAndDecodedState) {
  Sequence seq;
  ImageFusionConfig with = default_config(), without = default_config();
  without.output_probabilities = false;
  ImageFusion a(with, kClasses), b(without, kClasses);
  for (int i = 0; i < 3; ++i) {
    const Sequence::Frame f = seq.frame(i);
    const ImageFusionResult ra = a.fuse(seq.input(i, f)), rb = b.fuse(seq.input(i, f));
    EXPECT_TRUE(rb.probabilities.empty());
    EXPECT_EQ(ra.labels, rb.labels);
    const ProbabilityImage decoded = b.fused_probabilities();
    float max_diff = 0.f;
    // Quantisation (±0.5/255 per class) plus renormalisation of the decoded row.
    EXPECT_LT(fraction_differing(decoded, ra.probabilities, 8.f / 255.f, &max_diff), 1e-3)
        << max_diff;
  }
}

TEST(ImageFusion, BadInputIsReportedClearly) {
  const PinholeCamera cam = small_camera();
  const ProbabilityImage p(cam.width(), cam.height(), kClasses, 1.f / kClasses);
  ImageFusion fusion(default_config(), kClasses);
  const auto message = [&](const ImageFusionInput& in) -> std::string {
    try {
      (void)fusion.fuse(in);
    } catch (const InputError& e) {
      return e.what();
    }
    return "no error";
  };
  ImageFusionInput in = make_input(0, cam, nullptr);
  EXPECT_NE(message(in).find("rgb_probabilities is required"), std::string::npos);
  const ProbabilityImage wrong(cam.width(), cam.height(), 19, 1.f / 19);
  in.rgb_probabilities = &wrong;
  EXPECT_NE(message(in).find("19 classes"), std::string::npos);
  in.rgb_probabilities = &p;
  in.rgb_camera = PinholeCamera();
  EXPECT_NE(message(in).find("rgb_camera is not calibrated"), std::string::npos);
  in.rgb_camera = cam;
  const cv::Mat bad_type(cam.height(), cam.width(), CV_8UC1, cv::Scalar(1));
  in.depth = &bad_type;
  EXPECT_NE(message(in).find("CV_32FC1"), std::string::npos);
  const cv::Mat bad_size(100, 100, CV_32FC1, cv::Scalar(1));
  in.depth = &bad_size;
  EXPECT_NE(message(in).find("depth is 100x100"), std::string::npos);
  in.depth = nullptr;
  const std::vector<Detection> bad_label{box(0, 0, 10, 10, 20, 0.5f)};
  in.rgb_detections = &bad_label;
  EXPECT_NE(message(in).find("rgb_detections[0] has label 20"), std::string::npos);
  const std::vector<Detection> bad_score{box(0, 0, 10, 10, 1, 1.5f)};
  in.rgb_detections = &bad_score;
  EXPECT_NE(message(in).find("score 1.5"), std::string::npos);
  in.rgb_detections = nullptr;
  in.thermal = ImageFusionInput::Thermal{};
  EXPECT_NE(message(in).find("thermal camera is not calibrated"), std::string::npos);

  ImageFusionConfig cfg;
  cfg.smoothing_alpha = {0.5f, 0.5f};
  EXPECT_THROW((ImageFusion{cfg, kClasses}), InputError);
  cfg.smoothing_alpha.assign(kClasses, 1.5f);
  EXPECT_THROW((ImageFusion{cfg, kClasses}), InputError);
  cfg.smoothing_alpha.clear();
  cfg.threads = 0;
  EXPECT_THROW((ImageFusion{cfg, kClasses}), InputError);
}

}  // namespace
}  // namespace semfuse::fusion
