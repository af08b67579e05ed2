// resize_bilinear against cv::resize (INTER_LINEAR) on interleaved float images: up, down,
// one-pixel and regions, channel counts below and above the 8-value blocks.

#include <gtest/gtest.h>

#include <opencv2/imgproc.hpp>
#include <vector>

#include "semfuse/core/error.hpp"
#include "semfuse/perception/bilinear_resize.hpp"

namespace semfuse::perception {
namespace {

cv::Mat random_image(int w, int h, int channels, unsigned seed) {
  cv::Mat m(h, w, CV_32FC(channels));
  cv::RNG rng(seed);
  rng.fill(m, cv::RNG::UNIFORM, 0.0, 1.0);
  return m;
}

/// Largest |a − b| over every value.
double max_difference(const cv::Mat& a, const cv::Mat& b) {
  return cv::norm(a.reshape(1), b.reshape(1), cv::NORM_INF);
}

TEST(BilinearResize, AgreesWithOpenCvForAnyChannelCountAndSize) {
  struct Case {
    int sw, sh, dw, dh, channels;
  };
  const Case cases[] = {
      {224, 128, 424, 240, 15},  // the RGB segmenter's output at its default output width
      {224, 128, 424, 240, 3},   // under one block of 8
      {64, 32, 64, 32, 13},      // same size: a copy
      {50, 30, 17, 11, 8},       // down
      {7, 5, 40, 23, 21},        // strongly up, three blocks (the last overlapping)
      {1, 1, 5, 4, 9},           // one source pixel
      {9, 6, 1, 1, 10},          // one output pixel
      {3, 40, 11, 7, 16},        // up in x, down in y
  };
  unsigned seed = 1;
  for (const Case& c : cases) {
    const cv::Mat src = random_image(c.sw, c.sh, c.channels, seed++);
    cv::Mat expected, got(c.dh, c.dw, src.type());
    cv::resize(src, expected, got.size(), 0, 0, cv::INTER_LINEAR);
    BilinearResizeScratch rows;
    resize_bilinear(src, got, &rows);
    EXPECT_LT(max_difference(got, expected), 1e-6) << c.sw << "x" << c.sh << " -> " << c.dw << "x"
                                                   << c.dh << " with " << c.channels << " channels";
  }
}

TEST(BilinearResize, ReadsARegionAndWritesIntoTheGivenStorage) {
  const cv::Mat big = random_image(40, 30, 15, 7);
  const cv::Rect valid(0, 0, 33, 21);  // as the segmenter cuts off letterbox padding
  std::vector<float> storage(static_cast<std::size_t>(60 * 38 * 15), -1.f);
  cv::Mat dst(38, 60, CV_32FC(15), storage.data());
  BilinearResizeScratch rows;
  resize_bilinear(big(valid), dst, &rows);
  EXPECT_EQ(dst.data, reinterpret_cast<uchar*>(storage.data()));
  cv::Mat expected;
  cv::resize(big(valid), expected, dst.size(), 0, 0, cv::INTER_LINEAR);
  EXPECT_LT(max_difference(dst, expected), 1e-6);
  // Reusing the scratch for another size gives the same as a fresh one.
  cv::Mat small(5, 9, CV_32FC(15)), small_fresh(5, 9, CV_32FC(15));
  resize_bilinear(big, small, &rows);
  BilinearResizeScratch fresh;
  resize_bilinear(big, small_fresh, &fresh);
  EXPECT_EQ(max_difference(small, small_fresh), 0.0);
}

TEST(BilinearResize, RejectsMismatchedImages) {
  const cv::Mat src = random_image(8, 8, 4, 3);
  BilinearResizeScratch rows;
  cv::Mat other_channels(4, 4, CV_32FC(5)), empty;
  cv::Mat bytes(4, 4, CV_8UC4);
  EXPECT_THROW(resize_bilinear(src, other_channels, &rows), Error);
  EXPECT_THROW(resize_bilinear(src, empty, &rows), Error);
  EXPECT_THROW(resize_bilinear(cv::Mat(8, 8, CV_8UC4), bytes, &rows), Error);
}

}  // namespace
}  // namespace semfuse::perception
