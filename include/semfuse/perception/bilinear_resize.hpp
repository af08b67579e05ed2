#pragma once
/// Bilinear resize of interleaved multi-channel float images (class probabilities: 10–40
/// channels), as cv::resize with INTER_LINEAR computes it. OpenCV has vector code only for up to
/// four channels; for more it interpolates one value at a time through per-value offset tables:
/// 15 classes from 224x128 to 424x240 take 0.62 ms there, 0.37 ms here (bench_perception
/// --benchmark_filter=resize).

#include <opencv2/core.hpp>
#include <vector>

namespace semfuse::perception {

/// One output coordinate's two source samples: indices (equal at a clamped edge) and weights.
struct BilinearTap {
  int i0 = 0, i1 = 0;
  float w0 = 1.f, w1 = 0.f;
};

/// What resize_bilinear keeps between calls: its two row buffers and the taps of the last sizes
/// (recomputed only when a size changes).
struct BilinearResizeScratch {
  std::vector<float> rows;
  std::vector<BilinearTap> xt, yt;
  int src_cols = -1, src_rows = -1;
};

/// Resizes `src` (CV_32FC(n), n ≥ 1, may be a region of a larger image) into `dst`, which must
/// already have its size and src's type (its storage is kept: it can wrap an output buffer).
/// The same sample positions and weights as cv::resize(src, dst, dst.size(), 0, 0,
/// INTER_LINEAR) for float images: pixel centres at half-pixel offsets, edges clamped; horizontal
/// pass, then the vertical one. Values agree with OpenCV's to float rounding.
void resize_bilinear(const cv::Mat& src, cv::Mat& dst, BilinearResizeScratch* scratch);

}  // namespace semfuse::perception
