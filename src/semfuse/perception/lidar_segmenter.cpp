#include "semfuse/perception/lidar_segmenter.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>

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

/// The k nearest candidates in range, kept sorted by insertion (k is small: 5 by default).
class NearestK {
 public:
  explicit NearestK(std::size_t k) : k_(k) {}
  void clear() { n_ = 0; }
  void offer(float dist, std::size_t pixel) {
    if (n_ == k_ && dist >= best_[n_ - 1].dist) return;
    std::size_t i = n_ < k_ ? n_++ : n_ - 1;
    for (; i > 0 && best_[i - 1].dist > dist; --i) best_[i] = best_[i - 1];
    best_[i] = {dist, pixel};
  }
  [[nodiscard]] std::size_t size() const { return n_; }
  [[nodiscard]] std::size_t pixel(std::size_t j) const { return best_[j].pixel; }

 private:
  struct Candidate {
    float dist;
    std::size_t pixel;
  };
  std::size_t k_, n_ = 0;
  std::array<Candidate, 81> best_{};  // knn_k is at most 81 (manifest range)
};

/// Mean of the k nearest filled pixels in range within the window around the point's pixel
/// (columns wrap around for a full turn); the own pixel when none is within the cutoff.
void knn_vote(const RangeImage& image, const std::vector<float>& pixel_probs, std::size_t classes,
              const LidarSegmenterConfig& config, std::size_t i, NearestK& near, float* out) {
  const int half = config.knn_window / 2;
  const int row = image.point_row[i], col = image.point_col[i];
  const float r = image.point_range[i];
  near.clear();
  for (int rr = std::max(0, row - half); rr <= std::min(image.height - 1, row + half); ++rr) {
    const std::size_t base = static_cast<std::size_t>(rr) * image.width;
    for (int dc = -half; dc <= half; ++dc) {
      int cc = col + dc;
      if (cc < 0 || cc >= image.width) {
        if (image.width < 2) continue;
        cc = (cc + image.width) % image.width;
      }
      const std::size_t p = base + static_cast<std::size_t>(cc);
      if (image.point_index[p] < 0) continue;
      const float d = std::abs(image.range[p] - r);
      if (d <= config.knn_cutoff_m) near.offer(d, p);
    }
  }
  if (near.size() == 0) {
    const std::size_t own = static_cast<std::size_t>(row) * image.width + col;
    std::copy_n(pixel_probs.data() + own * classes, classes, out);
    return;
  }
  std::fill(out, out + classes, 0.f);
  for (std::size_t j = 0; j < near.size(); ++j) {
    const float* p = pixel_probs.data() + near.pixel(j) * classes;
    for (std::size_t c = 0; c < classes; ++c) out[c] += p[c];
  }
  const float inv = 1.f / static_cast<float>(near.size());
  for (std::size_t c = 0; c < classes; ++c) out[c] *= inv;
}

}  // namespace

void back_project(const RangeImage& image, const std::vector<float>& pixel_probs,
                  std::size_t classes, const LidarSegmenterConfig& config,
                  ClassProbabilities* point_probs) {
  const std::size_t n = image.point_row.size();
  point_probs->resize(n, classes);
  const float uniform = 1.f / static_cast<float>(classes);
  NearestK near(static_cast<std::size_t>(std::clamp(config.knn_k, 1, 81)));
  for (std::size_t i = 0; i < n; ++i) {
    float* out = point_probs->row(i);
    const int row = image.point_row[i], col = image.point_col[i];
    if (row < 0) {
      std::fill(out, out + classes, uniform);
    } else if (config.back_projection == BackProjection::kNearestPixel) {
      const std::size_t own = static_cast<std::size_t>(row) * image.width + col;
      std::copy_n(pixel_probs.data() + own * classes, classes, out);
    } else {
      knn_vote(image, pixel_probs, classes, config, i, near, out);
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
