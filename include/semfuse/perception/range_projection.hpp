#pragma once
/// Spherical projection of a rotating-LiDAR scan to an H×W range image (RangeNet++ / SalsaNext /
/// SqueezeSeg style). Each pixel keeps the closest point that falls into it; every point remembers
/// its pixel so that network outputs can be sent back to all points, including those that lost
/// their pixel to a closer one.

#include <array>
#include <cstdint>
#include <vector>

#include "semfuse/core/lidar_model.hpp"
#include "semfuse/core/point_cloud.hpp"
#include "semfuse/perception/model_config.hpp"

namespace semfuse::perception {

/// A projected scan; pixel arrays are row-major H×W, empty pixels hold 0 and point_index −1.
struct RangeImage {
  int height = 0, width = 0;
  std::vector<float> range, x, y, z, intensity;
  std::vector<std::int32_t> point_index;  ///< per pixel: the point shown there, −1 if empty
  std::vector<std::int32_t> point_row;    ///< per point: its pixel row, −1 if outside the window
  std::vector<std::int32_t> point_col;    ///< per point: its pixel column, −1 if outside
  std::vector<float> point_range;         ///< per point: its range (m)
  [[nodiscard]] std::size_t pixels() const {
    return static_cast<std::size_t>(height) * static_cast<std::size_t>(width);
  }
  /// Number of non-empty pixels.
  [[nodiscard]] std::size_t filled() const;
};

/// Projects scans with a fixed geometry (reusable, stateless after construction).
class RangeProjection {
 public:
  /// Throws InputError for an unusable configuration (size, field of view, missing beam table).
  explicit RangeProjection(RangeProjectionConfig config);

  /// Pixel of a point in the LiDAR frame (ring: the point's beam for kRingField, else ignored);
  /// false when it lies outside the horizontal window or the range limits.
  [[nodiscard]] bool pixel_of(float x, float y, float z, int ring, int* row, int* col) const;
  /// Projects a scan (points_L in the LiDAR frame) into `out`, reusing its buffers.
  void project(const PointCloud& points_L, RangeImage* out) const;
  [[nodiscard]] RangeImage project(const PointCloud& points_L) const;

  [[nodiscard]] const RangeProjectionConfig& config() const { return config_; }

 private:
  [[nodiscard]] int nearest_beam(double elevation) const;
  /// pixel_of from approximate angles (error ~1e-7 rad): the exact pixel_of decides every point
  /// whose approximate angle lies within a 2e-5 rad slack of a column or row boundary, so the
  /// result is pixel_of's.
  [[nodiscard]] bool pixel_of_fast(float x, float y, float z, int ring, float azimuth,
                                   float elevation, int* row, int* col) const;

  RangeProjectionConfig config_;
  double window_rad_ = 0;  // azimuth_left − azimuth_right
  // kBeamTable: per elevation bin (from the top beam down) a beam at or above the first beam at
  // or below any elevation of the bin, so that the search walks a step or two, not a bisection.
  std::vector<std::int32_t> beam_start_;
  std::vector<double> beam_mid_;  // midpoint elevations of neighbouring beams (nearest switches)
  double beam_inv_step_ = 0;
};

/// A projection for a sensor and a network input size: when the sensor has an integer multiple of
/// `height` beams it uses the beam table with ring_stride = rings / height (OS0-128 → 64 rows:
/// stride 2, as the paper subsamples), otherwise rows uniform in elevation over the sensor's
/// field of view. Columns cover the full turn.
[[nodiscard]] RangeProjectionConfig projection_for_lidar(const LidarModel& lidar, int height,
                                                         int width);

/// Mean and standard deviation of the 5 network channels (range, x, y, z, intensity) over the
/// non-empty pixels of projected scans: the adapted normalisation of the paper (§III-B), measured
/// on the user's own data.
struct RangeChannelStatistics {
  std::array<double, 5> mean{};
  std::array<double, 5> std{};
  std::size_t pixels = 0;  ///< non-empty pixels measured
  std::size_t scans = 0;
};

/// Accumulates channel statistics scan by scan (Welford-free: sums in double, fine for < 1e9 px).
class RangeStatisticsAccumulator {
 public:
  void add(const RangeImage& image, float intensity_scale = 1.f);
  [[nodiscard]] RangeChannelStatistics result() const;

 private:
  std::array<double, 5> sum_{}, sum2_{};
  std::size_t n_ = 0, scans_ = 0;
};

}  // namespace semfuse::perception
