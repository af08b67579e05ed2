// Range-image projection and back-projection: geometry against LidarModel's conventions, the
// paper's OS0-128 subsampling, the kNN vote against a naive reference, and the SqueezeSeg KITTI
// range images in ../shared/data.

#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <numbers>
#include <random>

#include "semfuse/core/error.hpp"
#include "semfuse/core/probabilities.hpp"
#include "semfuse/perception/lidar_segmenter.hpp"
#include "semfuse/perception/range_projection.hpp"

namespace semfuse::perception {
namespace {

constexpr double kDeg = std::numbers::pi / 180.0;

PointCloud point_at(double azimuth_rad, double elevation_rad, double range_m) {
  PointCloud c;
  c.push_back(static_cast<float>(range_m * std::cos(elevation_rad) * std::cos(azimuth_rad)),
              static_cast<float>(range_m * std::cos(elevation_rad) * std::sin(azimuth_rad)),
              static_cast<float>(range_m * std::sin(elevation_rad)), 0.5f);
  return c;
}

TEST(RangeProjection, ColumnsFollowTheLidarModelAzimuthConvention) {
  const LidarModel hdl = LidarModel::velodyne_hdl64();
  RangeProjectionConfig cfg = projection_for_lidar(hdl, 64, hdl.columns);
  const RangeProjection proj(cfg);
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> az(-std::numbers::pi, std::numbers::pi);
  for (int i = 0; i < 500; ++i) {
    const double a = az(rng);
    int row = 0, col = 0;
    const PointCloud p = point_at(a, -5 * kDeg, 10.0);
    ASSERT_TRUE(proj.pixel_of(p.x[0], p.y[0], p.z[0], 0, &row, &col));
    const int expected = hdl.column_of(a);
    // float rounding of x, y may move a point that sits on a column edge by one
    EXPECT_LE(std::abs(col - expected) % (hdl.columns - 1), 1) << "azimuth " << a;
  }
}

TEST(RangeProjection, UniformRowsSpanTheFieldOfView) {
  RangeProjectionConfig cfg;  // 64 rows, +3° .. −25°
  cfg.width = 360;
  const RangeProjection proj(cfg);
  int row = 0, col = 0;
  PointCloud top = point_at(0.0, 2.9 * kDeg, 10.0), bottom = point_at(0.0, -24.9 * kDeg, 10.0);
  ASSERT_TRUE(proj.pixel_of(top.x[0], top.y[0], top.z[0], 0, &row, &col));
  EXPECT_EQ(row, 0);
  EXPECT_EQ(col, 180);  // azimuth 0 (straight ahead) is the middle column
  ASSERT_TRUE(proj.pixel_of(bottom.x[0], bottom.y[0], bottom.z[0], 0, &row, &col));
  EXPECT_EQ(row, 63);
  PointCloud mid = point_at(0.0, (3.0 - 28.0 * 10.5 / 64) * kDeg, 10.0);
  ASSERT_TRUE(proj.pixel_of(mid.x[0], mid.y[0], mid.z[0], 0, &row, &col));
  EXPECT_EQ(row, 10);
}

TEST(RangeProjection, Os0SubsamplingPutsTwoBeamsInOneRowAndKeepsTheClosestPoint) {
  const LidarModel os0 = LidarModel::ouster_os0_128();
  const RangeProjectionConfig cfg = projection_for_lidar(os0, 64, 512);
  EXPECT_EQ(cfg.row_mode, RangeRowMode::kBeamTable);
  EXPECT_EQ(cfg.ring_stride, 2);
  const RangeProjection proj(cfg);
  PointCloud cloud;
  for (int ring : {10, 11}) {  // beams 10 and 11 → row 5; 11 is closer
    const PointCloud p = point_at(0.3, os0.beam_elevation_rad[ring], ring == 10 ? 20.0 : 8.0);
    cloud.push_back(p.x[0], p.y[0], p.z[0], 1.f);
  }
  const RangeImage img = proj.project(cloud);
  EXPECT_EQ(img.point_row[0], 5);
  EXPECT_EQ(img.point_row[1], 5);
  EXPECT_EQ(img.point_col[0], img.point_col[1]);
  const std::size_t p = static_cast<std::size_t>(5) * 512 + img.point_col[0];
  EXPECT_EQ(img.point_index[p], 1);  // the closer point owns the pixel
  EXPECT_NEAR(img.range[p], 8.0, 1e-4);
  EXPECT_EQ(img.filled(), 1u);
}

TEST(RangeProjection, PointsOutsideTheWindowOrRangeGetNoPixel) {
  RangeProjectionConfig cfg;
  cfg.azimuth_left_rad = 45 * kDeg;
  cfg.azimuth_right_rad = -45 * kDeg;
  cfg.width = 512;
  cfg.min_range_m = 1.0;
  const RangeProjection proj(cfg);
  PointCloud c;
  for (const auto& [az, r] : std::vector<std::pair<double, double>>{
           {0.0, 10.0}, {90 * kDeg, 10.0}, {180 * kDeg, 10.0}, {10 * kDeg, 0.5}}) {
    const PointCloud p = point_at(az, 0.0, r);
    c.push_back(p.x[0], p.y[0], p.z[0]);
  }
  const RangeImage img = proj.project(c);
  EXPECT_GE(img.point_row[0], 0);
  EXPECT_EQ(img.point_col[0], 256);
  EXPECT_EQ(img.point_row[1], -1);
  EXPECT_EQ(img.point_row[2], -1);
  EXPECT_EQ(img.point_row[3], -1);
}

/// The projection's pixel as first written (double atan2, fmod, asin, bisection of the beam
/// table): the reference of the fast projection, which must give the same pixel for every point.
bool reference_pixel(const RangeProjectionConfig& c, float x, float y, float z, int* row,
                     int* col) {
  const double r = std::sqrt(static_cast<double>(x) * x + static_cast<double>(y) * y +
                             static_cast<double>(z) * z);
  if (!(r >= c.min_range_m && r <= c.max_range_m)) return false;
  const double two_pi = 2 * std::numbers::pi;
  const double window = c.azimuth_left_rad - c.azimuth_right_rad;
  double d = std::fmod(c.azimuth_left_rad - std::atan2(static_cast<double>(y), x), two_pi);
  if (d < 0) d += two_pi;
  if (d > window) return false;
  *col = std::min(c.width - 1, static_cast<int>(d / window * c.width));
  const double e = std::asin(std::clamp(static_cast<double>(z) / r, -1.0, 1.0));
  int rr = 0;
  if (c.row_mode == RangeRowMode::kUniformElevation) {
    rr = static_cast<int>(
        std::floor((c.fov_up_rad - e) / (c.fov_up_rad - c.fov_down_rad) * c.height));
  } else {
    const auto& t = c.beam_elevation_rad;
    const auto it =
        std::lower_bound(t.begin(), t.end(), e, [](double beam, double v) { return beam > v; });
    int beam = 0;
    if (it == t.end()) {
      beam = static_cast<int>(t.size()) - 1;
    } else if (it != t.begin()) {
      const int hi = static_cast<int>(it - t.begin());
      beam = (*(it - 1) - e) < (e - *it) ? hi - 1 : hi;
    }
    rr = beam / c.ring_stride;
  }
  *row = std::clamp(rr, 0, c.height - 1);
  return true;
}

TEST(RangeProjection, FastAnglesGiveTheReferencePixelEvenAtBoundaries) {
  // project() decides most points from approximate angles; every point must still land in the
  // reference pixel: random directions, and points at (and 1e-7..1e-4 rad around) every column
  // boundary, beam midpoint and row boundary, the window's edges, the poles and the axes (signed
  // zeros included).
  const LidarModel os0 = LidarModel::ouster_os0_128();
  const LidarModel hdl = LidarModel::velodyne_hdl64();
  std::vector<RangeProjectionConfig> configs = {projection_for_lidar(os0, 128, 512),
                                                projection_for_lidar(os0, 64, 512),
                                                projection_for_lidar(hdl, 64, 2048)};
  RangeProjectionConfig front;  // a 90° window in front, uniform rows
  front.height = 64;
  front.width = 512;
  front.azimuth_left_rad = 45 * kDeg;
  front.azimuth_right_rad = -45 * kDeg;
  configs.push_back(front);
  RangeProjectionConfig odd = front;  // no column edge at 0 or ±π
  odd.width = 1000;
  odd.azimuth_left_rad = 1.0;
  odd.azimuth_right_rad = -2.0;
  configs.push_back(odd);
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> az(-std::numbers::pi, std::numbers::pi),
      el(-60 * kDeg, 60 * kDeg), range(0.05, 80.0), u(0, 1);
  const std::vector<double> offsets = {0,     1e-7, -1e-7, 1e-6, -1e-6, 3e-6, -3e-6, 1e-5,
                                       -1e-5, 2e-5, -2e-5, 3e-5, -3e-5, 1e-4, -1e-4};
  for (const RangeProjectionConfig& cfg : configs) {
    PointCloud cloud;
    const auto add = [&](double a, double e, double r) {
      const PointCloud p = point_at(a, e, r);
      cloud.push_back(p.x[0], p.y[0], p.z[0]);
    };
    for (int i = 0; i < 100000; ++i) add(az(rng), el(rng), range(rng));
    const double window = cfg.azimuth_left_rad - cfg.azimuth_right_rad;
    for (int k = 0; k <= cfg.width; ++k) {  // column boundaries, window edges included
      for (double o : offsets) add(cfg.azimuth_left_rad - k * window / cfg.width + o, el(rng), 10);
    }
    std::vector<double> row_edges;
    if (cfg.row_mode == RangeRowMode::kBeamTable) {
      const auto& t = cfg.beam_elevation_rad;
      for (std::size_t k = 0; k + 1 < t.size(); ++k) row_edges.push_back(0.5 * (t[k] + t[k + 1]));
      row_edges.insert(row_edges.end(), t.begin(), t.end());
    } else {
      for (int k = 0; k <= cfg.height; ++k) {
        row_edges.push_back(cfg.fov_up_rad - k * (cfg.fov_up_rad - cfg.fov_down_rad) / cfg.height);
      }
    }
    for (double e : row_edges) {
      for (double o : offsets) add(az(rng) * 0.2, e + o, 5 + 30 * u(rng));
    }
    const std::vector<std::array<float, 3>> special = {
        {0, 0, 5},    {0, 0, -5},   {-3, 0, 0},       {-3, -0.f, 0},    {3, 0, 0},
        {0, 3, 0},    {0, -3, 0},   {-3, 1e-30f, 0},  {-3, -1e-30f, 0}, {0, 0, 0},
        {-0.f, 0, 5}, {0, -0.f, 5}, {-0.f, -0.f, -5}, {1e-30f, -0.f, 5}};
    for (const auto& [x, y, z] : special) cloud.push_back(x, y, z);
    const RangeImage img = RangeProjection(cfg).project(cloud);
    std::size_t compared = 0;
    for (std::size_t i = 0; i < cloud.size(); ++i) {
      int row = -1, col = -1;
      if (!reference_pixel(cfg, cloud.x[i], cloud.y[i], cloud.z[i], &row, &col)) row = col = -1;
      ASSERT_EQ(img.point_row[i], row)
          << "point " << i << " (" << cloud.x[i] << ", " << cloud.y[i] << ", " << cloud.z[i] << ")";
      ASSERT_EQ(img.point_col[i], col) << "point " << i;
      compared += row >= 0;
    }
    EXPECT_GT(compared, cloud.size() / 4);
  }
}

TEST(RangeProjection, RejectsUnusableConfigurations) {
  RangeProjectionConfig cfg;
  cfg.fov_up_rad = -0.5;
  cfg.fov_down_rad = 0.1;
  EXPECT_THROW(RangeProjection{cfg}, semfuse::InputError);
  RangeProjectionConfig beams;
  beams.row_mode = RangeRowMode::kBeamTable;
  EXPECT_THROW(RangeProjection{beams}, semfuse::InputError);
}

TEST(RangeStatistics, MeasuresMeanAndStdOfFilledPixels) {
  RangeImage img;
  img.height = 1;
  img.width = 3;
  img.range = {2, 4, 0};
  img.x = {2, 4, 0};
  img.y = {0, 0, 0};
  img.z = {-1, -3, 0};
  img.intensity = {10, 30, 0};
  img.point_index = {0, 1, -1};
  RangeStatisticsAccumulator acc;
  acc.add(img, 0.1f);
  const RangeChannelStatistics s = acc.result();
  EXPECT_EQ(s.pixels, 2u);
  EXPECT_DOUBLE_EQ(s.mean[0], 3.0);
  EXPECT_DOUBLE_EQ(s.std[0], 1.0);
  EXPECT_DOUBLE_EQ(s.mean[3], -2.0);
  EXPECT_NEAR(s.mean[4], 2.0, 1e-6);  // intensity scaled by 0.1
}

// Naive reference of the kNN vote: every window neighbour, full sort, mean of the first k.
void knn_reference(const RangeImage& img, const std::vector<float>& probs, std::size_t C,
                   const LidarSegmenterConfig& cfg, ClassProbabilities* out) {
  const std::size_t n = img.point_row.size();
  out->assign(n, C, 0.f);
  for (std::size_t i = 0; i < n; ++i) {
    if (img.point_row[i] < 0) {
      for (std::size_t c = 0; c < C; ++c) (*out)(i, c) = 1.f / static_cast<float>(C);
      continue;
    }
    std::vector<std::pair<float, std::size_t>> all;
    const int h = cfg.knn_window / 2;
    for (int dr = -h; dr <= h; ++dr) {
      for (int dc = -h; dc <= h; ++dc) {
        const int r = img.point_row[i] + dr;
        const int c = (img.point_col[i] + dc + img.width) % img.width;
        if (r < 0 || r >= img.height) continue;
        const std::size_t p = static_cast<std::size_t>(r) * img.width + c;
        if (img.point_index[p] < 0) continue;
        const float d = std::abs(img.range[p] - img.point_range[i]);
        if (d <= cfg.knn_cutoff_m) all.emplace_back(d, p);
      }
    }
    std::sort(all.begin(), all.end());
    const std::size_t own =
        static_cast<std::size_t>(img.point_row[i]) * img.width + img.point_col[i];
    if (all.empty()) all.emplace_back(0.f, own);
    const std::size_t k = std::min<std::size_t>(all.size(), static_cast<std::size_t>(cfg.knn_k));
    for (std::size_t j = 0; j < k; ++j) {
      for (std::size_t c = 0; c < C; ++c) (*out)(i, c) += probs[all[j].second * C + c] / k;
    }
  }
}

/// `n` points at random directions (full turn, -24°..2° elevation) and ranges 2–40 m.
PointCloud random_scan(int n, std::mt19937& rng) {
  std::uniform_real_distribution<double> az(-std::numbers::pi, std::numbers::pi),
      el(-24 * kDeg, 2 * kDeg), r(2.0, 40.0);
  PointCloud cloud;
  for (int i = 0; i < n; ++i) {
    const PointCloud p = point_at(az(rng), el(rng), r(rng));
    cloud.push_back(p.x[0], p.y[0], p.z[0]);
  }
  return cloud;
}

/// A coarse 16 × 128 range image of `cloud`: many points share a pixel.
RangeImage project_16x128(const PointCloud& cloud) {
  RangeProjectionConfig pc;
  pc.height = 16;
  pc.width = 128;
  return RangeProjection(pc).project(cloud);
}

TEST(BackProjection, KnnVoteMatchesTheNaiveReference) {
  // A random 360° scan: many points per pixel, so many points lose their pixel. Class counts
  // below, at and above the 8-lane blocks (15: the shipped network's taxonomy rows), k from 1 to
  // past the window, windows 1 to 9.
  std::mt19937 rng(11);
  const PointCloud cloud = random_scan(20000, rng);
  const RangeImage img = project_16x128(cloud);
  struct Case {
    std::size_t classes;
    int k, window;
    float cutoff;
  };
  for (const Case& t :
       {Case{4, 5, 5, 3.f}, Case{15, 3, 3, 1.f}, Case{8, 1, 3, 2.f}, Case{16, 7, 7, 3.f},
        Case{13, 9, 9, 5.f}, Case{9, 5, 1, 1.f}, Case{3, 81, 9, 40.f}}) {
    SCOPED_TRACE(testing::Message()
                 << t.classes << " classes, k " << t.k << ", window " << t.window);
    const std::size_t C = t.classes;
    std::vector<float> probs(img.pixels() * C);
    std::uniform_real_distribution<float> u(0.01f, 1.f);
    for (std::size_t p = 0; p < img.pixels(); ++p) {
      float s = 0;
      for (std::size_t c = 0; c < C; ++c) s += probs[p * C + c] = u(rng);
      for (std::size_t c = 0; c < C; ++c) probs[p * C + c] /= s;
    }
    LidarSegmenterConfig cfg;
    cfg.knn_k = t.k;
    cfg.knn_window = t.window;
    cfg.knn_cutoff_m = t.cutoff;
    ClassProbabilities fast, ref;
    back_project(img, probs, C, cfg, &fast);
    knn_reference(img, probs, C, cfg, &ref);
    ASSERT_EQ(fast.rows(), cloud.size());
    for (std::size_t i = 0; i < fast.rows(); ++i) {
      for (std::size_t c = 0; c < C; ++c) ASSERT_NEAR(fast(i, c), ref(i, c), 1e-5f) << i;
    }
    EXPECT_TRUE(check_probabilities(fast.data(), fast.rows(), C).ok());
  }
}

TEST(BackProjection, EqualRangesKeepTheWindowOrder) {
  // Four neighbours at the same range difference and k = 3: the first three in row-major window
  // order win, also across the wrap-around (column 0's left neighbour is the last column), not
  // the three of lowest pixel index.
  RangeImage img;
  img.height = 3;
  img.width = 4;
  img.range.assign(12, 0.f);
  img.x = img.y = img.z = img.intensity = img.range;
  img.point_index.assign(12, -1);
  for (const int p : {3, 1, 8, 11}) {  // (0,3) (0,1) (2,0) (2,3): 1 m from the point at (1,0)
    img.point_index[p] = p;
    img.range[p] = 11.f;
  }
  img.point_index[4] = 0;
  img.range[4] = 13.f;  // the point's own pixel: 3 m away, beyond the 2 m cutoff
  img.point_row = {1};
  img.point_col = {0};
  img.point_range = {10.f};
  const std::size_t C = 12;  // one-hot rows: the class is the pixel
  std::vector<float> probs(12 * C, 0.f);
  for (std::size_t p = 0; p < 12; ++p) probs[p * C + p] = 1.f;
  LidarSegmenterConfig cfg;
  cfg.knn_k = 3;
  cfg.knn_window = 3;
  cfg.knn_cutoff_m = 2.f;
  ClassProbabilities out;
  back_project(img, probs, C, cfg, &out);
  // Window order: row 0 columns 3, 0, 1, then row 2 columns 3, 0, 1 → pixels 3, 1, 11.
  EXPECT_FLOAT_EQ(out(0, 3), 1.f / 3);
  EXPECT_FLOAT_EQ(out(0, 1), 1.f / 3);
  EXPECT_FLOAT_EQ(out(0, 11), 1.f / 3);
  EXPECT_FLOAT_EQ(out(0, 8), 0.f);
}

TEST(BackProjection, FilledPixelSoftmaxMatchesThePerPixelSoftmax) {
  // Planar logits (C × H·W) on a partly filled image: every filled pixel gets softmax(logits),
  // computed in planar vector loops; "probabilities" scores are copied as they are.
  std::mt19937 rng(5);
  const RangeImage img = project_16x128(random_scan(900, rng));
  ASSERT_GT(img.filled(), 100u);
  ASSERT_LT(img.filled(), img.pixels());
  const std::size_t C = 13, P = img.pixels();
  std::vector<float> logits(C * P);
  std::uniform_real_distribution<float> u(-20.f, 20.f);
  for (float& v : logits) v = u(rng);
  std::vector<float> probs, copied;
  filled_pixel_probabilities(img, logits.data(), C, false, &probs);
  filled_pixel_probabilities(img, logits.data(), C, true, &copied);
  ASSERT_EQ(probs.size(), P * C);
  for (std::size_t p = 0; p < P; ++p) {
    if (img.point_index[p] < 0) continue;
    std::vector<float> ref(C);
    for (std::size_t c = 0; c < C; ++c) ref[c] = logits[c * P + p];
    softmax(ref.data(), C);
    for (std::size_t c = 0; c < C; ++c) {
      ASSERT_NEAR(probs[p * C + c], ref[c], 1e-6f) << p;
      ASSERT_EQ(copied[p * C + c], logits[c * P + p]) << p;
    }
  }
}

TEST(BackProjection, APointThatLostItsPixelTakesTheClassOfNeighboursAtItsDepth) {
  // Row of 5 pixels: a wall at 20 m (class 1) with a pole at 5 m in the middle pixel (class 0).
  RangeImage img;
  img.height = 1;
  img.width = 5;
  img.range = {20, 20, 5, 20, 20};
  img.x = img.y = img.z = img.intensity = std::vector<float>(5, 0.f);
  img.point_index = {0, 1, 2, 3, 4};
  img.point_row = {0, 0, 0, 0, 0, 0};  // point 5: behind the pole, same pixel as point 2
  img.point_col = {0, 1, 2, 3, 4, 2};
  img.point_range = {20, 20, 5, 20, 20, 20.2f};
  std::vector<float> probs = {0, 1, 0, 1, 1, 0, 0, 1, 0, 1};
  LidarSegmenterConfig cfg;
  cfg.knn_k = 3;
  cfg.knn_window = 5;
  cfg.knn_cutoff_m = 1.f;
  ClassProbabilities out;
  back_project(img, probs, 2, cfg, &out);
  EXPECT_GT(out(5, 1), 0.99f);  // wall, not pole
  EXPECT_GT(out(2, 0), 0.99f);  // the pole point itself stays pole
  cfg.back_projection = BackProjection::kNearestPixel;
  back_project(img, probs, 2, cfg, &out);
  EXPECT_GT(out(5, 0), 0.99f);  // nearest-pixel mode copies the occluder
}

// --- SqueezeSeg KITTI range images (../shared/data) -------------------------------------------

struct Npy {
  std::vector<std::size_t> shape;
  std::vector<float> data;
};

Npy read_npy_f32(const std::filesystem::path& p) {
  std::ifstream in(p, std::ios::binary);
  char magic[8];
  in.read(magic, 8);
  std::uint16_t header_len = 0;
  in.read(reinterpret_cast<char*>(&header_len), 2);
  std::string header(header_len, ' ');
  in.read(header.data(), header_len);
  EXPECT_NE(header.find("'<f4'"), std::string::npos) << header;
  EXPECT_NE(header.find("'fortran_order': False"), std::string::npos) << header;
  Npy npy;
  const auto open = header.find('(', header.find("shape")), close = header.find(')', open);
  std::string dims = header.substr(open + 1, close - open - 1);
  std::size_t total = 1, pos = 0;
  while (pos < dims.size()) {
    const auto comma = dims.find(',', pos);
    const std::string d =
        dims.substr(pos, comma == std::string::npos ? std::string::npos : comma - pos);
    if (d.find_first_of("0123456789") != std::string::npos) {
      npy.shape.push_back(std::stoul(d));
      total *= npy.shape.back();
    }
    if (comma == std::string::npos) break;
    pos = comma + 1;
  }
  npy.data.resize(total);
  in.read(reinterpret_cast<char*>(npy.data.data()), static_cast<std::streamsize>(total * 4));
  EXPECT_TRUE(in.good()) << p;
  return npy;
}

// SqueezeSeg's samples are 64×512 images of the front 90° of KITTI-raw HDL-64 scans, channels
// [x, y, z, intensity, range, label], one row per laser. We re-project the points they hold with
// the Velodyne preset (beam table, front window +45°..−45°) and compare pixels.
// Tolerance: the column must match exactly for ≥ 97 % of the points (azimuth is exact up to float
// rounding at column edges; measured: 100 %). Rows: SqueezeSeg's row is the laser index, which
// follows the per-laser calibration; the preset's nominal table (+2° .. −24.33°, steps 1/3° and
// 1/2°) sits 0.3–0.7° below the measured per-row median elevations (+2.3° .. −23.6°, steps
// 0.23–0.63°), so most points land one row above or below SqueezeSeg's and some two. Required:
// row within ±1 for ≥ 70 % (measured 75–78 %), within ±2 for ≥ 97 % (measured 100 %), mean
// |Δrow| ≤ 1.3 (measured 1.12–1.17). A per-laser calibrated table would make rows exact; the
// preset is what a user without calibration gets.
TEST(RangeProjection, ReproducesSqueezeSegKittiRangeImages) {
  const std::filesystem::path dir =
      std::filesystem::path(SEMFUSE_TEST_DATA_DIR) / "squeezeseg_kitti_range_samples";
  if (!std::filesystem::exists(dir)) GTEST_SKIP() << "shared data not found: " << dir;
  RangeProjectionConfig cfg = projection_for_lidar(LidarModel::velodyne_hdl64(), 64, 512);
  cfg.azimuth_left_rad = 45 * kDeg;
  cfg.azimuth_right_rad = -45 * kDeg;
  cfg.min_range_m = 0.0;
  const RangeProjection proj(cfg);
  int files = 0;
  for (const auto& e : std::filesystem::directory_iterator(dir)) {
    if (e.path().extension() != ".npy") continue;
    const Npy npy = read_npy_f32(e.path());
    ASSERT_EQ(npy.shape, (std::vector<std::size_t>{64, 512, 6}));
    std::size_t n = 0, col_exact = 0, row1 = 0, row2 = 0;
    double abs_drow = 0;
    for (int r = 0; r < 64; ++r) {
      for (int c = 0; c < 512; ++c) {
        const float* v = npy.data.data() + (static_cast<std::size_t>(r) * 512 + c) * 6;
        if (v[4] <= 0.f) continue;
        int row = 0, col = 0;
        ++n;
        if (!proj.pixel_of(v[0], v[1], v[2], 0, &row, &col)) continue;
        col_exact += col == c;
        row1 += std::abs(row - r) <= 1;
        row2 += std::abs(row - r) <= 2;
        abs_drow += std::abs(row - r);
      }
    }
    ASSERT_GT(n, 20000u);
    const double fc = static_cast<double>(col_exact) / n, f1 = static_cast<double>(row1) / n,
                 f2 = static_cast<double>(row2) / n;
    std::printf("%s: %zu points, column exact %.3f, row ±1 %.3f, row ±2 %.3f, mean |drow| %.2f\n",
                e.path().filename().c_str(), n, fc, f1, f2, abs_drow / n);
    EXPECT_GE(fc, 0.97) << e.path();
    EXPECT_GE(f1, 0.70) << e.path();
    EXPECT_LE(abs_drow / n, 1.3) << e.path();
    EXPECT_GE(f2, 0.97) << e.path();
    ++files;
  }
  EXPECT_EQ(files, 4);
}

}  // namespace
}  // namespace semfuse::perception
