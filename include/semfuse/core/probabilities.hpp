#pragma once
/// Class-probability containers: N×C rows for points, H×W×C interleaved for images.
/// At every interface probabilities are float, post-softmax, rows sum to 1, taxonomy order.

#include <cstdint>
#include <span>
#include <string>
#include <vector>

namespace semfuse {

/// Taxonomy class index (the taxonomy holds at most 255 classes).
using Label = std::uint8_t;

/// N rows of C class probabilities in one contiguous block (row-major).
class ClassProbabilities {
 public:
  ClassProbabilities() = default;
  /// n rows of `classes` probabilities, filled with `value`.
  ClassProbabilities(std::size_t rows, std::size_t classes, float value = 0.f)
      : rows_(rows), classes_(classes), data_(rows * classes, value) {}

  [[nodiscard]] std::size_t rows() const { return rows_; }
  [[nodiscard]] std::size_t classes() const { return classes_; }
  [[nodiscard]] bool empty() const { return rows_ == 0; }
  [[nodiscard]] float* row(std::size_t i) { return data_.data() + i * classes_; }
  [[nodiscard]] const float* row(std::size_t i) const { return data_.data() + i * classes_; }
  [[nodiscard]] std::span<const float> row_span(std::size_t i) const { return {row(i), classes_}; }
  [[nodiscard]] float& operator()(std::size_t i, std::size_t c) { return data_[i * classes_ + c]; }
  [[nodiscard]] float operator()(std::size_t i, std::size_t c) const {
    return data_[i * classes_ + c];
  }
  [[nodiscard]] float* data() { return data_.data(); }
  [[nodiscard]] const float* data() const { return data_.data(); }
  [[nodiscard]] std::vector<float>& storage() { return data_; }
  [[nodiscard]] const std::vector<float>& storage() const { return data_; }

  /// Reshapes to rows × classes, reusing the allocation (contents unspecified unless `value`).
  void resize(std::size_t rows, std::size_t classes);
  void assign(std::size_t rows, std::size_t classes, float value);

  /// Arg-max label of every row.
  [[nodiscard]] std::vector<Label> argmax() const;

 private:
  std::size_t rows_ = 0;
  std::size_t classes_ = 0;
  std::vector<float> data_;
};

/// H×W×C probabilities, interleaved per pixel (the C values of a pixel are contiguous).
class ProbabilityImage {
 public:
  ProbabilityImage() = default;
  ProbabilityImage(int width, int height, std::size_t classes, float value = 0.f)
      : width_(width),
        height_(height),
        classes_(classes),
        data_(static_cast<std::size_t>(width) * static_cast<std::size_t>(height) * classes, value) {
  }

  [[nodiscard]] int width() const { return width_; }
  [[nodiscard]] int height() const { return height_; }
  [[nodiscard]] std::size_t classes() const { return classes_; }
  [[nodiscard]] bool empty() const { return data_.empty(); }
  [[nodiscard]] std::size_t pixels() const {
    return static_cast<std::size_t>(width_) * static_cast<std::size_t>(height_);
  }
  /// Pointer to the C probabilities of pixel (u = column, v = row).
  [[nodiscard]] float* at(int u, int v) {
    return data_.data() + (static_cast<std::size_t>(v) * width_ + u) * classes_;
  }
  [[nodiscard]] const float* at(int u, int v) const {
    return data_.data() + (static_cast<std::size_t>(v) * width_ + u) * classes_;
  }
  [[nodiscard]] float* data() { return data_.data(); }
  [[nodiscard]] const float* data() const { return data_.data(); }
  [[nodiscard]] std::vector<float>& storage() { return data_; }
  [[nodiscard]] const std::vector<float>& storage() const { return data_; }

  /// Reshapes, reusing the allocation.
  void resize(int width, int height, std::size_t classes);
  /// Arg-max label per pixel, row-major (size width × height).
  [[nodiscard]] std::vector<Label> argmax() const;

 private:
  int width_ = 0;
  int height_ = 0;
  std::size_t classes_ = 0;
  std::vector<float> data_;
};

/// Index of the largest value (the first one on ties).
[[nodiscard]] Label argmax(const float* p, std::size_t classes);
/// Shannon entropy in nats (0·log 0 = 0).
[[nodiscard]] float entropy(const float* p, std::size_t classes);
/// Scales p to sum 1; a row that sums to ≤ 0 or is not finite becomes uniform. Returns false then.
bool normalize(float* p, std::size_t classes);
/// Normalises every row; returns how many rows had to be reset to uniform.
std::size_t normalize_rows(float* data, std::size_t rows, std::size_t classes);

/// Result of a probability validity check.
struct ProbabilityCheck {
  std::size_t non_finite_rows = 0;  ///< rows with NaN / Inf
  std::size_t negative_rows = 0;    ///< rows with a value < 0
  std::size_t bad_sum_rows = 0;     ///< rows whose sum is off 1 by more than the tolerance
  std::size_t first_bad_row = 0;    ///< index of the first bad row (valid when !ok())
  [[nodiscard]] bool ok() const { return non_finite_rows + negative_rows + bad_sum_rows == 0; }
  [[nodiscard]] std::size_t bad_rows() const {
    return non_finite_rows + negative_rows + bad_sum_rows;
  }
};

/// Checks rows: finite, non-negative, summing to 1 within `sum_tolerance`.
[[nodiscard]] ProbabilityCheck check_probabilities(const float* data, std::size_t rows,
                                                   std::size_t classes,
                                                   float sum_tolerance = 1e-3f);
/// Throws InputError naming `what` and the first bad row when the check fails.
void require_valid(const ClassProbabilities& p, const std::string& what,
                   float sum_tolerance = 1e-3f);
void require_valid(const ProbabilityImage& p, const std::string& what, float sum_tolerance = 1e-3f);

/// In-place softmax over C logits.
void softmax(float* logits, std::size_t classes);

}  // namespace semfuse
