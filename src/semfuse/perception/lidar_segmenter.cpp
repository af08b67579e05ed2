#include "semfuse/perception/lidar_segmenter.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include "semfuse/core/error.hpp"
#include "semfuse/perception/mininet_input.hpp"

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

void back_project(const RangeImage& image, const std::vector<float>& pixel_probs,
                  std::size_t classes, const LidarSegmenterConfig& config,
                  ClassProbabilities* point_probs) {
  const std::size_t n = image.point_row.size();
  point_probs->resize(n, classes);
  const float uniform = 1.f / static_cast<float>(classes);
  const int half = config.knn_window / 2;
  const int k_max = std::max(1, config.knn_k);
  struct Candidate {
    float dist;
    std::size_t pixel;
  };
  std::vector<Candidate> cand;
  cand.reserve(static_cast<std::size_t>(config.knn_window * config.knn_window));
  for (std::size_t i = 0; i < n; ++i) {
    float* out = point_probs->row(i);
    const int row = image.point_row[i], col = image.point_col[i];
    if (row < 0) {
      std::fill(out, out + classes, uniform);
      continue;
    }
    const std::size_t own = static_cast<std::size_t>(row) * image.width + col;
    if (config.back_projection == BackProjection::kNearestPixel) {
      std::copy_n(pixel_probs.data() + own * classes, classes, out);
      continue;
    }
    // kNN in range within the window (columns wrap around for a full turn).
    cand.clear();
    const float r = image.point_range[i];
    for (int dr = -half; dr <= half; ++dr) {
      const int rr = row + dr;
      if (rr < 0 || rr >= image.height) continue;
      for (int dc = -half; dc <= half; ++dc) {
        int cc = col + dc;
        if (cc < 0 || cc >= image.width) {
          if (image.width < 2) continue;
          cc = (cc + image.width) % image.width;
        }
        const std::size_t p = static_cast<std::size_t>(rr) * image.width + cc;
        if (image.point_index[p] < 0) continue;
        const float d = std::abs(image.range[p] - r);
        if (d <= config.knn_cutoff_m) cand.push_back({d, p});
      }
    }
    if (cand.empty()) {  // no neighbour at this depth: the own pixel is the best guess
      std::copy_n(pixel_probs.data() + own * classes, classes, out);
      continue;
    }
    const std::size_t k = std::min(cand.size(), static_cast<std::size_t>(k_max));
    std::partial_sort(cand.begin(), cand.begin() + static_cast<std::ptrdiff_t>(k), cand.end(),
                      [](const Candidate& a, const Candidate& b) { return a.dist < b.dist; });
    std::fill(out, out + classes, 0.f);
    for (std::size_t j = 0; j < k; ++j) {
      const float* p = pixel_probs.data() + cand[j].pixel * classes;
      for (std::size_t c = 0; c < classes; ++c) out[c] += p[c];
    }
    const float inv = 1.f / static_cast<float>(k);
    for (std::size_t c = 0; c < classes; ++c) out[c] *= inv;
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
  // Per-pixel softmax (planar → interleaved)
  const std::size_t P = image_.pixels();
  pixel_probs_.resize(P * C);
  const float* L = o.ptr<float>();
  for (std::size_t p = 0; p < P; ++p) {
    float* dst = pixel_probs_.data() + p * C;
    for (std::size_t c = 0; c < C; ++c) dst[c] = L[c * P + p];
    if (!config_.outputs_are_probabilities) softmax(dst, C);
  }
  // Back-projection to every point, then into the taxonomy
  ClassProbabilities native;
  back_project(image_, pixel_probs_, C, config_, &native);
  ClassProbabilities out = config_.mapping.apply(native);
  // Points without a pixel (outside the window or range limits) are unknown: uniform over the
  // taxonomy, so that fusion lets any other source decide.
  const float uniform = 1.f / static_cast<float>(out.classes());
  for (std::size_t i = 0; i < out.rows(); ++i) {
    if (image_.point_row[i] < 0) std::fill(out.row(i), out.row(i) + out.classes(), uniform);
  }
  return out;
}

}  // namespace semfuse::perception
