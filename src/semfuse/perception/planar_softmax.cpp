#include "semfuse/perception/planar_softmax.hpp"

#include <algorithm>
#include <cmath>
#include <opencv2/core/hal/hal.hpp>

#include "semfuse/core/probabilities.hpp"

namespace semfuse::perception {

void softmax_planes(float* planes, std::size_t stride, std::size_t n, std::size_t C, bool logits,
                    float* inv_sum, float* bad) {
  std::fill_n(bad, n, 0.f);
  for (std::size_t c = 0; c < C; ++c) {
    const float* r = planes + c * stride;
    for (std::size_t i = 0; i < n; ++i) bad[i] += r[i] * 0.f;  // 0 unless NaN or infinite
  }
  if (logits && n > 0) {
    std::copy_n(planes, n, inv_sum);  // per-column max first
    for (std::size_t c = 1; c < C; ++c) {
      const float* r = planes + c * stride;
      for (std::size_t i = 0; i < n; ++i) inv_sum[i] = std::max(inv_sum[i], r[i]);
    }
    for (std::size_t c = 0; c < C; ++c) {
      float* r = planes + c * stride;
      for (std::size_t i = 0; i < n; ++i) r[i] -= inv_sum[i];
      cv::hal::exp32f(r, r, static_cast<int>(n));
    }
  }
  std::fill_n(inv_sum, n, 0.f);
  for (std::size_t c = 0; c < C; ++c) {
    const float* r = planes + c * stride;
    for (std::size_t i = 0; i < n; ++i) inv_sum[i] += r[i];
  }
  for (std::size_t i = 0; i < n; ++i) inv_sum[i] = 1.f / inv_sum[i];
}

void planar_softmax_to_taxonomy(const float* L, std::size_t n, const LabelMapping& mapping,
                                bool logits, cv::Mat* scratch, float* out) {
  constexpr std::size_t kBlock = 256;
  const std::size_t C = mapping.native_size(), T = mapping.taxonomy_size();
  scratch->create(static_cast<int>(C + 2), static_cast<int>(kBlock), CV_32F);
  float* e = scratch->ptr<float>(0);
  float* inv = scratch->ptr<float>(static_cast<int>(C));
  float* bad = scratch->ptr<float>(static_cast<int>(C + 1));
  const float uniform = 1.f / static_cast<float>(T);
  for (std::size_t p0 = 0; p0 < n; p0 += kBlock) {
    const std::size_t k = std::min(kBlock, n - p0);
    for (std::size_t c = 0; c < C; ++c) std::copy_n(L + c * n + p0, k, e + c * kBlock);
    softmax_planes(e, kBlock, k, C, logits, inv, bad);
    float* o = out + p0 * T;
    std::fill_n(o, k * T, 0.f);
    for (std::size_t c = 0; c < C; ++c) {
      const std::optional<Label> t = mapping.target(c);
      if (!t) continue;
      const float* r = e + c * kBlock;
      for (std::size_t i = 0; i < k; ++i) o[i * T + *t] += r[i] * inv[i];
    }
    for (std::size_t i = 0; i < k; ++i) {
      float* row = o + i * T;
      if (bad[i] != 0.f || !std::isfinite(inv[i]) || !(inv[i] > 0.f)) {
        std::fill_n(row, T, uniform);  // non-finite or all-zero input
      } else if (!mapping.maps_every_class() || !logits) {
        normalize(row, T);  // dropped native classes, or probabilities out of range
      }
    }
  }
}

}  // namespace semfuse::perception
