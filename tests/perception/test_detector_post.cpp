// Detector post-processing without a network: class-aware NMS in taxonomy space and tiling.

#include <gtest/gtest.h>

#include "semfuse/perception/detector.hpp"

namespace semfuse::perception {
namespace {

DetectorConfig three_class_config() {
  DetectorConfig c;
  c.native_names = {"person", "car", "bus"};
  // taxonomy of 3: 0 person, 1 car, 2 truck; bus → truck
  c.mapping = LabelMapping({"person", "car", "bus"}, {Label{0}, Label{1}, Label{2}}, 3);
  c.score_threshold = 0.3f;
  c.nms_iou_threshold = 0.45f;
  return c;
}

TEST(NmsByLabel, SuppressesOverlapsOfTheSameLabelOnly) {
  const DetectorConfig c = three_class_config();
  std::vector<RawDetection> raw = {
      {{10, 10, 50, 90}, 0, 0.9f},    // person
      {{12, 12, 52, 92}, 0, 0.6f},    // same person, lower score → suppressed
      {{11, 11, 51, 91}, 1, 0.5f},    // a car on the same box: another label, kept
      {{200, 10, 240, 90}, 0, 0.4f},  // another person far away: kept
      {{300, 10, 340, 90}, 0, 0.2f},  // below the threshold: dropped
  };
  const std::vector<Detection> out = nms_by_label(raw, c);
  ASSERT_EQ(out.size(), 3u);
  EXPECT_FLOAT_EQ(out[0].score, 0.9f);  // best first
  EXPECT_EQ(out[0].label, 0);
  EXPECT_EQ(out[0].native_name, "person");
  EXPECT_EQ(out[1].label, 1);
  EXPECT_FLOAT_EQ(out[2].score, 0.4f);
}

TEST(NmsByLabel, NativeClassesMappedToOneLabelSuppressEachOther) {
  DetectorConfig c = three_class_config();
  c.mapping = LabelMapping({"person", "car", "bus"}, {Label{0}, Label{1}, Label{1}}, 3);
  std::vector<RawDetection> raw = {{{0, 0, 100, 50}, 1, 0.8f}, {{2, 1, 101, 52}, 2, 0.7f}};
  const auto out = nms_by_label(raw, c);
  ASSERT_EQ(out.size(), 1u);  // car and bus are both "car" here: one box
  EXPECT_EQ(out[0].native_name, "car");
}

TEST(NmsByLabel, DropsUnmappedClassesAndCapsTheCount) {
  DetectorConfig c = three_class_config();
  c.mapping = LabelMapping({"person", "car", "bus"}, {Label{0}, std::nullopt, Label{2}}, 3);
  c.max_detections = 2;
  std::vector<RawDetection> raw;
  for (int i = 0; i < 5; ++i) {
    raw.push_back({{100.f * i, 0, 100.f * i + 50, 50}, 0, 0.5f + 0.01f * i});
  }
  raw.push_back({{0, 200, 50, 250}, 1, 0.99f});  // unmapped "car"
  const auto out = nms_by_label(raw, c);
  ASSERT_EQ(out.size(), 2u);
  EXPECT_FLOAT_EQ(out[0].score, 0.54f);
  for (const auto& d : out) EXPECT_EQ(d.native_name, "person");
}

TEST(DetectionTiles, WideImagesGetOverlappingTilesOfTheInputAspect) {
  DetectorConfig c;
  const auto tiles = detection_tiles(1242, 375, 1.0, c);  // KITTI frame, square network
  ASSERT_GE(tiles.size(), 3u);
  ASSERT_LE(tiles.size(), static_cast<std::size_t>(c.max_tiles));
  EXPECT_EQ(tiles.front().x, 0);
  EXPECT_EQ(tiles.back().x + tiles.back().width, 1242);
  for (std::size_t i = 0; i < tiles.size(); ++i) {
    EXPECT_EQ(tiles[i].height, 375);
    EXPECT_NEAR(static_cast<double>(tiles[i].width) / tiles[i].height, 1.0, 0.35);
    if (i > 0) {
      EXPECT_LT(tiles[i].x, tiles[i - 1].x + tiles[i - 1].width);  // overlap, no gap
    }
  }
}

TEST(DetectionTiles, ImagesCloseToTheInputAspectAreNotTiled) {
  DetectorConfig c;
  const auto tiles = detection_tiles(640, 512, 1.0, c);
  ASSERT_EQ(tiles.size(), 1u);
  EXPECT_EQ(tiles[0], cv::Rect(0, 0, 640, 512));
  c.tile_wide_images = false;
  EXPECT_EQ(detection_tiles(1242, 375, 1.0, c).size(), 1u);
}

TEST(DetectionTiles, TallImagesAreTiledVertically) {
  DetectorConfig c;
  const auto tiles = detection_tiles(300, 1000, 1.0, c);
  ASSERT_GE(tiles.size(), 3u);
  EXPECT_EQ(tiles.back().y + tiles.back().height, 1000);
  for (const auto& t : tiles) EXPECT_EQ(t.width, 300);
}

}  // namespace
}  // namespace semfuse::perception
