#pragma once
/// Geometry of a rotating multi-beam LiDAR: beam elevations, columns per revolution, timing.
/// LiDAR frame L: x forward, y left, z up. Azimuth = atan2(y, x). Column c covers azimuth
/// π − 2π(c + ½)/W, i.e. column 0 starts behind the sensor and the sweep turns clockwise seen
/// from above (as Velodyne and Ouster do), matching RangeNet++'s range-image convention.

#include <cstdint>
#include <string>
#include <vector>

#include "semfuse/core/stamp.hpp"

namespace semfuse {

/// A rotating LiDAR.
struct LidarModel {
  std::string name = "custom";
  /// Elevation (rad) of each beam, ring 0 = top beam, strictly decreasing.
  std::vector<double> beam_elevation_rad;
  int columns = 1024;     ///< azimuth steps per revolution
  double rate_hz = 10.0;  ///< revolutions per second
  double min_range_m = 0.3;
  double max_range_m = 100.0;

  [[nodiscard]] int rings() const { return static_cast<int>(beam_elevation_rad.size()); }
  [[nodiscard]] double fov_up_rad() const { return beam_elevation_rad.front(); }
  [[nodiscard]] double fov_down_rad() const { return beam_elevation_rad.back(); }
  /// Azimuth at the centre of column c.
  [[nodiscard]] double column_azimuth(int c) const;
  /// Column of an azimuth (rad, any value; wraps).
  [[nodiscard]] int column_of(double azimuth_rad) const;
  /// Nearest ring of an elevation (clamped to the table).
  [[nodiscard]] int ring_of(double elevation_rad) const;
  /// Time of column c after the sweep start.
  [[nodiscard]] std::int32_t column_time_offset_ns(int c) const;
  /// Duration of one sweep.
  [[nodiscard]] Stamp sweep_duration_ns() const { return static_cast<Stamp>(1e9 / rate_hz); }
  /// Throws InputError unless the model is usable (≥1 ring, decreasing elevations, columns > 0...).
  void validate() const;

  /// Ouster OS0-128: 128 beams uniformly over 90° (+45°..−45°), 1024 columns, 10 Hz, 0.3–50 m.
  [[nodiscard]] static LidarModel ouster_os0_128();
  /// Velodyne HDL-64E as in KITTI: +2°..−24.9°, upper block 1/3°, lower block 1/2°, 2048 columns.
  [[nodiscard]] static LidarModel velodyne_hdl64();
  /// A preset by name ("os0-128", "velodyne-hdl64"); throws InputError listing the presets.
  [[nodiscard]] static LidarModel preset(const std::string& name);
  /// Names accepted by preset().
  [[nodiscard]] static std::vector<std::string> preset_names();
};

}  // namespace semfuse
