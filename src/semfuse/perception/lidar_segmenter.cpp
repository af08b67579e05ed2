#include "semfuse/perception/lidar_segmenter.hpp"

#include <algorithm>
#include <array>
#include <bit>
#include <cmath>
#include <cstdint>
#include <limits>
#include <span>

#include "semfuse/core/error.hpp"
#include "semfuse/perception/mininet_input.hpp"
#include "semfuse/perception/planar_softmax.hpp"

namespace semfuse::perception {

void make_range_blob(const RangeImage& image, const LidarSegmenterConfig& config, cv::Mat* blob) {
  const int sizes[4] = {1, 5, image.height, image.width};
  blob->create(4, sizes, CV_32F);
  const std::size_t P = image.pixels();
  float* out = blob->ptr<float>();
  const std::vector<float>* channels[5] = {&image.range, &image.x, &image.y, &image.z,
                                           &image.intensity};
  for (int k = 0; k < 5; ++k) {
    const float scale = k == 4 ? config.intensity_scale : 1.f;
    const float inv_std = 1.f / config.std[k];
    const float mean = config.mean[k];
    const std::vector<float>& src = *channels[k];
    float* dst = out + static_cast<std::size_t>(k) * P;
    for (std::size_t p = 0; p < P; ++p) {
      dst[p] = image.point_index[p] >= 0 ? (src[p] * scale - mean) * inv_std : 0.f;
    }
  }
}

namespace {

/// A window pixel's sort key: its range difference to the point (a non-negative float's bits
/// order like the float) above its position in the window (row-major), so that equal distances
/// keep the window order; pixels that are empty or beyond the cutoff never win.
inline std::uint64_t knn_key(float dist, std::uint32_t position) {
  return (static_cast<std::uint64_t>(std::bit_cast<std::uint32_t>(dist)) << 32) | position;
}
constexpr std::uint64_t kNoCandidate = std::numeric_limits<std::uint64_t>::max();

/// The window around a point, read without branches on its pixels (they are unpredictable:
/// sky, edges): keys (knn_key or kNoCandidate) and pixels by window position.
struct WindowKeys {
  std::size_t candidates = 0;  ///< pixels within the cutoff
  std::size_t count = 0;       ///< window pixels read (keys written)
};
WindowKeys knn_window_keys(const RangeImage& image, const LidarSegmenterConfig& config,
                           std::size_t i, std::span<const int> cols, std::uint64_t* keys,
                           std::uint32_t* pixels) {
  const int half = config.knn_window / 2;
  const int row = image.point_row[i];
  const float r = image.point_range[i], cutoff = config.knn_cutoff_m;
  const float* range = image.range.data();
  const std::int32_t* index = image.point_index.data();
  std::uint32_t q = 0;
  std::size_t n = 0;
  const int r0 = std::max(0, row - half), r1 = std::min(image.height - 1, row + half);
  for (int rr = r0; rr <= r1; ++rr) {
    const auto base = static_cast<std::uint32_t>(rr) * static_cast<std::uint32_t>(image.width);
    for (const int cc : cols) {
      const std::uint32_t p = base + static_cast<std::uint32_t>(cc);
      const float d = std::abs(range[p] - r);
      const bool ok = (index[p] >= 0) & (d <= cutoff);
      keys[q] = ok ? knn_key(d, q) : kNoCandidate;
      pixels[q++] = p;
      n += static_cast<std::size_t>(ok);
    }
  }
  return {n, q};
}

/// The K smallest of `keys` in order: a branch-free insertion into K registers (smallest_keys_any:
/// K ≤ 5; larger k sorts the window).
template <std::size_t K>
void smallest_keys(const std::uint64_t* keys, std::size_t count, std::uint64_t* best) {
  std::array<std::uint64_t, K> m;
  m.fill(kNoCandidate);
  for (std::size_t a = 0; a < count; ++a) {
    std::uint64_t x = keys[a];
    for (std::size_t j = 0; j < K; ++j) {
      const std::uint64_t lo = std::min(m[j], x);
      x = std::max(m[j], x);
      m[j] = lo;
    }
  }
  std::copy(m.begin(), m.end(), best);
}

void smallest_keys_any(std::size_t k, std::uint64_t* keys, std::size_t count, std::uint64_t* best) {
  switch (k) {
    case 1:
      return smallest_keys<1>(keys, count, best);
    case 2:
      return smallest_keys<2>(keys, count, best);
    case 3:
      return smallest_keys<3>(keys, count, best);
    case 4:
      return smallest_keys<4>(keys, count, best);
    case 5:
      return smallest_keys<5>(keys, count, best);
    default:
      std::sort(keys, keys + count);
      std::copy_n(keys, std::min(k, count), best);
  }
}

/// Mean of the k filled pixels of the knn_window × knn_window window around the point's pixel
/// whose range is closest to the point's own range (within the cutoff; ties: row-major window
/// order; columns wrap around for a full turn); the own pixel when none is within the cutoff.
/// `cols` holds the window's column indices for the point's column (wrapped).
void knn_vote(const RangeImage& image, const std::vector<float>& pixel_probs, std::size_t classes,
              const LidarSegmenterConfig& config, std::size_t i, std::span<const int> cols,
              float* out) {
  std::array<std::uint64_t, 81> keys, best;
  std::array<std::uint32_t, 81> pixels;
  const auto [n, count] = knn_window_keys(image, config, i, cols, keys.data(), pixels.data());
  if (n == 0) {
    const std::size_t own =
        static_cast<std::size_t>(image.point_row[i]) * image.width + image.point_col[i];
    std::copy_n(pixel_probs.data() + own * classes, classes, out);
    return;
  }
  const std::size_t k = std::min(n, static_cast<std::size_t>(config.knn_k));
  smallest_keys_any(k, keys.data(), count, best.data());
  const float inv = 1.f / static_cast<float>(k);
  const auto row_of = [&](std::size_t j) {
    return pixel_probs.data() +
           static_cast<std::size_t>(pixels[static_cast<std::uint32_t>(best[j])]) * classes;
  };
  if (classes < 8) {
    std::array<float, 8> acc{};
    for (std::size_t j = 0; j < k; ++j) {
      for (std::size_t c = 0; c < classes; ++c) acc[c] += row_of(j)[c];
    }
    for (std::size_t c = 0; c < classes; ++c) out[c] = acc[c] * inv;
    return;
  }
  // Blocks of 8 classes (vector adds); the last block ends at the last class and may overlap the
  // one before: overlapping lanes get the same sums in the same order, so they agree.
  for (std::size_t c0 = 0; c0 < classes; c0 += 8) {
    const std::size_t b = std::min(c0, classes - 8);
    std::array<float, 8> acc{};
    for (std::size_t j = 0; j < k; ++j) {
      const float* v = row_of(j) + b;
      for (std::size_t c = 0; c < 8; ++c) acc[c] += v[c];
    }
    for (std::size_t c = 0; c < 8; ++c) out[b + c] = acc[c] * inv;
  }
}

/// The window's column indices around `col` (wrapped around a full turn; none outside a
/// one-column image); returns how many.
std::size_t window_columns(int col, int half, int width, int* cols) {
  std::size_t n = 0;
  for (int dc = -half; dc <= half; ++dc) {
    int cc = col + dc;
    if (cc < 0 || cc >= width) {
      if (width < 2) continue;
      cc = (cc % width + width) % width;
    }
    cols[n++] = cc;
  }
  return n;
}

}  // namespace

void back_project(const RangeImage& image, const std::vector<float>& pixel_probs,
                  std::size_t classes, const LidarSegmenterConfig& config,
                  ClassProbabilities* point_probs) {
  const std::size_t n = image.point_row.size();
  point_probs->resize(n, classes);
  const float uniform = 1.f / static_cast<float>(classes);
  ensure(config.knn_window >= 1 && config.knn_window <= 9 && config.knn_window % 2 == 1 &&
             config.knn_k >= 1,
         "kNN back-projection: knn_window {} must be odd in 1..9 and knn_k {} positive",
         config.knn_window, config.knn_k);
  ensure(classes >= 1, "back-projection: no classes");
  ensure(image.pixels() <= std::numeric_limits<std::uint32_t>::max(),
         "kNN back-projection: {} pixels are too many", image.pixels());
  const int half = config.knn_window / 2;
  std::array<int, 9> cols{};
  int cols_for = -1;  // the column `cols` was built for (consecutive points often share one)
  std::size_t ncols = 0;
  for (std::size_t i = 0; i < n; ++i) {
    float* out = point_probs->row(i);
    const int row = image.point_row[i], col = image.point_col[i];
    if (row < 0) {
      std::fill(out, out + classes, uniform);
    } else if (config.back_projection == BackProjection::kNearestPixel) {
      const std::size_t own = static_cast<std::size_t>(row) * image.width + col;
      std::copy_n(pixel_probs.data() + own * classes, classes, out);
    } else {
      if (col != cols_for) {
        ncols = window_columns(col, half, image.width, cols.data());
        cols_for = col;
      }
      knn_vote(image, pixel_probs, classes, config, i, {cols.data(), ncols}, out);
    }
  }
}

void filled_pixel_probabilities(const RangeImage& image, const float* scores, std::size_t classes,
                                bool scores_are_probabilities, std::vector<float>* pixel_probs,
                                const LabelMapping* mapping) {
  const std::size_t P = image.pixels();
  const std::size_t T = mapping != nullptr ? mapping->taxonomy_size() : classes;
  if (mapping != nullptr) {
    ensure(mapping->native_size() == classes && mapping->maps_every_class(),
           "a pixel mapping must map each of the {} native classes ({} given, total: {})", classes,
           mapping->native_size(), mapping->maps_every_class());
  }
  pixel_probs->resize(P * T);
  std::vector<std::uint32_t> filled;
  filled.reserve(P);
  for (std::size_t p = 0; p < P; ++p) {
    if (image.point_index[p] >= 0) filled.push_back(static_cast<std::uint32_t>(p));
  }
  const std::size_t F = filled.size();
  // Planar over the filled pixels (C rows of F), so that max, exp and sums run as vector loops.
  std::vector<float> planes(classes * F), inv(F), bad(F);
  for (std::size_t c = 0; c < classes; ++c) {
    const float* src = scores + c * P;
    float* dst = planes.data() + c * F;
    for (std::size_t j = 0; j < F; ++j) dst[j] = src[filled[j]];
  }
  softmax_planes(planes.data(), F, F, classes, !scores_are_probabilities, inv.data(), bad.data());
  float* out = pixel_probs->data();
  const float uniform = 1.f / static_cast<float>(T);
  for (std::size_t j = 0; j < F; ++j) {
    float* dst = out + static_cast<std::size_t>(filled[j]) * T;
    if (bad[j] != 0.f) {  // a NaN / infinite score: unknown
      std::fill(dst, dst + T, uniform);
      continue;
    }
    const float s = scores_are_probabilities ? 1.f : inv[j];  // probabilities stay as given
    if (mapping == nullptr) {
      for (std::size_t c = 0; c < classes; ++c) dst[c] = planes[c * F + j] * s;
    } else {
      std::fill(dst, dst + T, 0.f);
      for (std::size_t c = 0; c < classes; ++c) dst[*mapping->target(c)] += planes[c * F + j] * s;
    }
  }
}

LidarSegmenter::LidarSegmenter(LidarSegmenterConfig config)
    : config_(std::move(config)), projection_(config_.projection) {
  const std::string& m = config_.files.manifest;
  ensure<InputError>(
      config_.mapping.native_size() == config_.native_names.size() && !config_.native_names.empty(),
      "{}: label mapping has {} native classes but the model declares {}", m,
      config_.mapping.native_size(), config_.native_names.size());
  ensure<InputError>(config_.knn_window >= 1 && config_.knn_window % 2 == 1,
                     "{}: knn_window = {} must be odd and positive", m, config_.knn_window);
  backend_ = std::make_unique<InferenceBackend>(config_.files);
  if (config_.check_on_load) {
    image_ = projection_.project(PointCloud{});
    const cv::Mat& o = run_network();
    const auto& pc = config_.projection;
    ensure<InputError>(o.dims == 4 && o.size[1] == static_cast<int>(config_.native_names.size()) &&
                           o.size[2] == pc.height && o.size[3] == pc.width,
                       "{}: for a {}x{} range image the network must give 1x{}x{}x{} class "
                       "scores, it gives {} (check 'input' and 'classes')",
                       backend_->describe(), pc.height, pc.width, config_.native_names.size(),
                       pc.height, pc.width, shape_string(o));
  }
}

const cv::Mat& LidarSegmenter::run_network() {
  if (config_.input_encoding == LidarInputEncoding::kMiniNet11) {
    make_mininet_blobs(image_, {config_.mean, config_.std, config_.intensity_scale}, &blob_,
                       &points_blob_);
    return backend_->forward({{"proj", &blob_}, {"points", &points_blob_}}).front();
  }
  make_range_blob(image_, config_, &blob_);
  return backend_->forward(blob_).front();
}

ClassProbabilities LidarSegmenter::segment(const PointCloud& points_L) {
  // Spherical projection (closest point per pixel)
  projection_.project(points_L, &image_);
  // Normalised input (5 channels, or 3D-MiniNet's 11-channel windows), network
  const cv::Mat& o = run_network();
  const std::size_t C = config_.native_names.size();
  ensure<InputError>(o.dims == 4 && o.size[1] == static_cast<int>(C) &&
                         o.size[2] == image_.height && o.size[3] == image_.width,
                     "{}: output {} does not match 1x{}x{}x{}", backend_->describe(),
                     shape_string(o), C, image_.height, image_.width);
  // Per-pixel softmax of the filled pixels (the only ones back-projection reads). When every
  // native class has a taxonomy class, mapping (a sum of rows) commutes with the back-projection's
  // means and softmax rows need no normalisation: the pixels are mapped first (fewer rows than
  // points, no second pass). Otherwise back-projection, then LabelMapping::apply.
  const bool map_pixels = config_.mapping.maps_every_class() && !config_.outputs_are_probabilities;
  filled_pixel_probabilities(image_, o.ptr<float>(), C, config_.outputs_are_probabilities,
                             &pixel_probs_, map_pixels ? &config_.mapping : nullptr);
  ClassProbabilities out;
  if (map_pixels) {
    back_project(image_, pixel_probs_, config_.mapping.taxonomy_size(), config_, &out);
  } else {
    ClassProbabilities native;
    back_project(image_, pixel_probs_, C, config_, &native);
    out = config_.mapping.apply(native);
  }
  // Points without a pixel (outside the window or range limits) are unknown: uniform over the
  // taxonomy, so that fusion lets any other source decide.
  const float uniform = 1.f / static_cast<float>(out.classes());
  for (std::size_t i = 0; i < out.rows(); ++i) {
    if (image_.point_row[i] < 0) std::fill(out.row(i), out.row(i) + out.classes(), uniform);
  }
  return out;
}

}  // namespace semfuse::perception
