#pragma once
/// The one deskew of the project: a rotating LiDAR's sweep is split into capture-time bins and
/// each bin gets the platform pose T_W_B at its time (per-column motion compensation, paper
/// eq. 1, the scan's half). Cloud fusion, the map step and the GT voxel accumulator all place
/// points with it. Time arithmetic is 64-bit throughout: per-point offsets up to the int32 limit
/// (≈ 2.1 s) and any bin count give exact bins.

#include <cstdint>
#include <optional>
#include <span>
#include <vector>

#include "semfuse/core/point_cloud.hpp"
#include "semfuse/core/pose.hpp"
#include "semfuse/core/stamp.hpp"
#include "semfuse/core/trajectory.hpp"

namespace semfuse {

/// Equal bins over a time span of per-point offsets (ns, relative to the scan stamp).
class TimeBins {
 public:
  /// `bins` bins over [t_min, t_max] (the offsets a scan actually holds). bins >= 1.
  [[nodiscard]] static TimeBins over_range(std::int64_t t_min, std::int64_t t_max, int bins);
  /// `bins` bins over [0, sweep_ns) (the sensor's nominal sweep).
  [[nodiscard]] static TimeBins over_sweep(Stamp sweep_ns, int bins);
  /// Bins over the offsets of `points` (one bin when it has no times or all times are equal).
  [[nodiscard]] static TimeBins over_points(const PointCloud& points, int bins);

  [[nodiscard]] int bins() const { return bins_; }
  /// Bin of an offset; offsets outside the span go to the first / last bin.
  [[nodiscard]] int of(std::int64_t offset_ns) const {
    const std::int64_t b = (offset_ns - t_min_) * bins_ / span_;
    return static_cast<int>(b < 0 ? 0 : (b >= bins_ ? bins_ - 1 : b));
  }
  /// Offset of the centre of bin b.
  [[nodiscard]] std::int64_t centre(int b) const {
    return t_min_ + (2 * std::int64_t{b} + 1) * span_ / (2 * std::int64_t{bins_});
  }

 private:
  TimeBins(std::int64_t t_min, std::int64_t span, int bins)
      : t_min_(t_min), span_(span), bins_(bins) {}
  std::int64_t t_min_ = 0;
  std::int64_t span_ = 1;  ///< > 0
  int bins_ = 1;
};

/// Time and platform pose of every bin of one sweep.
class ScanPoses {
 public:
  /// Which time a bin's pose is taken at.
  enum class BinTime {
    kMean,    ///< the mean capture time of the bin's points (exact for one column per bin)
    kCentre,  ///< the bin's centre
  };

  /// Bins `points` (its time_offset_ns; a scan without times is one bin at its stamp) and looks
  /// up T_W_B for every non-empty bin. Bins whose time the trajectory does not cover have no pose.
  void compute(const PointCloud& points, const TimeBins& bins, BinTime time,
               const Trajectory& T_W_B);
  /// As compute(), from per-bin point counts and offset sums gathered by the caller (cloud fusion
  /// gathers them in the same pass as its validity test). need_poses = false skips the lookups.
  void compute_from_counts(Stamp scan_stamp, const TimeBins& bins, BinTime time,
                           std::span<const std::uint32_t> counts,
                           std::span<const std::int64_t> offset_sums, const Trajectory& T_W_B,
                           bool need_poses = true);

  [[nodiscard]] int bins() const { return static_cast<int>(stamps_.size()); }
  /// Bin of point i of the last compute() (not filled by compute_from_counts).
  [[nodiscard]] int bin_of(std::size_t i) const { return point_bin_[i]; }
  [[nodiscard]] std::uint32_t count(int b) const { return counts_[static_cast<std::size_t>(b)]; }
  [[nodiscard]] Stamp stamp(int b) const { return stamps_[static_cast<std::size_t>(b)]; }
  /// T_W_B at the bin's time; nullopt when the bin is empty or the trajectory does not cover it.
  [[nodiscard]] const std::optional<Pose>& T_W_B(int b) const {
    return poses_[static_cast<std::size_t>(b)];
  }

 private:
  std::vector<std::uint16_t> point_bin_;
  std::vector<std::uint32_t> counts_;
  std::vector<std::int64_t> sums_;
  std::vector<Stamp> stamps_;
  std::vector<std::optional<Pose>> poses_;
};

}  // namespace semfuse
