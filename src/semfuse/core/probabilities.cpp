#include "semfuse/core/probabilities.hpp"

#include <algorithm>
#include <cmath>

#include "semfuse/core/error.hpp"

namespace semfuse {

void ClassProbabilities::resize(std::size_t rows, std::size_t classes) {
  rows_ = rows;
  classes_ = classes;
  data_.resize(rows * classes);
}

void ClassProbabilities::assign(std::size_t rows, std::size_t classes, float value) {
  rows_ = rows;
  classes_ = classes;
  data_.assign(rows * classes, value);
}

std::vector<Label> ClassProbabilities::argmax() const {
  std::vector<Label> labels(rows_);
  for (std::size_t i = 0; i < rows_; ++i) labels[i] = semfuse::argmax(row(i), classes_);
  return labels;
}

void ProbabilityImage::resize(int width, int height, std::size_t classes) {
  ensure(width >= 0 && height >= 0, "ProbabilityImage: negative size {}x{}", width, height);
  width_ = width;
  height_ = height;
  classes_ = classes;
  data_.resize(pixels() * classes);
}

std::vector<Label> ProbabilityImage::argmax() const {
  std::vector<Label> labels(pixels());
  for (std::size_t i = 0; i < labels.size(); ++i) {
    labels[i] = semfuse::argmax(data_.data() + i * classes_, classes_);
  }
  return labels;
}

Label argmax(const float* p, std::size_t classes) {
  std::size_t best = 0;
  for (std::size_t c = 1; c < classes; ++c) {
    if (p[c] > p[best]) best = c;
  }
  return static_cast<Label>(best);
}

float entropy(const float* p, std::size_t classes) {
  float h = 0.f;
  for (std::size_t c = 0; c < classes; ++c) {
    if (p[c] > 0.f) h -= p[c] * std::log(p[c]);
  }
  return h;
}

bool normalize(float* p, std::size_t classes) {
  float sum = 0.f;
  bool finite = true;
  for (std::size_t c = 0; c < classes; ++c) {
    finite = finite && std::isfinite(p[c]) && p[c] >= 0.f;
    sum += p[c];
  }
  if (!finite || !(sum > 0.f)) {
    std::fill(p, p + classes, 1.f / static_cast<float>(classes));
    return false;
  }
  const float inv = 1.f / sum;
  for (std::size_t c = 0; c < classes; ++c) p[c] *= inv;
  return true;
}

std::size_t normalize_rows(float* data, std::size_t rows, std::size_t classes) {
  std::size_t reset = 0;
  for (std::size_t i = 0; i < rows; ++i) reset += !normalize(data + i * classes, classes);
  return reset;
}

ProbabilityCheck check_probabilities(const float* data, std::size_t rows, std::size_t classes,
                                     float sum_tolerance) {
  ProbabilityCheck check;
  for (std::size_t i = 0; i < rows; ++i) {
    const float* p = data + i * classes;
    bool finite = true, negative = false;
    float sum = 0.f;
    for (std::size_t c = 0; c < classes; ++c) {
      finite = finite && std::isfinite(p[c]);
      negative = negative || p[c] < 0.f;
      sum += p[c];
    }
    const bool bad_sum = finite && std::abs(sum - 1.f) > sum_tolerance;
    if ((!finite || negative || bad_sum) && check.ok()) check.first_bad_row = i;
    check.non_finite_rows += !finite;
    check.negative_rows += finite && negative;
    check.bad_sum_rows += !negative && bad_sum;
  }
  return check;
}

namespace {
void require(const ProbabilityCheck& check, const std::string& what, std::size_t classes,
             const char* unit) {
  ensure<InputError>(check.ok(),
                     "{}: {} invalid probability {}s of {} classes (first: {} {}; {} non-finite, "
                     "{} negative, {} not summing to 1)",
                     what, check.bad_rows(), unit, classes, unit, check.first_bad_row,
                     check.non_finite_rows, check.negative_rows, check.bad_sum_rows);
}
}  // namespace

void require_valid(const ClassProbabilities& p, const std::string& what, float sum_tolerance) {
  require(check_probabilities(p.data(), p.rows(), p.classes(), sum_tolerance), what, p.classes(),
          "row");
}

void require_valid(const ProbabilityImage& p, const std::string& what, float sum_tolerance) {
  require(check_probabilities(p.data(), p.pixels(), p.classes(), sum_tolerance), what, p.classes(),
          "pixel");
}

void softmax(float* logits, std::size_t classes) {
  const float m = *std::max_element(logits, logits + classes);
  float sum = 0.f;
  for (std::size_t c = 0; c < classes; ++c) {
    logits[c] = std::exp(logits[c] - m);
    sum += logits[c];
  }
  const float inv = 1.f / sum;
  for (std::size_t c = 0; c < classes; ++c) logits[c] *= inv;
}

}  // namespace semfuse
