#include "semfuse/eval/confusion.hpp"

#include <cmath>
#include <limits>

#include "semfuse/core/error.hpp"

namespace semfuse::eval {

void ConfusionMatrix::add(std::span<const Label> gt, std::span<const Label> pred,
                          std::span<const std::uint8_t> mask) {
  ensure<InputError>(gt.size() == pred.size(),
                     "confusion matrix: {} ground-truth labels but {} predictions", gt.size(),
                     pred.size());
  ensure<InputError>(mask.empty() || mask.size() == gt.size(),
                     "confusion matrix: mask has {} entries, expected {}", mask.size(), gt.size());
  for (std::size_t i = 0; i < gt.size(); ++i) {
    if (!mask.empty() && !mask[i]) continue;
    add(gt[i], pred[i]);
  }
}

void ConfusionMatrix::merge(const ConfusionMatrix& other) {
  ensure(other.classes_ == classes_, "confusion matrix: merging {} classes into {}", other.classes_,
         classes_);
  for (std::size_t i = 0; i < counts_.size(); ++i) counts_[i] += other.counts_[i];
}

std::uint64_t ConfusionMatrix::total() const {
  std::uint64_t t = 0;
  for (const auto c : counts_) t += c;
  return t;
}

IouResult ConfusionMatrix::iou(const Taxonomy& taxonomy) const {
  ensure(taxonomy.size() == classes_, "confusion matrix has {} classes, taxonomy {}", classes_,
         taxonomy.size());
  const std::size_t C = classes_;
  const double nan = std::numeric_limits<double>::quiet_NaN();
  std::vector<std::uint64_t> tp(C, 0), fp(C, 0), fn(C, 0);
  std::uint64_t evaluated = 0, correct = 0;
  for (std::size_t g = 0; g < C; ++g) {
    if (taxonomy[g].ignore_in_eval) continue;
    for (std::size_t p = 0; p < C; ++p) {
      const std::uint64_t n = at(g, p);
      evaluated += n;
      if (g == p) {
        tp[g] += n;
        correct += n;
      } else {
        fn[g] += n;
        fp[p] += n;  // fp of an ignored class is never read
      }
    }
  }
  IouResult r;
  r.iou_percent.assign(C, nan);
  r.evaluated = evaluated;
  r.accuracy_percent = evaluated ? 100.0 * static_cast<double>(correct) / evaluated : nan;
  double sum = 0.0;
  int n = 0;
  for (std::size_t c = 0; c < C; ++c) {
    if (taxonomy[c].ignore_in_eval) continue;
    // A class absent from the ground truth is not evaluated (its false positives still count
    // against the true classes they took points from, as false negatives there).
    if (tp[c] + fn[c] == 0) continue;
    const std::uint64_t denom = tp[c] + fp[c] + fn[c];
    r.iou_percent[c] = 100.0 * static_cast<double>(tp[c]) / static_cast<double>(denom);
    sum += r.iou_percent[c];
    ++n;
  }
  r.miou_percent = n ? sum / n : nan;
  return r;
}

}  // namespace semfuse::eval
