#pragma once
/// Confusion matrices and intersection-over-union, as the paper's Table III reports them.

#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "semfuse/core/probabilities.hpp"
#include "semfuse/core/taxonomy.hpp"

namespace semfuse::eval {

/// Per-class IoU (percent, 0–100) and their mean.
struct IouResult {
  /// IoU of each class in percent; NaN where the class is excluded (ignore_in_eval) or absent
  /// from the ground truth (so it does not enter the mean).
  std::vector<double> iou_percent;
  double miou_percent = 0.0;      ///< mean over the classes with a finite IoU (NaN if none)
  std::uint64_t evaluated = 0;    ///< samples counted (ground truth not ignored)
  double accuracy_percent = 0.0;  ///< overall accuracy over the evaluated samples
};

/// C×C counts: rows = ground truth, columns = prediction.
class ConfusionMatrix {
 public:
  ConfusionMatrix() = default;
  explicit ConfusionMatrix(std::size_t classes) : classes_(classes), counts_(classes * classes) {}

  [[nodiscard]] std::size_t classes() const { return classes_; }
  /// Count of (ground truth g, prediction p).
  [[nodiscard]] std::uint64_t at(std::size_t g, std::size_t p) const {
    return counts_[g * classes_ + p];
  }
  /// Adds one sample; labels ≥ classes() are ignored.
  void add(Label gt, Label pred, std::uint64_t n = 1) {
    if (gt < classes_ && pred < classes_) counts_[gt * classes_ + pred] += n;
  }
  /// Adds paired label arrays (same length, else InputError); samples with mask[i] == 0 are
  /// skipped when a mask is given.
  void add(std::span<const Label> gt, std::span<const Label> pred,
           std::span<const std::uint8_t> mask = {});
  /// Sums another matrix of the same size into this one.
  void merge(const ConfusionMatrix& other);
  /// Total number of samples.
  [[nodiscard]] std::uint64_t total() const;

  /// IoU per class = TP / (TP + FP + FN). Samples whose ground truth is an ignore_in_eval class
  /// are excluded entirely; a prediction of an ignored class on a valid ground truth counts as a
  /// false negative of that ground-truth class.
  [[nodiscard]] IouResult iou(const Taxonomy& taxonomy) const;

 private:
  std::size_t classes_ = 0;
  std::vector<std::uint64_t> counts_;
};

}  // namespace semfuse::eval
