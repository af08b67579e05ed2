#pragma once
/// Does a scan from this sensor look like what the LiDAR network was trained on?
///
/// A range-image network learns the image its training sensor makes: 3D-MiniNet-tiny was trained
/// on SemanticKITTI's HDL-64 scans, projected to 64 rows uniform in elevation over +3°..−25° and
/// 2048 columns over the full turn. Another sensor's scan is projected with the same geometry
/// (the network cannot take another), which for a sensor with other beams means rows left empty
/// (fewer beams), rows sharing beams (more beams), or every point above +3° / below −25° piled
/// into the top / bottom row (a wider field of view) — images the network never saw, labels
/// that nobody measured. So:
///
///  - the sensor the network was trained for, or one with the same number of beams over the
///    same field of view (within 1.5°): accepted;
///  - anything else: rejected with an InputError that says what the projection would do with it,
///    unless the caller allows it explicitly, then only a warning is returned.

#include <string>

#include "semfuse/core/lidar_model.hpp"
#include "semfuse/perception/model_config.hpp"

namespace semfuse::perception {

/// Verdict of check_lidar_geometry().
struct LidarGeometryCheck {
  bool matches = true;  ///< the sensor fits the network's training geometry
  std::string message;  ///< why not (empty when it matches)
};

/// Compares `sensor` with `config.trained_lidar` (empty: the network declares no training sensor,
/// anything matches) and the projection the network uses.
[[nodiscard]] LidarGeometryCheck check_lidar_geometry(const LidarModel& sensor,
                                                      const LidarSegmenterConfig& config);

/// check_lidar_geometry(), then an InputError naming the model and the sensor when it does not
/// match and `allow_other` is false; with `allow_other` the message is returned as a warning
/// ("" when the sensor matches).
std::string require_lidar_geometry(const LidarModel& sensor, const LidarSegmenterConfig& config,
                                   bool allow_other = false);

}  // namespace semfuse::perception
