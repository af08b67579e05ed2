#include "semfuse/core/scan_poses.hpp"

#include <algorithm>
#include <cmath>

#include "semfuse/core/error.hpp"

namespace semfuse {

TimeBins TimeBins::over_range(std::int64_t t_min, std::int64_t t_max, int bins) {
  ensure<InputError>(bins >= 1 && bins <= 65535, "time bins: bin count {} out of [1, 65535]", bins);
  ensure<InputError>(t_max >= t_min, "time bins: empty range [{}, {}]", t_min, t_max);
  return {t_min, t_max - t_min + 1, bins};
}

TimeBins TimeBins::over_sweep(Stamp sweep_ns, int bins) {
  ensure<InputError>(bins >= 1 && bins <= 65535, "time bins: bin count {} out of [1, 65535]", bins);
  return {0, std::max<Stamp>(sweep_ns, 1), bins};
}

TimeBins TimeBins::over_points(const PointCloud& points, int bins) {
  if (!points.has_time() || points.size() == 0) return over_range(0, 0, 1);
  const auto [lo, hi] =
      std::minmax_element(points.time_offset_ns.begin(), points.time_offset_ns.end());
  return *lo == *hi ? over_range(*lo, *hi, 1) : over_range(*lo, *hi, bins);
}

void ScanPoses::compute(const PointCloud& points, const TimeBins& bins, BinTime time,
                        const Trajectory& T_W_B) {
  const std::size_t n = points.size();
  const auto nb = static_cast<std::size_t>(bins.bins());
  point_bin_.assign(n, 0);
  std::vector<std::uint32_t> counts(nb, 0);
  std::vector<std::int64_t> sums(nb, 0);
  const bool timed = points.has_time();
  for (std::size_t i = 0; i < n; ++i) {
    const std::int64_t t = timed ? std::int64_t{points.time_offset_ns[i]} : 0;
    const int b = timed ? bins.of(t) : 0;
    point_bin_[i] = static_cast<std::uint16_t>(b);
    ++counts[static_cast<std::size_t>(b)];
    sums[static_cast<std::size_t>(b)] += t;
  }
  compute_from_counts(points.stamp, bins, time, counts, sums, T_W_B, true);
}

void ScanPoses::compute_from_counts(Stamp scan_stamp, const TimeBins& bins, BinTime time,
                                    std::span<const std::uint32_t> counts,
                                    std::span<const std::int64_t> offset_sums,
                                    const Trajectory& T_W_B, bool need_poses) {
  const auto nb = static_cast<std::size_t>(bins.bins());
  ensure<InputError>(counts.size() == nb && offset_sums.size() == nb,
                     "scan poses: {} counts / {} sums for {} bins", counts.size(),
                     offset_sums.size(), nb);
  counts_.assign(counts.begin(), counts.end());
  sums_.assign(offset_sums.begin(), offset_sums.end());
  stamps_.resize(nb);
  poses_.assign(nb, std::nullopt);
  for (std::size_t b = 0; b < nb; ++b) {
    const std::uint32_t c = counts_[b];
    Stamp offset = 0;
    if (time == BinTime::kCentre) {
      offset = bins.centre(static_cast<int>(b));
    } else if (c > 0) {
      offset = static_cast<Stamp>(std::llround(static_cast<double>(sums_[b]) / c));
    }
    stamps_[b] = scan_stamp + offset;
    if (c > 0 && need_poses) poses_[b] = T_W_B.try_at(stamps_[b]);
  }
}

}  // namespace semfuse
