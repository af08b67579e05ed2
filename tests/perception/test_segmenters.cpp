// LidarSegmenter and ImageSegmenter end to end on tiny hand-built ONNX networks whose answer is
// known (tests/perception/data), built from manifests as the CLI builds them.

#include <gtest/gtest.h>

#include <limits>
#include <opencv2/imgproc.hpp>

#include "semfuse/config/model_manifest.hpp"
#include "semfuse/core/error.hpp"
#include "semfuse/io/taxonomy_yaml.hpp"
#include "semfuse/perception/image_segmenter.hpp"
#include "semfuse/perception/lidar_segmenter.hpp"
#include "semfuse/perception/planar_softmax.hpp"
#include "test_support.hpp"

namespace semfuse::perception {
namespace {

const char* kRangeManifest = R"(
name: range-z-sign
task: lidar_segmentation
format: onnx
files: {model: range_z_sign.onnx}
input: {height: 8, width: 64}   # default mean / std: SemanticKITTI's
projection: {row_mode: uniform_elevation, fov_up_deg: 3, fov_down_deg: -25, min_range_m: 1.0}
segmenter: {outputs: logits, back_projection: knn, knn_k: 3, knn_window: 3, knn_cutoff_m: 1.0}
classes:
  mapping:
    native_classes: [high, low, nothing]
    mapping: {high: building, low: road, nothing: unlabeled}
)";

TEST(LidarSegmenter, GivesEveryPointTaxonomyProbabilitiesFromTheNetwork) {
  const Taxonomy tax = io::default_taxonomy();
  const auto path = testing::write_temp("range.yaml", kRangeManifest);
  const config::ModelManifest m = config::load_model_manifest(path, testing::fixture_dir(), tax);
  ASSERT_EQ(m.task, config::ModelTask::kLidarSegmentation);
  LidarSegmenter seg(m.lidar_segmenter);
  // A ring of points 10 m away: high ones (z = +0.3 m → z_norm > 0) and low ones (z = −1.7 m).
  PointCloud cloud;
  for (int i = 0; i < 400; ++i) {
    const double a = 2 * 3.14159265 * i / 400;
    const float z = i % 2 ? 0.3f : -1.7f;
    cloud.push_back(static_cast<float>(10 * std::cos(a)), static_cast<float>(10 * std::sin(a)), z,
                    0.2f);
  }
  cloud.push_back(0.2f, 0.f, 0.f);  // closer than min_range: no pixel
  const ClassProbabilities p = seg.segment(cloud);
  ASSERT_EQ(p.rows(), cloud.size());
  ASSERT_EQ(p.classes(), tax.size());
  EXPECT_TRUE(check_probabilities(p.data(), p.rows(), p.classes()).ok());
  const auto labels = p.argmax();
  int right = 0;
  for (int i = 0; i < 400; ++i) {
    right += labels[static_cast<std::size_t>(i)] == tax.index_of(i % 2 ? "building" : "road");
  }
  // 400 points on 64 columns: several share a pixel and several lose it; the kNN vote in range
  // still gives each the class of its own height (high and low points are ≥ 0.1 m apart in range).
  EXPECT_GE(right, 390);
  EXPECT_NEAR(p(400, 0), 1.f / static_cast<float>(tax.size()), 1e-6f);  // uniform: unknown
}

TEST(LidarSegmenter, MappingThePixelsFirstEqualsMappingThePointsAfterTheBackProjection) {
  const Taxonomy tax = io::default_taxonomy();
  const auto path = testing::write_temp("range.yaml", kRangeManifest);
  const config::ModelManifest m = config::load_model_manifest(path, testing::fixture_dir(), tax);
  const LidarSegmenterConfig& cfg = m.lidar_segmenter;
  PointCloud cloud;
  for (int i = 0; i < 900; ++i) {
    const double a = 2 * 3.14159265 * i / 300;
    cloud.push_back(static_cast<float>((8 + i % 3) * std::cos(a)),
                    static_cast<float>((8 + i % 3) * std::sin(a)), -1.5f + 0.4f * (i % 5), 0.2f);
  }
  const RangeImage image = RangeProjection(cfg.projection).project(cloud);
  const std::size_t C = cfg.mapping.native_size(), T = cfg.mapping.taxonomy_size();
  cv::Mat scores(static_cast<int>(C), static_cast<int>(image.pixels()), CV_32F);
  cv::randn(scores, 0.0, 3.0);
  for (const bool with_nan : {false, true}) {
    if (with_nan) {  // a filled pixel with a NaN score: uniform there, valid rows everywhere
      for (std::size_t p = 0; p < image.pixels(); ++p) {
        if (image.point_index[p] >= 0) {
          scores.at<float>(1, static_cast<int>(p)) = std::numeric_limits<float>::quiet_NaN();
          break;
        }
      }
    }
    std::vector<float> native_px, tax_px;
    filled_pixel_probabilities(image, scores.ptr<float>(), C, false, &native_px);
    filled_pixel_probabilities(image, scores.ptr<float>(), C, false, &tax_px, &cfg.mapping);
    ClassProbabilities native, first;
    back_project(image, native_px, C, cfg, &native);
    back_project(image, tax_px, T, cfg, &first);
    ASSERT_EQ(first.rows(), cloud.size());
    ASSERT_EQ(first.classes(), T);
    EXPECT_TRUE(check_probabilities(first.data(), first.rows(), T).ok());
    if (with_nan) continue;
    const ClassProbabilities after = cfg.mapping.apply(native);
    for (std::size_t i = 0; i < cloud.size(); ++i) {
      for (std::size_t c = 0; c < T; ++c) ASSERT_NEAR(first(i, c), after(i, c), 1e-6f) << i;
    }
  }
}

TEST(LidarSegmenter, RejectsAModelWhoseClassCountDiffersFromTheManifest) {
  const Taxonomy tax = io::default_taxonomy();
  std::string text = kRangeManifest;
  text.replace(text.find("[high, low, nothing]"), 20, "[high, low, nothing, extra]");
  text.replace(text.find("nothing: unlabeled"), 18, "nothing: unlabeled, extra: road");
  const auto path = testing::write_temp("range4.yaml", text);
  const config::ModelManifest m = config::load_model_manifest(path, testing::fixture_dir(), tax);
  try {
    LidarSegmenter seg(m.lidar_segmenter);
    FAIL() << "expected an InputError";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("1x4x8x64"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("1x3x8x64"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find(path.string()), std::string::npos) << e.what();
  }
}

const char* kImageManifest = R"(
name: image-red-blue
task: image_segmentation
format: onnx
files: {model: image_red_blue.onnx}
input: {width: 64, height: 32, channel_order: rgb, scale: 0.00392156862745098, resize: stretch}
segmenter: {outputs: logits}
classes:
  mapping:
    native_classes: [red, blue]
    mapping: {red: car, blue: sky}
)";

cv::Mat red_blue_image(int w, int h) {
  cv::Mat img(h, w, CV_8UC3, cv::Scalar(255, 0, 0));           // blue (BGR)
  img(cv::Rect(0, 0, w / 2, h)).setTo(cv::Scalar(0, 0, 255));  // left half red
  return img;
}

TEST(ImageSegmenter, OutputsTaxonomyProbabilitiesAtCameraResolution) {
  const Taxonomy tax = io::default_taxonomy();
  const auto path = testing::write_temp("image.yaml", kImageManifest);
  config::ModelManifest m = config::load_model_manifest(path, testing::fixture_dir(), tax);
  ImageSegmenter seg(m.image_segmenter);
  const cv::Mat img = red_blue_image(200, 100);
  const ProbabilityImage p = seg.segment(img);
  ASSERT_EQ(p.width(), 200);
  ASSERT_EQ(p.height(), 100);
  ASSERT_EQ(p.classes(), tax.size());
  EXPECT_TRUE(check_probabilities(p.data(), p.pixels(), p.classes()).ok());
  EXPECT_EQ(argmax(p.at(10, 50), p.classes()), tax.index_of("car"));
  EXPECT_EQ(argmax(p.at(190, 50), p.classes()), tax.index_of("sky"));
  EXPECT_GT(p.at(10, 50)[tax.index_of("car")], 0.99f);  // softmax of ±10·(R−B) logits

  // A declared lower resolution keeps the aspect ratio; letterboxed inputs map back correctly.
  m.image_segmenter.output_width_px = 100;
  m.image_segmenter.input.resize = ResizeMode::kLetterbox;
  ImageSegmenter low(m.image_segmenter);
  const ProbabilityImage q = low.segment(red_blue_image(300, 60));
  ASSERT_EQ(q.width(), 100);
  ASSERT_EQ(q.height(), 20);
  EXPECT_EQ(argmax(q.at(5, 10), q.classes()), tax.index_of("car"));
  EXPECT_EQ(argmax(q.at(95, 10), q.classes()), tax.index_of("sky"));
  // The gray letterbox padding must not leak in: the column of the colour edge is at 50 ± 2.
  int edge = -1;
  for (int u = 1; u < 100; ++u) {
    if (argmax(q.at(u, 10), q.classes()) != argmax(q.at(u - 1, 10), q.classes())) edge = u;
  }
  EXPECT_NEAR(edge, 50, 2);
}

TEST(ImageSegmenter, ColourStatisticsMatchingReachesTheTarget) {
  cv::Mat img(50, 80, CV_8UC3);
  cv::randu(img, 20, 120);
  ColorStatistics target;
  target.mean_rgb = {73.f, 83.f, 72.f};
  target.std_rgb = {45.f, 46.f, 45.f};
  const ColorStatistics got = color_statistics(match_color_statistics(img, target));
  for (int c = 0; c < 3; ++c) {
    EXPECT_NEAR(got.mean_rgb[c], target.mean_rgb[c], 1.0);
    EXPECT_NEAR(got.std_rgb[c], target.std_rgb[c], 1.0);
  }
}

TEST(ImageSegmenter, BlockedPlanarSoftmaxEqualsThePerPixelSoftmaxAndMapping) {
  // 5 native classes onto 4 taxonomy classes: two merge, one is dropped; 700 pixels span
  // several blocks and a partial one; a NaN and an infinite logit give uniform rows.
  const LabelMapping mapping({"a", "b", "c", "d", "e"}, {0, 2, 2, std::nullopt, 3}, 4);
  const std::size_t C = 5, T = 4, n = 700;
  cv::Mat planes(static_cast<int>(C), static_cast<int>(n), CV_32F);
  cv::randn(planes, 0.0, 4.0);
  planes.at<float>(1, 3) = std::numeric_limits<float>::quiet_NaN();
  planes.at<float>(4, 511) = std::numeric_limits<float>::infinity();
  for (const bool logits : {true, false}) {
    cv::Mat in = planes.clone();
    if (!logits) in = cv::abs(in);  // probabilities need not sum to 1
    std::vector<float> got(n * T, -1.f);
    cv::Mat scratch;
    planar_softmax_to_taxonomy(in.ptr<float>(), n, mapping, logits, &scratch, got.data());
    for (std::size_t p = 0; p < n; ++p) {
      std::vector<float> native(C), want(T);
      for (std::size_t c = 0; c < C; ++c) native[c] = in.at<float>(static_cast<int>(c), p);
      if (logits) softmax(native.data(), C);
      mapping.apply(native.data(), want.data());
      for (std::size_t t = 0; t < T; ++t) {
        ASSERT_NEAR(got[p * T + t], want[t], 1e-5f) << "pixel " << p << " class " << t;
      }
    }
    EXPECT_FLOAT_EQ(got[3 * T], 0.25f);    // NaN logit
    EXPECT_FLOAT_EQ(got[511 * T], 0.25f);  // infinite logit
  }
}

}  // namespace
}  // namespace semfuse::perception
