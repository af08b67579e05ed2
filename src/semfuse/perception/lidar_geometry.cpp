#include "semfuse/perception/lidar_geometry.hpp"

#include <fmt/format.h>

#include <cmath>
#include <numbers>

#include "semfuse/core/error.hpp"

namespace semfuse::perception {

namespace {
constexpr double kRadToDeg = 180.0 / std::numbers::pi;
constexpr double kFovToleranceDeg = 1.5;

std::string fov_string(const LidarModel& l) {
  return fmt::format("{} beams over {:+.1f}°..{:+.1f}°", l.rings(), l.fov_up_rad() * kRadToDeg,
                     l.fov_down_rad() * kRadToDeg);
}
}  // namespace

LidarGeometryCheck check_lidar_geometry(const LidarModel& sensor,
                                        const LidarSegmenterConfig& config) {
  LidarGeometryCheck r;
  if (config.trained_lidar.empty()) return r;
  const LidarModel trained = LidarModel::preset(config.trained_lidar);
  if (sensor.name == trained.name) return r;
  const bool same_beams = sensor.rings() == trained.rings();
  const double d_up = std::abs(sensor.fov_up_rad() - trained.fov_up_rad()) * kRadToDeg;
  const double d_down = std::abs(sensor.fov_down_rad() - trained.fov_down_rad()) * kRadToDeg;
  if (same_beams && d_up <= kFovToleranceDeg && d_down <= kFovToleranceDeg) return r;

  const RangeProjectionConfig& p = config.projection;
  std::string what;
  if (p.row_mode == RangeRowMode::kUniformElevation) {
    const double up = p.fov_up_rad * kRadToDeg, down = p.fov_down_rad * kRadToDeg;
    what = fmt::format("the network's projection has {} rows uniform over {:+.1f}°..{:+.1f}°",
                       p.height, up, down);
    const double s_up = sensor.fov_up_rad() * kRadToDeg, s_down = sensor.fov_down_rad() * kRadToDeg;
    if (s_up > up + kFovToleranceDeg || s_down < down - kFovToleranceDeg) {
      what += fmt::format(
          "; beams above {:+.1f}° or below {:+.1f}° would all land in the top / bottom row", up,
          down);
    }
    // Beams inside the projection's elevation range, against the rows they span.
    int beams_in = 0;
    for (double e : sensor.beam_elevation_rad) {
      beams_in += e <= p.fov_up_rad && e >= p.fov_down_rad ? 1 : 0;
    }
    const double covered = std::max(0.0, std::min(s_up, up) - std::max(s_down, down));
    const double rows_hit = covered / (up - down) * p.height;
    if (beams_in < rows_hit * 0.9) {
      what += fmt::format(
          "; {} beams inside it cannot fill the ~{:.0f} rows they span (rows left "
          "empty)",
          beams_in, rows_hit);
    } else if (beams_in > rows_hit * 1.1) {
      what += fmt::format("; ~{:.1f} beams would share each row (the far ones dropped)",
                          beams_in / std::max(1.0, rows_hit));
    }
  } else {
    what = fmt::format("the network's projection has {} rows", p.height);
  }
  r.matches = false;
  r.message = fmt::format(
      "{} was trained on {} scans ({}), the sensor '{}' has {}: {}. The network would see images "
      "unlike its training data and its labels are unmeasured for this sensor; use a network "
      "trained for it",
      config.files.name.empty() ? std::string("the LiDAR network") : "'" + config.files.name + "'",
      trained.name, fov_string(trained), sensor.name, fov_string(sensor), what);
  return r;
}

std::string require_lidar_geometry(const LidarModel& sensor, const LidarSegmenterConfig& config,
                                   bool allow_other) {
  const LidarGeometryCheck c = check_lidar_geometry(sensor, config);
  if (c.matches) return {};
  ensure<InputError>(allow_other, "{}: {} (or allow other sensors explicitly)",
                     config.files.manifest, c.message);
  return c.message;
}

}  // namespace semfuse::perception
