#pragma once
/// Bilinear resize of interleaved multi-channel float images (class probabilities: 10–40
/// channels), as cv::resize with INTER_LINEAR computes it. OpenCV has vector code only for up to
/// four channels; for more it interpolates one value at a time through per-value offset tables:
/// 15 classes from 224x128 to 424x240 take 0.62 ms there, 0.37 ms here (bench_perception
/// --benchmark_filter=resize).

#include <opencv2/core.hpp>
#include <vector>

namespace semfuse::perception {

/// Resizes `src` (CV_32FC(n), n ≥ 1, may be a region of a larger image) into `dst`, which must
/// already have its size and src's type (its storage is kept: it can wrap an output buffer).
/// The same sample positions and weights as cv::resize(src, dst, dst.size(), 0, 0,
/// INTER_LINEAR) for float images: pixel centres at half-pixel offsets, edges clamped; horizontal
/// pass, then the vertical one. Values agree with OpenCV's to float rounding. `rows` is scratch
/// reused between calls.
void resize_bilinear(const cv::Mat& src, cv::Mat& dst, std::vector<float>* rows);

}  // namespace semfuse::perception
