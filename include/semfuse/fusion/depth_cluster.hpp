#pragma once
/// Foreground selection for detection fusion (paper §III-C, Fig. 7): the points that project
/// into a detection box are split into clusters at gaps in camera-frame depth, and only the
/// cluster that holds the box's depth quantile (25 % by default) receives the detection.

#include <cmath>
#include <cstddef>
#include <span>

namespace semfuse::fusion {

/// A half-open index range [begin, end) into a depth-sorted array.
struct DepthCluster {
  std::size_t begin = 0;
  std::size_t end = 0;
  [[nodiscard]] std::size_t size() const { return end - begin; }
  [[nodiscard]] bool empty() const { return end == begin; }
};

/// The foreground cluster of ascending `sorted_depths_m`: the quantile index
/// q = floor(quantile · (n − 1)) is taken, and the cluster grows from it in both directions
/// while consecutive depths differ by at most `gap_m`. Empty for an empty input.
[[nodiscard]] inline DepthCluster foreground_cluster(std::span<const float> sorted_depths_m,
                                                     float quantile, float gap_m) {
  const std::size_t n = sorted_depths_m.size();
  if (n == 0) return {};
  const float q = quantile < 0.f ? 0.f : (quantile > 1.f ? 1.f : quantile);
  const auto qi =
      static_cast<std::size_t>(std::floor(static_cast<double>(q) * static_cast<double>(n - 1)));
  std::size_t begin = qi, end = qi + 1;
  while (begin > 0 && sorted_depths_m[begin] - sorted_depths_m[begin - 1] <= gap_m) --begin;
  while (end < n && sorted_depths_m[end] - sorted_depths_m[end - 1] <= gap_m) ++end;
  return {begin, end};
}

}  // namespace semfuse::fusion
