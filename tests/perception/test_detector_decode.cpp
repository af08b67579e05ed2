// Each detection head's decoder on hand-made output tensors with a known box: the decode must put
// it at the right image pixels, with the right class and score.

#include <gtest/gtest.h>

#include <cmath>

#include "semfuse/perception/detector.hpp"

namespace semfuse::perception {
namespace {

DetectorConfig two_class(DetectorHead head) {
  DetectorConfig c;
  c.head = head;
  c.native_names = {"person", "car"};
  c.mapping = LabelMapping({"person", "car"}, {Label{0}, Label{1}}, 2);
  c.score_threshold = 0.3f;
  return c;
}

ImageInputSpec input(int w, int h) {
  ImageInputSpec s;
  s.width = w;
  s.height = h;
  return s;
}

/// Image twice the network input in x, 1.5× in y.
BlobGeometry geometry(int w, int h) {
  BlobGeometry g;
  g.scale_x = 2.0;
  g.scale_y = 1.5;
  g.image_width = 2 * w;
  g.image_height = static_cast<int>(1.5 * h);
  return g;
}

cv::Mat rows(int n, int cols) { return cv::Mat(n, cols, CV_32F, cv::Scalar(0)); }

void expect_box(const Box2f& b, float x0, float y0, float x1, float y1, float tol = 0.5f) {
  EXPECT_NEAR(b.x0, x0, tol);
  EXPECT_NEAR(b.y0, y0, tol);
  EXPECT_NEAR(b.x1, x1, tol);
  EXPECT_NEAR(b.y1, y1, tol);
}

TEST(DecodeDetections, YoloDarknetRowsAreNormalisedCentreSize) {
  const DetectorConfig c = two_class(DetectorHead::kYoloDarknet);
  cv::Mat out = rows(3, 7);
  // row 1: a car centred at (0.5, 0.25) of a 320×160 input, 0.1 × 0.2 of it, score 0.8
  float* r = out.ptr<float>(1);
  r[0] = 0.5f, r[1] = 0.25f, r[2] = 0.1f, r[3] = 0.2f, r[4] = 0.9f, r[5] = 0.1f, r[6] = 0.8f;
  const auto raw = decode_detections({out}, c, input(320, 160), geometry(320, 160));
  ASSERT_EQ(raw.size(), 1u);
  EXPECT_EQ(raw[0].native_class, 1);
  EXPECT_FLOAT_EQ(raw[0].score, 0.8f);
  // input px: cx 160, cy 40, w 32, h 32 → [144, 24, 176, 56]; image: ×2 in x, ×1.5 in y
  expect_box(raw[0].box, 288, 36, 352, 84);
}

TEST(DecodeDetections, YoloFastestV2UsesCellsAnchorsAndObjectness) {
  DetectorConfig c = two_class(DetectorHead::kYoloFastestV2);
  c.anchor_levels = {{16, {{10.f, 20.f}, {30.f, 40.f}, {50.f, 60.f}}},
                     {32, {{70.f, 80.f}, {90.f, 100.f}, {110.f, 120.f}}}};
  // 64×32 input: stride 16 → 4×2 = 8 cells, stride 32 → 2×1 = 2 cells; 3·5 + 2 = 17 columns
  cv::Mat out = rows(10, 17);
  float* r = out.ptr<float>(5);              // stride 16, cell gy = 1, gx = 1
  const int a = 1;                           // second anchor (30 × 40 px)
  r[4 * a + 0] = 0.5f, r[4 * a + 1] = 0.5f;  // centre offset: (2·0.5 − 0.5 + 1)·16 = 24
  r[4 * a + 2] = 0.5f, r[4 * a + 3] = 0.5f;  // size: (2·0.5)² · anchor = anchor
  r[12 + a] = 0.9f;                          // objectness
  r[15] = 0.2f, r[16] = 0.9f;                // person, car
  const auto raw = decode_detections({out}, c, input(64, 32), geometry(64, 32));
  ASSERT_EQ(raw.size(), 1u);
  EXPECT_EQ(raw[0].native_class, 1);
  EXPECT_NEAR(raw[0].score, 0.81f, 1e-5f);
  // input px: centre (24, 24), 30 × 40 → [9, 4, 39, 44]; image: [18, 6, 78, 66], y clipped to 48
  expect_box(raw[0].box, 18, 6, 78, 48);
}

TEST(DecodeDetections, NanoDetPairsMapsByCountAndTakesTheGflExpectation) {
  DetectorConfig c = two_class(DetectorHead::kNanoDet);
  c.strides = {8, 16};
  c.reg_max = 3;  // 4 bins per side
  // 32×32 input: stride 8 → 16 cells, stride 16 → 4 cells. Outputs in a scrambled order.
  cv::Mat s8 = rows(16, 2), b8 = rows(16, 16), s16 = rows(4, 2), b16 = rows(4, 16);
  // stride 16, cell 3 (row 1, col 1): centre (16 + 7.5, 16 + 7.5) = (23.5, 23.5)
  s16.at<float>(3, 0) = 0.7f;
  // distances: one-hot-ish logits on bin 1 (l, t) and bin 2 (r, b) → 1·16 and 2·16 px
  float* b = b16.ptr<float>(3);
  for (int side = 0; side < 4; ++side) b[side * 4 + (side < 2 ? 1 : 2)] = 30.f;
  const auto raw = decode_detections({b16, s8, s16, b8}, c, input(32, 32), geometry(32, 32));
  ASSERT_EQ(raw.size(), 1u);
  EXPECT_EQ(raw[0].native_class, 0);
  // input px: [23.5 − 16, 23.5 − 16, 23.5 + 32, 23.5 + 32] = [7.5, 7.5, 55.5, 55.5], clipped to
  // the image (64 × 48) after scaling
  expect_box(raw[0].box, 15, 11.25f, 64, 48);
}

TEST(DecodeDetections, SsdDetectionOutputRows) {
  DetectorConfig c = two_class(DetectorHead::kSsd);
  c.background_class = 0;  // class ids in the rows are 1-based
  const int sizes[4] = {1, 1, 2, 7};
  cv::Mat out(4, sizes, CV_32F, cv::Scalar(0));
  float* r = out.ptr<float>();
  const float row0[7] = {0, 2, 0.95f, 0.1f, 0.2f, 0.3f, 0.4f};  // car
  const float row1[7] = {0, 1, 0.10f, 0.1f, 0.2f, 0.3f, 0.4f};  // weak person
  std::copy(row0, row0 + 7, r);
  std::copy(row1, row1 + 7, r + 7);
  const auto raw = decode_detections({out}, c, input(100, 100), geometry(100, 100));
  ASSERT_EQ(raw.size(), 1u);
  EXPECT_EQ(raw[0].native_class, 1);
  expect_box(raw[0].box, 20, 30, 60, 60);
}

TEST(DecodeDetections, BoxesScoresSkipsBackgroundAndUnmappedClasses) {
  DetectorConfig c;
  c.head = DetectorHead::kBoxesScores;
  c.native_names = {"background", "person", "kite"};
  c.mapping =
      LabelMapping({"background", "person", "kite"}, {std::nullopt, Label{0}, std::nullopt}, 2);
  c.background_class = 0;
  cv::Mat boxes = rows(2, 4), scores = rows(2, 3);
  boxes.at<float>(0, 0) = 0.5f, boxes.at<float>(0, 1) = 0.5f;
  boxes.at<float>(0, 2) = 1.0f, boxes.at<float>(0, 3) = 1.0f;
  scores.at<float>(0, 0) = 0.9f, scores.at<float>(0, 1) = 0.6f, scores.at<float>(0, 2) = 0.8f;
  const auto raw = decode_detections({scores, boxes}, c, input(50, 40), geometry(50, 40));
  ASSERT_EQ(raw.size(), 1u);
  EXPECT_EQ(raw[0].native_class, 1);
  expect_box(raw[0].box, 50, 30, 100, 60);
}

}  // namespace
}  // namespace semfuse::perception
