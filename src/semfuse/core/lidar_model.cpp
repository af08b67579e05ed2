#include "semfuse/core/lidar_model.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>

#include "semfuse/core/error.hpp"

namespace semfuse {

namespace {
constexpr double kPi = std::numbers::pi;
constexpr double deg(double d) { return d * kPi / 180.0; }
}  // namespace

double LidarModel::column_azimuth(int c) const {
  return kPi - 2.0 * kPi * (static_cast<double>(c) + 0.5) / columns;
}

int LidarModel::column_of(double azimuth_rad) const {
  double f = (kPi - azimuth_rad) / (2.0 * kPi);  // 0..1 for azimuth in (−π, π]
  f -= std::floor(f);
  int c = static_cast<int>(f * columns);
  return std::clamp(c, 0, columns - 1);
}

int LidarModel::ring_of(double elevation_rad) const {
  // Table decreases with ring: find the first ring whose elevation is below the query.
  const auto& e = beam_elevation_rad;
  const auto it =
      std::lower_bound(e.begin(), e.end(), elevation_rad, [](double a, double b) { return a > b; });
  if (it == e.begin()) return 0;
  if (it == e.end()) return rings() - 1;
  const int hi = static_cast<int>(it - e.begin());
  return (e[hi - 1] - elevation_rad) <= (elevation_rad - e[hi]) ? hi - 1 : hi;
}

std::int32_t LidarModel::column_time_offset_ns(int c) const {
  return static_cast<std::int32_t>(std::llround(1e9 * c / (columns * rate_hz)));
}

void LidarModel::validate() const {
  ensure<InputError>(!beam_elevation_rad.empty(), "LiDAR model '{}': no beams", name);
  for (std::size_t i = 1; i < beam_elevation_rad.size(); ++i) {
    ensure<InputError>(beam_elevation_rad[i] < beam_elevation_rad[i - 1],
                       "LiDAR model '{}': beam elevations must decrease with ring (ring {})", name,
                       i);
  }
  ensure<InputError>(columns > 0, "LiDAR model '{}': columns must be > 0, got {}", name, columns);
  ensure<InputError>(rate_hz > 0, "LiDAR model '{}': rate_hz must be > 0, got {}", name, rate_hz);
  ensure<InputError>(min_range_m >= 0 && max_range_m > min_range_m,
                     "LiDAR model '{}': need 0 <= min_range_m < max_range_m, got {} / {}", name,
                     min_range_m, max_range_m);
}

LidarModel LidarModel::ouster_os0_128() {
  LidarModel m;
  m.name = "os0-128";
  m.columns = 1024;
  m.rate_hz = 10.0;
  m.min_range_m = 0.3;
  m.max_range_m = 50.0;
  for (int r = 0; r < 128; ++r) m.beam_elevation_rad.push_back(deg(45.0 - 90.0 * r / 127.0));
  return m;
}

LidarModel LidarModel::velodyne_hdl64() {
  LidarModel m;
  m.name = "velodyne-hdl64";
  m.columns = 2048;
  m.rate_hz = 10.0;
  m.min_range_m = 0.9;
  m.max_range_m = 120.0;
  // Upper block: 32 lasers from +2° in 1/3° steps; lower block: 32 lasers from −8.83° in 1/2°
  // steps down to −24.33° (HDL-64E S2 data sheet; KITTI's scans span about +2°..−24.9°).
  for (int r = 0; r < 32; ++r) m.beam_elevation_rad.push_back(deg(2.0 - r / 3.0));
  for (int r = 0; r < 32; ++r) m.beam_elevation_rad.push_back(deg(-8.83 - 0.5 * r));
  return m;
}

namespace {
/// Velodyne HDL-32E as nuScenes' LIDAR_TOP runs it (preset "velodyne-hdl32e").
LidarModel velodyne_hdl32e() {
  LidarModel m;
  m.name = "velodyne-hdl32e";
  m.columns = 1084;  // about 0.33 deg at 20 Hz (HDL-32E data sheet: 0.1-0.4 deg at 5-20 Hz)
  m.rate_hz = 20.0;  // nuScenes' LIDAR_TOP turns at 20 Hz
  m.min_range_m = 1.0;
  m.max_range_m = 100.0;
  // 32 lasers from +10.67 deg to -30.67 deg in 4/3 deg steps (HDL-32E data sheet).
  for (int r = 0; r < 32; ++r) m.beam_elevation_rad.push_back(deg(10.67 - 4.0 * r / 3.0));
  return m;
}
}  // namespace

std::vector<std::string> LidarModel::preset_names() {
  return {"os0-128", "velodyne-hdl64", "velodyne-hdl32e"};
}

LidarModel LidarModel::preset(const std::string& name) {
  if (name == "os0-128" || name == "ouster-os0-128") return ouster_os0_128();
  if (name == "velodyne-hdl64" || name == "hdl64") return velodyne_hdl64();
  if (name == "velodyne-hdl32e" || name == "hdl32e" || name == "hdl32") return velodyne_hdl32e();
  fail<InputError>("unknown LiDAR preset '{}' (known: os0-128, velodyne-hdl64, velodyne-hdl32e)",
                   name);
}

}  // namespace semfuse
