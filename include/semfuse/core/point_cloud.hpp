#pragma once
/// LiDAR point clouds as structure of arrays.

#include <Eigen/Core>
#include <cstdint>
#include <string>
#include <vector>

#include "semfuse/core/stamp.hpp"

namespace semfuse {

/// A point cloud in structure-of-arrays layout. Coordinates are in the frame named by
/// `frame_id` (for a raw scan: the LiDAR frame L). Optional attributes are empty when unknown.
struct PointCloud {
  std::vector<float> x, y, z;
  std::vector<float> intensity;  ///< reflectivity / intensity (sensor units), may be empty
  std::vector<std::int32_t> time_offset_ns;  ///< capture time = stamp + offset, may be empty
  std::vector<std::uint16_t> ring;           ///< beam index, may be empty
  std::vector<std::uint16_t> column;         ///< column (azimuth step) index, may be empty
  Stamp stamp = 0;                           ///< reference time of the scan (sweep start)
  std::string frame_id = "lidar";

  [[nodiscard]] std::size_t size() const { return x.size(); }
  [[nodiscard]] bool empty() const { return x.empty(); }
  [[nodiscard]] bool has_intensity() const { return intensity.size() == x.size() && !x.empty(); }
  [[nodiscard]] bool has_time() const { return time_offset_ns.size() == x.size() && !x.empty(); }
  [[nodiscard]] bool has_ring() const { return ring.size() == x.size() && !x.empty(); }
  [[nodiscard]] bool has_column() const { return column.size() == x.size() && !x.empty(); }

  [[nodiscard]] Eigen::Vector3f point(std::size_t i) const { return {x[i], y[i], z[i]}; }
  /// Capture time of point i (stamp when no per-point time is stored).
  [[nodiscard]] Stamp point_stamp(std::size_t i) const {
    return has_time() ? stamp + time_offset_ns[i] : stamp;
  }

  void reserve(std::size_t n);
  /// Resizes xyz and every attribute array to n (new entries are zero).
  void resize(std::size_t n);
  void clear();
  /// Appends a point with all attributes (use the arrays directly to build partial clouds).
  void push_back(float px, float py, float pz, float pintensity = 0.f, std::int32_t toffset = 0,
                 std::uint16_t pring = 0, std::uint16_t pcolumn = 0);
  /// Throws InputError when attribute arrays disagree in length with xyz.
  void validate(const std::string& what = "point cloud") const;
  /// Number of points with a non-finite coordinate.
  [[nodiscard]] std::size_t count_non_finite() const;
};

}  // namespace semfuse
