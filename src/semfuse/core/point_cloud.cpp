#include "semfuse/core/point_cloud.hpp"

#include <cmath>

#include "semfuse/core/error.hpp"

namespace semfuse {

void PointCloud::reserve(std::size_t n) {
  for (auto* v : {&x, &y, &z, &intensity}) v->reserve(n);
  time_offset_ns.reserve(n);
  ring.reserve(n);
  column.reserve(n);
}

void PointCloud::resize(std::size_t n) {
  for (auto* v : {&x, &y, &z, &intensity}) v->resize(n);
  time_offset_ns.resize(n);
  ring.resize(n);
  column.resize(n);
}

void PointCloud::clear() {
  x.clear();
  y.clear();
  z.clear();
  intensity.clear();
  time_offset_ns.clear();
  ring.clear();
  column.clear();
}

void PointCloud::push_back(float px, float py, float pz, float pintensity, std::int32_t toffset,
                           std::uint16_t pring, std::uint16_t pcolumn) {
  x.push_back(px);
  y.push_back(py);
  z.push_back(pz);
  intensity.push_back(pintensity);
  time_offset_ns.push_back(toffset);
  ring.push_back(pring);
  column.push_back(pcolumn);
}

void PointCloud::validate(const std::string& what) const {
  const std::size_t n = x.size();
  ensure<InputError>(y.size() == n && z.size() == n,
                     "{}: x/y/z have different lengths ({}, {}, {})", what, x.size(), y.size(),
                     z.size());
  const auto check = [&](std::size_t m, const char* name) {
    ensure<InputError>(m == 0 || m == n, "{}: attribute '{}' has {} values for {} points", what,
                       name, m, n);
  };
  check(intensity.size(), "intensity");
  check(time_offset_ns.size(), "time_offset_ns");
  check(ring.size(), "ring");
  check(column.size(), "column");
}

std::size_t PointCloud::count_non_finite() const {
  std::size_t bad = 0;
  for (std::size_t i = 0; i < x.size(); ++i) {
    bad += !(std::isfinite(x[i]) && std::isfinite(y[i]) && std::isfinite(z[i]));
  }
  return bad;
}

}  // namespace semfuse
