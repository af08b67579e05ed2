#include "semfuse/perception/range_projection.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>

#include "semfuse/core/error.hpp"

namespace semfuse::perception {

namespace {
constexpr double kTwoPi = 2.0 * std::numbers::pi;

/// Angles within this of a column or row boundary (or the window's edges) take the exact path.
constexpr double kAngleSlack = 2e-5;

/// atan(t) for t in [0, 1]: Abramowitz & Stegun 4.4.49 (|error| ≤ 2e-8).
inline float atan_unit(float t) {
  const float t2 = t * t;
  float p = -0.0040540580f;
  p = p * t2 + 0.0218612288f;
  p = p * t2 - 0.0559098861f;
  p = p * t2 + 0.0964200441f;
  p = p * t2 - 0.1390853351f;
  p = p * t2 + 0.1994653599f;
  p = p * t2 - 0.3332985605f;
  p = p * t2 + 0.9999993329f;
  return p * t;
}

/// atan2(y, x) without branches, so that a batch of points runs as vector loops; atan2(0, 0)
/// gives 0. Float: |error| about 1e-7 rad, far inside kAngleSlack (the boundary test places points
/// 3e-5 and 1e-4 rad from every edge, which a larger error would put in the wrong pixel).
inline float atan2_fast(float y, float x) {
  const float ax = std::abs(x), ay = std::abs(y);
  const float hi = std::max(ax, ay), lo = std::min(ax, ay);
  const float t = lo / std::max(hi, std::numeric_limits<float>::min());  // 0 / tiny = 0
  float a = atan_unit(t);
  a = ay > ax ? std::numbers::pi_v<float> / 2 - a : a;
  a = x < 0.f ? std::numbers::pi_v<float> - a : a;
  return y < 0.f ? -a : a;
}

/// Approximate azimuth atan2(y, x) and elevation atan2(z, √(x² + y²)) of n points.
void fast_angles(const float* x, const float* y, const float* z, std::size_t n, float* azimuth,
                 float* elevation) {
  for (std::size_t i = 0; i < n; ++i) {
    azimuth[i] = atan2_fast(y[i], x[i]);
    elevation[i] = atan2_fast(z[i], std::sqrt(x[i] * x[i] + y[i] * y[i]));
  }
}

/// Distance of v to the nearest integer.
inline double to_integer(double v) { return std::abs(v - std::round(v)); }

/// v wrapped into [0, 2π) (fmod is the identity there, and costly).
inline double wrap_turn(double v) {
  if (v >= 0 && v < kTwoPi) return v;
  v = std::fmod(v, kTwoPi);
  return v < 0 ? v + kTwoPi : v;
}

/// Range of a point in double precision, as both pixel functions check it.
inline double range_of(float x, float y, float z) {
  return std::sqrt(static_cast<double>(x) * x + static_cast<double>(y) * y +
                   static_cast<double>(z) * z);
}

}  // namespace

std::size_t RangeImage::filled() const {
  return static_cast<std::size_t>(
      std::count_if(point_index.begin(), point_index.end(), [](std::int32_t i) { return i >= 0; }));
}

RangeProjection::RangeProjection(RangeProjectionConfig config) : config_(std::move(config)) {
  const auto& c = config_;
  ensure<InputError>(c.height > 0 && c.width > 0 && c.height <= 4096 && c.width <= 16384,
                     "range projection: size {}x{} must be within 1..4096 x 1..16384", c.height,
                     c.width);
  ensure<InputError>(c.row_mode != RangeRowMode::kUniformElevation || c.fov_up_rad > c.fov_down_rad,
                     "range projection: fov_up ({} rad) must be above fov_down ({} rad)",
                     c.fov_up_rad, c.fov_down_rad);
  ensure<InputError>(c.row_mode != RangeRowMode::kBeamTable || c.beam_elevation_rad.size() >= 1,
                     "range projection: row mode beam_table needs a beam elevation table");
  for (std::size_t i = 1; i < c.beam_elevation_rad.size(); ++i) {
    ensure<InputError>(c.beam_elevation_rad[i] < c.beam_elevation_rad[i - 1],
                       "range projection: beam elevations must strictly decrease (beam {})", i);
  }
  ensure<InputError>(c.ring_stride >= 1, "range projection: ring_stride must be ≥ 1");
  window_rad_ = c.azimuth_left_rad - c.azimuth_right_rad;
  ensure<InputError>(window_rad_ > 0 && window_rad_ <= kTwoPi + 1e-9,
                     "range projection: azimuth window left {} rad → right {} rad must span "
                     "(0, 2π]",
                     c.azimuth_left_rad, c.azimuth_right_rad);
  ensure<InputError>(c.min_range_m >= 0 && c.max_range_m > c.min_range_m,
                     "range projection: range limits [{}, {}] m are invalid", c.min_range_m,
                     c.max_range_m);
  const std::vector<double>& table = c.beam_elevation_rad;
  if (c.row_mode == RangeRowMode::kBeamTable && table.size() >= 2) {
    // 64 bins per beam over the table's span; bin b's start is the first beam at or below the
    // top edge of bin b − 1 (one bin of slack for the rounding of the bin index).
    const std::size_t bins = 64 * table.size();
    const double span = table.front() - table.back();
    beam_inv_step_ = static_cast<double>(bins) / span;
    beam_start_.resize(bins);
    std::size_t j = 0;
    for (std::size_t b = 0; b < bins; ++b) {
      const double top = table.front() - (static_cast<double>(b) - 1.0) * span / bins;
      while (j + 1 < table.size() && table[j] > top) ++j;
      beam_start_[b] = static_cast<std::int32_t>(j);
    }
    for (std::size_t k = 0; k + 1 < table.size(); ++k) {
      beam_mid_.push_back(0.5 * (table[k] + table[k + 1]));
    }
  }
}

int RangeProjection::nearest_beam(double elevation) const {
  // The first beam at or below the elevation (table decreasing), then the nearer of it and the
  // one above (equal distances: the lower one).
  const std::vector<double>& table = config_.beam_elevation_rad;
  if (!(elevation < table.front())) return 0;
  if (elevation < table.back()) return static_cast<int>(table.size()) - 1;
  const auto bin = static_cast<std::size_t>((table.front() - elevation) * beam_inv_step_);
  std::size_t hi = beam_start_[std::min(bin, beam_start_.size() - 1)];
  while (table[hi] > elevation) ++hi;  // ends at the last beam: elevation ≥ table.back()
  return (table[hi - 1] - elevation) < (elevation - table[hi]) ? static_cast<int>(hi) - 1
                                                               : static_cast<int>(hi);
}

bool RangeProjection::pixel_of(float x, float y, float z, int ring, int* row, int* col) const {
  const auto& c = config_;
  const double r = range_of(x, y, z);
  if (!(r >= c.min_range_m && r <= c.max_range_m)) return false;  // also rejects NaN
  // Column: clockwise from the left edge of the window.
  const double d =
      wrap_turn(c.azimuth_left_rad - std::atan2(static_cast<double>(y), static_cast<double>(x)));
  if (d > window_rad_) return false;
  *col = std::min(c.width - 1, static_cast<int>(d / window_rad_ * c.width));
  // Row
  int rr = 0;
  switch (c.row_mode) {
    case RangeRowMode::kUniformElevation: {
      const double elevation = std::asin(std::clamp(static_cast<double>(z) / r, -1.0, 1.0));
      const double t = (c.fov_up_rad - elevation) / (c.fov_up_rad - c.fov_down_rad);
      rr = static_cast<int>(std::floor(t * c.height));
      break;
    }
    case RangeRowMode::kBeamTable: {
      const double elevation = std::asin(std::clamp(static_cast<double>(z) / r, -1.0, 1.0));
      rr = nearest_beam(elevation) / c.ring_stride;
      break;
    }
    case RangeRowMode::kRingField:
      rr = ring / c.ring_stride;
      break;
  }
  *row = std::clamp(rr, 0, c.height - 1);
  return true;
}

bool RangeProjection::pixel_of_fast(float x, float y, float z, int ring, float azimuth,
                                    float elevation, int* row, int* col) const {
  const auto& c = config_;
  const auto exact = [&] { return pixel_of(x, y, z, ring, row, col); };
  const double r = range_of(x, y, z);
  if (!(r >= c.min_range_m && r <= c.max_range_m)) return false;  // as pixel_of
  if (x == 0.f && y == 0.f) return exact();  // on the axis: atan2's signed zeros decide
  const double d = wrap_turn(c.azimuth_left_rad - static_cast<double>(azimuth));
  if (d < kAngleSlack || d > kTwoPi - kAngleSlack || std::abs(d - window_rad_) < kAngleSlack) {
    return exact();  // at the wrap-around or the window's edge
  }
  if (d > window_rad_) return false;
  const double cols = d / window_rad_ * c.width;
  if (to_integer(cols) < kAngleSlack / window_rad_ * c.width) return exact();
  *col = std::min(c.width - 1, static_cast<int>(cols));
  int rr = 0;
  switch (c.row_mode) {
    case RangeRowMode::kUniformElevation: {
      const double t = (c.fov_up_rad - elevation) / (c.fov_up_rad - c.fov_down_rad);
      if (to_integer(t * c.height) < kAngleSlack / (c.fov_up_rad - c.fov_down_rad) * c.height) {
        return exact();
      }
      rr = static_cast<int>(std::floor(t * c.height));
      break;
    }
    case RangeRowMode::kBeamTable: {
      const int beam = nearest_beam(elevation);  // the nearest switches only at midpoints
      const auto b = static_cast<std::size_t>(beam);
      if ((b > 0 && std::abs(elevation - beam_mid_[b - 1]) < kAngleSlack) ||
          (b < beam_mid_.size() && std::abs(elevation - beam_mid_[b]) < kAngleSlack)) {
        return exact();
      }
      rr = beam / c.ring_stride;
      break;
    }
    case RangeRowMode::kRingField:
      rr = ring / c.ring_stride;
      break;
  }
  *row = std::clamp(rr, 0, c.height - 1);
  return true;
}

void RangeProjection::project(const PointCloud& points_L, RangeImage* out) const {
  const auto& c = config_;
  ensure<InputError>(
      c.row_mode != RangeRowMode::kRingField || points_L.has_ring() || points_L.empty(),
      "range projection: row mode 'ring' needs per-point rings, the scan has none");
  const std::size_t n = points_L.size();
  const std::size_t P = static_cast<std::size_t>(c.height) * static_cast<std::size_t>(c.width);
  out->height = c.height;
  out->width = c.width;
  for (auto* v : {&out->range, &out->x, &out->y, &out->z, &out->intensity}) v->assign(P, 0.f);
  out->point_index.assign(P, -1);
  out->point_row.assign(n, -1);
  out->point_col.assign(n, -1);
  out->point_range.assign(n, 0.f);
  const bool has_i = points_L.has_intensity();
  const bool has_ring = points_L.has_ring();
  constexpr std::size_t kBatch = 256;
  std::array<float, kBatch> azimuth, elevation;
  for (std::size_t i = 0; i < n; ++i) {
    if (i % kBatch == 0) {  // angles of the next batch in vector loops
      fast_angles(points_L.x.data() + i, points_L.y.data() + i, points_L.z.data() + i,
                  std::min(kBatch, n - i), azimuth.data(), elevation.data());
    }
    const float x = points_L.x[i], y = points_L.y[i], z = points_L.z[i];
    const float r = std::sqrt(x * x + y * y + z * z);
    out->point_range[i] = r;
    int row = 0, col = 0;
    if (!pixel_of_fast(x, y, z, has_ring ? points_L.ring[i] : 0, azimuth[i % kBatch],
                       elevation[i % kBatch], &row, &col)) {
      continue;
    }
    out->point_row[i] = row;
    out->point_col[i] = col;
    const std::size_t p = static_cast<std::size_t>(row) * c.width + col;
    // The closest point keeps the pixel (what the sensor would see first).
    if (out->point_index[p] >= 0 && out->range[p] <= r) continue;
    out->point_index[p] = static_cast<std::int32_t>(i);
    out->range[p] = r;
    out->x[p] = x;
    out->y[p] = y;
    out->z[p] = z;
    out->intensity[p] = has_i ? points_L.intensity[i] : 0.f;
  }
}

RangeImage RangeProjection::project(const PointCloud& points_L) const {
  RangeImage out;
  project(points_L, &out);
  return out;
}

RangeProjectionConfig projection_for_lidar(const LidarModel& lidar, int height, int width) {
  lidar.validate();
  RangeProjectionConfig c;
  c.height = height;
  c.width = width;
  c.min_range_m = lidar.min_range_m;
  c.max_range_m = lidar.max_range_m;
  if (lidar.rings() >= height && lidar.rings() % height == 0) {
    c.row_mode = RangeRowMode::kBeamTable;
    c.beam_elevation_rad = lidar.beam_elevation_rad;
    c.ring_stride = lidar.rings() / height;
  } else {
    c.row_mode = RangeRowMode::kUniformElevation;
    const double half_step =
        (lidar.fov_up_rad() - lidar.fov_down_rad()) / std::max(1, lidar.rings() - 1) / 2;
    c.fov_up_rad = lidar.fov_up_rad() + half_step;
    c.fov_down_rad = lidar.fov_down_rad() - half_step;
  }
  return c;
}

void RangeStatisticsAccumulator::add(const RangeImage& image, float intensity_scale) {
  for (std::size_t p = 0; p < image.pixels(); ++p) {
    if (image.point_index[p] < 0) continue;
    const double v[5] = {image.range[p], image.x[p], image.y[p], image.z[p],
                         image.intensity[p] * intensity_scale};
    for (int k = 0; k < 5; ++k) {
      sum_[k] += v[k];
      sum2_[k] += v[k] * v[k];
    }
    ++n_;
  }
  ++scans_;
}

RangeChannelStatistics RangeStatisticsAccumulator::result() const {
  RangeChannelStatistics s;
  s.pixels = n_;
  s.scans = scans_;
  if (n_ == 0) return s;
  for (int k = 0; k < 5; ++k) {
    s.mean[k] = sum_[k] / static_cast<double>(n_);
    s.std[k] = std::sqrt(std::max(0.0, sum2_[k] / static_cast<double>(n_) - s.mean[k] * s.mean[k]));
  }
  return s;
}

}  // namespace semfuse::perception
