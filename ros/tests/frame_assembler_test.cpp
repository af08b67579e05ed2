// Camera frames put together from their topics by stamp; a missing part degrades, not blocks.

#include <gtest/gtest.h>

#include "frame_assembler.hpp"

namespace semfuse::ros1 {
namespace {

constexpr Stamp kT0 = 1'600'000'000'000'000'000;

cv::Mat mat(int type) { return cv::Mat(4, 6, type, cv::Scalar(1)); }

TEST(FrameAssembler, AFrameGoesOutWhenEveryPartHasCome) {
  FrameAssembler a("rgb0", /*depth=*/true, /*labels=*/true);
  EXPECT_TRUE(a.add(FramePart::kDepth, kT0, mat(CV_16UC1)).empty());
  EXPECT_TRUE(a.add(FramePart::kImage, kT0, mat(CV_8UC3)).empty());
  const auto out = a.add(FramePart::kLabels, kT0, mat(CV_8UC1));
  ASSERT_EQ(out.size(), 1u);
  EXPECT_TRUE(out[0].missing.empty());
  EXPECT_EQ(out[0].frame->camera, "rgb0");
  EXPECT_EQ(out[0].frame->stamp, kT0);
  EXPECT_EQ(out[0].frame->image.type(), CV_8UC3);
  EXPECT_EQ(out[0].frame->depth_mm.type(), CV_16UC1);
  EXPECT_EQ(out[0].frame->gt_labels.type(), CV_8UC1);
}

TEST(FrameAssembler, WithoutDepthTheFrameGoesOnAfterTheTimeoutSayingWhatIsMissing) {
  FrameAssembler a("rgb0", /*depth=*/true, /*labels=*/false, 0.3);
  EXPECT_TRUE(a.add(FramePart::kImage, kT0, mat(CV_8UC3)).empty());
  EXPECT_TRUE(a.add(FramePart::kImage, kT0 + from_seconds(0.2), mat(CV_8UC3)).empty());
  const auto out = a.add(FramePart::kImage, kT0 + from_seconds(0.4), mat(CV_8UC3));
  ASSERT_EQ(out.size(), 1u);
  EXPECT_EQ(out[0].frame->stamp, kT0);
  EXPECT_EQ(out[0].missing, std::vector<FramePart>{FramePart::kDepth});
  EXPECT_TRUE(out[0].frame->depth_mm.empty());
}

TEST(FrameAssembler, APartWhoseTopicMovedPastTheFrameIsMissingAndPartsWithoutImageAreDropped) {
  FrameAssembler a("thermal", /*depth=*/false, /*labels=*/true, 1.0);
  EXPECT_TRUE(a.add(FramePart::kLabels, kT0, mat(CV_8UC1)).empty());  // its image never comes
  EXPECT_TRUE(a.add(FramePart::kImage, kT0 + from_seconds(0.1), mat(CV_8UC1)).empty());
  // The labels topic is at 0.2 s: the 0.1 s frame will get none and goes on without.
  auto out = a.add(FramePart::kLabels, kT0 + from_seconds(0.2), mat(CV_8UC1));
  ASSERT_EQ(out.size(), 1u);
  EXPECT_EQ(out[0].frame->stamp, kT0 + from_seconds(0.1));
  EXPECT_EQ(out[0].frame->index, 0u);
  EXPECT_EQ(out[0].missing, std::vector<FramePart>{FramePart::kLabels});
  out = a.add(FramePart::kImage, kT0 + from_seconds(0.2), mat(CV_8UC1));
  ASSERT_EQ(out.size(), 1u);
  EXPECT_TRUE(out[0].missing.empty());
}

TEST(FrameAssembler, ALaggingPartTopicIsWaitedForUpToTheTimeout) {
  FrameAssembler a("rgb0", /*depth=*/false, /*labels=*/true, 1.0);
  EXPECT_TRUE(a.add(FramePart::kImage, kT0, mat(CV_8UC3)).empty());
  EXPECT_TRUE(a.add(FramePart::kImage, kT0 + from_seconds(0.5), mat(CV_8UC3)).empty());
  EXPECT_TRUE(a.add(FramePart::kImage, kT0 + from_seconds(0.9), mat(CV_8UC3)).empty());
  const auto out = a.add(FramePart::kLabels, kT0, mat(CV_8UC1));  // 0.9 s late, still in time
  ASSERT_EQ(out.size(), 1u);
  EXPECT_TRUE(out[0].missing.empty());
}

}  // namespace
}  // namespace semfuse::ros1
