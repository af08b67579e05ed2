#pragma once
/// Softmax over a network's class planes (C × n, as the networks write them), shared by the
/// image and the LiDAR segmenters: max, exp (SIMD) and sums run along contiguous planes.

#include <cstddef>
#include <opencv2/core.hpp>

#include "semfuse/core/taxonomy.hpp"

namespace semfuse::perception {

/// In place over the C planes of n values each (plane c starts at planes + c · stride): the
/// per-column softmax (logits = true), or the values kept (logits = false, probabilities).
/// inv_sum[i] = 1 / the column's sum after it; bad[i] != 0 where the column holds a NaN or
/// infinite value (the exp clamps them, so they must be caught before).
void softmax_planes(float* planes, std::size_t stride, std::size_t n, std::size_t C, bool logits,
                    float* inv_sum, float* bad);

/// Per-pixel softmax over the C planes of n pixels (with logits = false the planes already hold
/// probabilities) mapped into the taxonomy: out gets n rows of mapping.taxonomy_size() values.
/// The same as softmax() and LabelMapping::apply() per pixel, in blocks of pixels through
/// softmax_planes(). A pixel with non-finite values gets a uniform row, as normalize() gives it.
/// scratch is reused between calls.
void planar_softmax_to_taxonomy(const float* planes, std::size_t n, const LabelMapping& mapping,
                                bool logits, cv::Mat* scratch, float* out);

}  // namespace semfuse::perception
