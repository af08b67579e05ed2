#pragma once
/// 8-bit class-probability images for cloud fusion: a quarter of the memory traffic of the float
/// ProbabilityImage when the fusion samples it (one pixel = 16 bytes for up to 16 classes, never
/// straddling a cache line). Produced where the probabilities are written anyway (the
/// segmenter's softmax), not converted inside the fusion.

#include <cstddef>
#include <cstdint>
#include <vector>

#include "semfuse/core/probabilities.hpp"

namespace semfuse::fusion {

/// H×W class probabilities quantised to q = round(255·p), interleaved per pixel with a
/// padded stride (a multiple of 16 bytes, ≥ classes; padding bytes are 0).
class CompactProbabilityImage {
 public:
  CompactProbabilityImage() = default;

  /// Quantises a float image (reusing this image's storage).
  void assign(const ProbabilityImage& image) {
    width_ = image.width();
    height_ = image.height();
    classes_ = image.classes();
    stride_ = (classes_ + 15) / 16 * 16;
    data_.assign(image.pixels() * stride_, 0);
    for (std::size_t px = 0; px < image.pixels(); ++px) {
      const float* p = image.data() + px * classes_;
      std::uint8_t* q = data_.data() + px * stride_;
      for (std::size_t c = 0; c < classes_; ++c) {
        const float v = p[c] * 255.f + 0.5f;
        q[c] = static_cast<std::uint8_t>(v <= 0.f ? 0.f : (v >= 255.f ? 255.f : v));
      }
    }
  }

  [[nodiscard]] int width() const { return width_; }
  [[nodiscard]] int height() const { return height_; }
  [[nodiscard]] std::size_t classes() const { return classes_; }
  [[nodiscard]] std::size_t stride() const { return stride_; }  ///< bytes per pixel
  [[nodiscard]] bool empty() const { return data_.empty(); }
  [[nodiscard]] std::size_t pixels() const {
    return static_cast<std::size_t>(width_) * static_cast<std::size_t>(height_);
  }
  /// The quantised probabilities of pixel (u = column, v = row).
  [[nodiscard]] const std::uint8_t* at(int u, int v) const {
    return data_.data() + (static_cast<std::size_t>(v) * width_ + u) * stride_;
  }
  [[nodiscard]] const std::vector<std::uint8_t>& storage() const { return data_; }

 private:
  int width_ = 0, height_ = 0;
  std::size_t classes_ = 0, stride_ = 0;
  std::vector<std::uint8_t> data_;
};

}  // namespace semfuse::fusion
