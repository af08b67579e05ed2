#include "semfuse/fusion/image_fusion.hpp"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <cmath>
#include <limits>

#include "semfuse/core/error.hpp"
#include "semfuse/core/fork_join_edges.hpp"
#include "semfuse/fusion/depth_cluster.hpp"
#include "semfuse/fusion/detection_weight.hpp"
#include "semfuse/fusion/simd/image_kernels.hpp"

namespace semfuse::fusion {

const char* to_string(TemporalReset reset) {
  switch (reset) {
    case TemporalReset::kNone:
      return "none";
    case TemporalReset::kFirstFrame:
      return "first frame";
    case TemporalReset::kTimeJump:
      return "time jump";
    case TemporalReset::kNonMonotonic:
      return "non-monotonic stamp";
    case TemporalReset::kResolutionChange:
      return "resolution change";
    case TemporalReset::kNoPose:
      return "no pose";
  }
  return "unknown";
}

namespace {

using simd::CameraF;
using simd::RigidF;

/// Scratch of one row block (one per thread, reused across frames).
struct RowScratch {
  std::vector<float, simd::AlignedAllocator<float>> det_add;  ///< W × stride, eq. 5 terms
  std::vector<float> det_scale;                               ///< W, eq. 5 scale
  std::vector<std::int32_t> src;    ///< previous-frame pixel index per pixel (−1: none)
  std::vector<float> z_pred;        ///< depth predicted in the previous frame (0: at infinity)
  std::vector<float> tu, tv;        ///< thermal pixel per pixel (NaN: none)
  std::vector<int> selected;        ///< pixels of the row inside the thermal boxes' bounds
  std::vector<std::uint8_t> flags;  ///< bit 0: RGB box applied, bit 1: thermal box applied
  std::vector<float> out;           ///< the row's float output before it is streamed out
  ImageFusionCounters counters;
};

/// Depths [lo, hi] (m) that take a box's detection: all of them, or its foreground cluster.
struct DepthRange {
  float lo = -std::numeric_limits<float>::infinity();
  float hi = std::numeric_limits<float>::infinity();
  [[nodiscard]] bool contains(float z) const { return z >= lo && z <= hi; }
};

/// An RGB box prepared for the separable Gaussian of eq. 5 at the fused image's resolution.
struct PreparedBox {
  Detection det;
  int u0 = 0, u1 = 0;  ///< columns whose centre lies in the box, [u0, u1)
  std::size_t wu = 0;  ///< offset of exp(−½ du²) for columns u0..u1 in the shared table
  DepthRange depths;   ///< foreground_clustering: the box's foreground

  /// Whether a fused row whose centre lies at camera row `vc` (row_centre) is in the box.
  [[nodiscard]] bool covers_row(float vc) const { return vc >= det.box.y0 && vc < det.box.y1; }
};

/// Centre of fused row v in camera rows (`box_sy` camera rows per fused row).
inline float row_centre(int v, float box_sy) { return (v + 0.5f) * box_sy - 0.5f; }

/// What fuse() derives from one frame's input before the per-row pass.
struct FramePlan {
  const ProbabilityImage* probs = nullptr;
  int W = 0, H = 0;  ///< the probability image's size (the fused image's)
  std::size_t n = 0;
  PinholeCamera cam;               ///< the RGB camera at that size
  const cv::Mat* depth = nullptr;  ///< null: no (usable) depth
  bool has_depth = false;
  bool depth_at_probs = false;  ///< depth has the fused image's size
  bool history = false;         ///< blend with the previous frame (eq. 4)
  bool depth_warp = false;      ///< find the previous pixels through depth
  Pose T_Bp_Bc;                 ///< base at t−1 ← base at t
  RigidF T_prev_cur;            ///< previous camera ← current camera
  CameraF prev_cam;
  float box_sy = 1.f;  ///< RGB camera rows per fused row (the boxes are in camera pixels)
  bool thermal_active = false;
  RigidF T_t_rgb;  ///< thermal camera ← RGB camera
  CameraF thermal_cam;
  Box2f thermal_union{std::numeric_limits<float>::max(), std::numeric_limits<float>::max(),
                      std::numeric_limits<float>::lowest(), std::numeric_limits<float>::lowest()};
  bool foreground = false;            ///< boxes take their detection on their foreground only
  bool depth_gathered = false;        ///< depth of every row already at the fused resolution
  std::size_t pixels_with_depth = 0;  ///< counted by that gathering
};

/// Buffers and blend parameters of the per-row pass of one frame.
struct RowPass {
  const float* prev_depth = nullptr;  ///< previous frame's depth for the warp's occlusion test
  simd::BlendParams bp;
  const void* prev_state = nullptr;
  void* cur_state = nullptr;
  float* depth_cur = nullptr;
};

void check_detections(const std::vector<Detection>& dets, std::size_t classes, const char* what) {
  for (std::size_t i = 0; i < dets.size(); ++i) {
    const Detection& d = dets[i];
    ensure<InputError>(d.label < classes,
                       "image fusion: {}[{}] has label {} but the taxonomy has {} classes", what, i,
                       d.label, classes);
    ensure<InputError>(std::isfinite(d.score) && d.score >= 0.f && d.score <= 1.f,
                       "image fusion: {}[{}] has score {}, expected a value in [0, 1]", what, i,
                       d.score);
    ensure<InputError>(std::isfinite(d.box.x0) && std::isfinite(d.box.y0) &&
                           std::isfinite(d.box.x1) && std::isfinite(d.box.y1),
                       "image fusion: {}[{}] has a non-finite box", what, i);
  }
}

}  // namespace

struct ImageFusion::Impl {
  ImageFusionConfig config;
  std::size_t classes = 0;
  std::size_t stride = 0;  ///< classes rounded up to 8 (one AVX register per 8 classes)
  std::vector<float, simd::AlignedAllocator<float>> alpha, beta;
  std::unique_ptr<tbb::task_arena> arena;

  // Temporal state: the previous fused image (compact), its depth and its camera.
  std::vector<std::uint8_t> state8[2];
  std::vector<std::uint16_t> state16[2];
  std::vector<float> state32[2];
  std::vector<float> depth[2];  ///< depth at the fused resolution, 0 = invalid
  int cur = 0;                  ///< index of the buffers written by the next frame
  bool has_state = false;
  bool prev_has_depth = false;
  Stamp prev_stamp = 0;
  int width = 0, height = 0;
  PinholeCamera prev_camera;
  Pose prev_T_B_C;

  // Per-camera caches.
  PinholeCamera ray_camera;
  std::vector<float> ray_x, ray_y;  ///< undistorted ray (x/z, y/z) per pixel
  std::vector<int> depth_cols, depth_rows;

  // Per-frame preparation.
  std::vector<PreparedBox> rgb_boxes;
  std::vector<float> wu_table;
  std::vector<Detection> thermal_boxes;
  std::vector<DepthRange> thermal_depths;      ///< per thermal box (foreground_clustering)
  std::vector<std::vector<float>> box_depths;  ///< per box: depths of its pixels (reused)
  std::vector<RowScratch> scratch;
  std::vector<std::string> issued_warnings;

  // Steps of fuse(), in order.
  FramePlan check_input(const ImageFusionInput& in, ImageFusionResult* result);
  void decide_history(const ImageFusionInput& in, FramePlan& f, ImageFusionResult* result);
  void prepare_frame(const ImageFusionInput& in, FramePlan& f, ImageFusionResult* result);
  void prepare_rgb_boxes(const ImageFusionInput& in, FramePlan& f);
  void prepare_thermal_boxes(const ImageFusionInput& in, FramePlan& f, ImageFusionResult* result);
  void select_foreground(FramePlan& f);
  void fuse_rows(const FramePlan& f, ImageFusionResult* result);
  void keep_as_history(const ImageFusionInput& in, const FramePlan& f);
  // Steps of fuse_rows(), per row block and per row.
  void fuse_row_block(int block, int v_begin, int v_end, const FramePlan& f, const RowPass& p,
                      ImageFusionResult* result);
  void gather_row_depth(RowScratch& s, const FramePlan& f, int v, float* z) const;
  void find_row_history(RowScratch& s, const FramePlan& f, const RowPass& p, std::size_t row0,
                        const float* z) const;
  void compose_row_detections(RowScratch& s, const FramePlan& f, int v, std::size_t row0,
                              const float* z) const;
  void blend_row(RowScratch& s, const FramePlan& f, const RowPass& p, std::size_t row0,
                 ImageFusionResult* result) const;

  void warn_once(ImageFusionResult* result, std::string message) {
    if (std::find(issued_warnings.begin(), issued_warnings.end(), message) !=
        issued_warnings.end()) {
      return;
    }
    issued_warnings.push_back(message);
    result->warnings.push_back(std::move(message));
  }

  void ensure_rays(const PinholeCamera& cam) {
    if (!ray_x.empty() && cam == ray_camera) return;
    ray_camera = cam;
    const std::size_t n = static_cast<std::size_t>(cam.width()) * cam.height();
    ray_x.resize(n);
    ray_y.resize(n);
    for (int v = 0; v < cam.height(); ++v) {
      for (int u = 0; u < cam.width(); ++u) {
        const Eigen::Vector3d r = cam.unproject(Eigen::Vector2d(u, v));
        ray_x[static_cast<std::size_t>(v) * cam.width() + u] = static_cast<float>(r.x());
        ray_y[static_cast<std::size_t>(v) * cam.width() + u] = static_cast<float>(r.y());
      }
    }
  }

  [[nodiscard]] std::size_t state_bytes() const {
    switch (config.storage) {
      case ImageStateStorage::kUint8:
        return 1;
      case ImageStateStorage::kUint16:
        return 2;
      case ImageStateStorage::kFloat32:
        return 4;
    }
    return 4;
  }
  [[nodiscard]] float state_scale() const {
    switch (config.storage) {
      case ImageStateStorage::kUint8:
        return 255.f;
      case ImageStateStorage::kUint16:
        return 65535.f;
      case ImageStateStorage::kFloat32:
        return 1.f;
    }
    return 1.f;
  }
  void resize_state(std::size_t n) {
    for (int i = 0; i < 2; ++i) {
      switch (config.storage) {
        case ImageStateStorage::kUint8:
          state8[i].resize(n * stride);
          break;
        case ImageStateStorage::kUint16:
          state16[i].resize(n * stride);
          break;
        case ImageStateStorage::kFloat32:
          state32[i].resize(n * stride);
          break;
      }
      depth[i].resize(n);
    }
  }
};

ImageFusion::ImageFusion(ImageFusionConfig config, std::size_t num_classes)
    : impl_(std::make_unique<Impl>()) {
  ensure<InputError>(num_classes >= 1 && num_classes <= 255,
                     "image fusion: num_classes must be in [1, 255], got {}", num_classes);
  if (config.smoothing_alpha.empty()) config.smoothing_alpha.assign(num_classes, 0.5f);
  ensure<InputError>(config.smoothing_alpha.size() == num_classes,
                     "image fusion: smoothing_alpha has {} values but the taxonomy has {} classes",
                     config.smoothing_alpha.size(), num_classes);
  for (std::size_t k = 0; k < num_classes; ++k) {
    const float a = config.smoothing_alpha[k];
    ensure<InputError>(a >= 0.f && a <= 1.f,
                       "image fusion: smoothing_alpha[{}] = {}, expected a value in [0, 1]", k, a);
  }
  ensure<InputError>(config.min_depth_m > 0.f && config.max_depth_m > config.min_depth_m,
                     "image fusion: depth range [{}, {}] m must satisfy 0 < min < max",
                     config.min_depth_m, config.max_depth_m);
  ensure<InputError>(config.depth_consistency_rel > 0.f,
                     "image fusion: depth_consistency_rel must be > 0, got {}",
                     config.depth_consistency_rel);
  ensure<InputError>(config.max_time_gap_ns > 0, "image fusion: max_time_gap_ns must be > 0");
  ensure<InputError>(config.threads >= 1, "image fusion: threads must be >= 1, got {}",
                     config.threads);
  ensure<InputError>(config.foreground_quantile >= 0.f && config.foreground_quantile <= 1.f,
                     "image fusion: foreground_quantile must be in [0, 1], got {}",
                     config.foreground_quantile);
  ensure<InputError>(config.depth_gap_m > 0.f, "image fusion: depth_gap_m must be > 0, got {}",
                     config.depth_gap_m);
  Impl& m = *impl_;
  m.config = std::move(config);
  m.classes = num_classes;
  m.stride = (num_classes + 7) / 8 * 8;
  m.alpha.assign(m.stride, 0.f);
  m.beta.assign(m.stride, 0.f);
  const float inv_scale = 1.f / m.state_scale();
  for (std::size_t k = 0; k < num_classes; ++k) {
    m.alpha[k] = m.config.smoothing_alpha[k];                     // eq. 4: α
    m.beta[k] = (1.f - m.config.smoothing_alpha[k]) * inv_scale;  // eq. 4: (1 − α), state units
  }
  if (m.config.threads > 1) m.arena = std::make_unique<tbb::task_arena>(m.config.threads);
  m.scratch.resize(static_cast<std::size_t>(m.config.threads));
}

ImageFusion::~ImageFusion() = default;
ImageFusion::ImageFusion(ImageFusion&&) noexcept = default;
ImageFusion& ImageFusion::operator=(ImageFusion&&) noexcept = default;

const ImageFusionConfig& ImageFusion::config() const { return impl_->config; }
std::size_t ImageFusion::num_classes() const { return impl_->classes; }

void ImageFusion::reset() {
  impl_->has_state = false;
  impl_->issued_warnings.clear();
}

ImageFusionResult ImageFusion::fuse(const ImageFusionInput& input) {
  ImageFusionResult result;
  fuse(input, &result);
  return result;
}

ProbabilityImage ImageFusion::fused_probabilities() const {
  const Impl& m = *impl_;
  if (!m.has_state) return {};
  ProbabilityImage out(m.width, m.height, m.classes);
  const int prev = 1 - m.cur;
  const float inv = 1.f / m.state_scale();
  for (std::size_t i = 0; i < out.pixels(); ++i) {
    float* p = out.data() + i * m.classes;
    for (std::size_t k = 0; k < m.classes; ++k) {
      const std::size_t j = i * m.stride + k;
      switch (m.config.storage) {
        case ImageStateStorage::kUint8:
          p[k] = static_cast<float>(m.state8[prev][j]) * inv;
          break;
        case ImageStateStorage::kUint16:
          p[k] = static_cast<float>(m.state16[prev][j]) * inv;
          break;
        case ImageStateStorage::kFloat32:
          p[k] = m.state32[prev][j];
          break;
      }
    }
    normalize(p, m.classes);
  }
  return out;
}

// ---------------------------------------------------------------------------------------------
// fuse(): check the input, decide on the history, prepare the frame, fuse row by row (eq. 4, 5),
// keep the result as the next frame's history.

void ImageFusion::fuse(const ImageFusionInput& in, ImageFusionResult* result) {
  Impl& m = *impl_;
  result->warnings.clear();
  result->counters = {};
  result->warp_applied = false;
  result->thermal_applied = false;
  result->reset = TemporalReset::kNone;
  result->stamp = in.stamp;

  FramePlan f = m.check_input(in, result);
  m.decide_history(in, f, result);
  m.prepare_frame(in, f, result);
  m.prepare_rgb_boxes(in, f);
  m.prepare_thermal_boxes(in, f, result);
  m.select_foreground(f);
  m.fuse_rows(f, result);
  m.keep_as_history(in, f);
}

FramePlan ImageFusion::Impl::check_input(const ImageFusionInput& in, ImageFusionResult* result) {
  const ImageFusionConfig& cfg = config;
  ensure<InputError>(in.rgb_probabilities != nullptr,
                     "image fusion: rgb_probabilities is required (frame at t = {} ns)", in.stamp);
  const ProbabilityImage& probs = *in.rgb_probabilities;
  ensure<InputError>(!probs.empty(), "image fusion: rgb_probabilities is empty");
  ensure<InputError>(probs.classes() == classes,
                     "image fusion: rgb_probabilities has {} classes, the taxonomy has {}",
                     probs.classes(), classes);
  ensure<InputError>(in.rgb_camera.width() > 0,
                     "image fusion: rgb_camera is not calibrated (image size 0x0)");
  FramePlan f;
  f.probs = &probs;
  const int W = probs.width(), H = probs.height();
  f.W = W;
  f.H = H;
  f.n = probs.pixels();
  f.cam = (W == in.rgb_camera.width() && H == in.rgb_camera.height()) ? in.rgb_camera
                                                                      : in.rgb_camera.scaled(W, H);
  const cv::Mat* depth = in.depth;
  if (depth != nullptr && depth->empty()) depth = nullptr;
  if (depth != nullptr) {
    ensure<InputError>(depth->type() == CV_32FC1 || depth->type() == CV_16UC1,
                       "image fusion: depth must be CV_32FC1 (m) or CV_16UC1 (mm), got type {}",
                       depth->type());
    const bool at_camera =
        depth->cols == in.rgb_camera.width() && depth->rows == in.rgb_camera.height();
    const bool at_probs = depth->cols == W && depth->rows == H;
    ensure<InputError>(at_camera || at_probs,
                       "image fusion: depth is {}x{}, expected the RGB camera's {}x{} or the "
                       "probability image's {}x{}",
                       depth->cols, depth->rows, in.rgb_camera.width(), in.rgb_camera.height(), W,
                       H);
  }
  if (in.rgb_detections != nullptr) check_detections(*in.rgb_detections, classes, "rgb_detections");
  if (in.thermal) {
    ensure<InputError>(in.thermal->camera.width() > 0,
                       "image fusion: thermal camera is not calibrated (image size 0x0)");
    if (in.thermal->detections != nullptr) {
      check_detections(*in.thermal->detections, classes, "thermal detections");
    }
  }
  f.depth = depth;
  f.has_depth = depth != nullptr;
  if (!f.has_depth && (cfg.warp == WarpMode::kDepth || in.thermal)) {
    warn_once(result, "no depth: warp and thermal transfer off");
  }
  return f;
}

void ImageFusion::Impl::decide_history(const ImageFusionInput& in, FramePlan& f,
                                       ImageFusionResult* result) {
  // Resets on time jumps, reordering, a new size, missing poses.
  const ImageFusionConfig& cfg = config;
  f.history = false;
  if (cfg.temporal_smoothing) {
    TemporalReset reason = TemporalReset::kNone;
    if (!has_state) {
      reason = TemporalReset::kFirstFrame;
    } else if (width != f.W || height != f.H) {
      reason = TemporalReset::kResolutionChange;
    } else if (in.stamp <= prev_stamp) {
      reason = TemporalReset::kNonMonotonic;
    } else if (in.stamp - prev_stamp > cfg.max_time_gap_ns) {
      reason = TemporalReset::kTimeJump;
    } else if (cfg.warp == WarpMode::kDepth && f.has_depth) {
      if (in.trajectory != nullptr) {
        const auto p_prev = in.trajectory->try_at(prev_stamp);
        const auto p_cur = in.trajectory->try_at(in.stamp);
        if (p_prev && p_cur) {
          f.T_Bp_Bc = p_prev->inverse() * *p_cur;
        } else {
          reason = TemporalReset::kNoPose;
        }
      } else {
        warn_once(result, "no trajectory: the camera is assumed static for the warp");
      }
    }
    result->reset = reason;
    f.history = reason == TemporalReset::kNone;
  }
  f.depth_warp = f.history && cfg.warp == WarpMode::kDepth && f.has_depth;
  result->warp_applied = f.depth_warp;
}

void ImageFusion::Impl::prepare_frame(const ImageFusionInput& in, FramePlan& f,
                                      ImageFusionResult* result) {
  // Buffers, camera caches, the warp transform and the depth sampling grid.
  const ImageFusionConfig& cfg = config;
  const int W = f.W, H = f.H;
  const cv::Mat* depth_img = f.depth;
  if (width != W || height != H || depth[0].size() != f.n) resize_state(f.n);
  result->width = W;
  result->height = H;
  result->labels.resize(f.n);
  if (cfg.output_probabilities) {
    result->probabilities.resize(W, H, classes);
  } else {
    result->probabilities.resize(0, 0, classes);
  }
  const bool need_rays = f.has_depth && (f.depth_warp || (cfg.detection_fusion && in.thermal));
  if (need_rays) ensure_rays(f.cam);
  if (f.depth_warp) {
    const Pose T = prev_T_B_C.inverse() * f.T_Bp_Bc * in.T_B_Crgb;
    f.T_prev_cur = RigidF(T);
    f.prev_cam = CameraF(prev_camera);
  }
  f.depth_at_probs = f.has_depth && depth_img->cols == W && depth_img->rows == H;
  if (f.has_depth) {
    const bool at_probs = f.depth_at_probs;
    depth_cols.resize(static_cast<std::size_t>(W));
    depth_rows.resize(static_cast<std::size_t>(H));
    const float sx = static_cast<float>(depth_img->cols) / W,
                sy = static_cast<float>(depth_img->rows) / H;
    for (int u = 0; u < W; ++u) {
      depth_cols[u] = at_probs ? u
                               : std::clamp(static_cast<int>(std::floor((u + 0.5f) * sx)), 0,
                                            depth_img->cols - 1);
    }
    for (int v = 0; v < H; ++v) {
      depth_rows[v] = at_probs ? v
                               : std::clamp(static_cast<int>(std::floor((v + 0.5f) * sy)), 0,
                                            depth_img->rows - 1);
    }
  }
}

void ImageFusion::Impl::prepare_rgb_boxes(const ImageFusionInput& in, FramePlan& f) {
  // Eq. 5's Gaussian is separable, so exp() runs per row and per column, not per pixel.
  const int W = f.W, H = f.H;
  const float box_sx = static_cast<float>(in.rgb_camera.width()) / W;
  f.box_sy = static_cast<float>(in.rgb_camera.height()) / H;
  rgb_boxes.clear();
  wu_table.clear();
  if (!config.detection_fusion || in.rgb_detections == nullptr) return;
  for (const Detection& d : *in.rgb_detections) {
    const float su = 0.5f * d.box.width(), sv = 0.5f * d.box.height();
    if (!(su > 0.f) || !(sv > 0.f) || !(d.score > 0.f)) continue;
    PreparedBox b;
    b.det = d;
    b.u0 = W;
    b.u1 = 0;
    for (int u = 0; u < W; ++u) {
      const float uc = (u + 0.5f) * box_sx - 0.5f;
      if (uc >= d.box.x0 && uc < d.box.x1) {
        b.u0 = std::min(b.u0, u);
        b.u1 = u + 1;
      }
    }
    if (b.u0 >= b.u1) continue;
    b.wu = wu_table.size();
    for (int u = b.u0; u < b.u1; ++u) {
      const float du = ((u + 0.5f) * box_sx - 0.5f - d.box.cx()) / su;
      wu_table.push_back(std::exp(-0.5f * du * du));  // eq. 5: w_det's column factor
    }
    rgb_boxes.push_back(b);
  }
}

void ImageFusion::Impl::prepare_thermal_boxes(const ImageFusionInput& in, FramePlan& f,
                                              ImageFusionResult* result) {
  // RGB pixel + depth → thermal camera (with the motion between the two stamps).
  thermal_boxes.clear();
  if (config.detection_fusion && in.thermal && in.thermal->detections != nullptr && f.has_depth) {
    Box2f& thermal_union = f.thermal_union;
    for (const Detection& d : *in.thermal->detections) {
      if (!(d.box.width() > 0.f) || !(d.box.height() > 0.f) || !(d.score > 0.f)) continue;
      thermal_boxes.push_back(d);
      thermal_union.x0 = std::min(thermal_union.x0, d.box.x0);
      thermal_union.y0 = std::min(thermal_union.y0, d.box.y0);
      thermal_union.x1 = std::max(thermal_union.x1, d.box.x1);
      thermal_union.y1 = std::max(thermal_union.y1, d.box.y1);
    }
    Pose T_Bt_Bc;  // base at the thermal stamp ← base at the RGB stamp
    if (in.trajectory != nullptr && in.thermal->stamp != in.stamp) {
      const auto p_t = in.trajectory->try_at(in.thermal->stamp);
      const auto p_c = in.trajectory->try_at(in.stamp);
      if (p_t && p_c) {
        T_Bt_Bc = p_t->inverse() * *p_c;
      } else {
        warn_once(result,
                  "trajectory does not cover the thermal or RGB stamp: thermal boxes are "
                  "transferred without motion compensation");
      }
    }
    f.T_t_rgb = RigidF(in.thermal->T_B_Ct.inverse() * T_Bt_Bc * in.T_B_Crgb);
    f.thermal_cam = CameraF(in.thermal->camera);
  }
  f.thermal_active = !thermal_boxes.empty();
  result->thermal_applied = f.thermal_active;
}

void ImageFusion::Impl::select_foreground(FramePlan& f) {
  // Fig. 7 on the depth image: every row's depth first (the row pass then skips it), the depths
  // of each box's pixels, and per box the depth cluster that holds the quantile.
  thermal_depths.assign(thermal_boxes.size(), DepthRange{});
  if (!config.foreground_clustering || !f.has_depth || (rgb_boxes.empty() && !f.thermal_active)) {
    return;
  }
  f.foreground = true;
  const int W = f.W, H = f.H;
  float* z_all = depth[cur].data();
  RowScratch& s = scratch[0];
  s.counters = {};
  for (int v = 0; v < H; ++v) gather_row_depth(s, f, v, z_all + static_cast<std::size_t>(v) * W);
  f.pixels_with_depth = s.counters.pixels_with_depth;
  f.depth_gathered = true;
  const std::size_t n_rgb = rgb_boxes.size();
  box_depths.resize(std::max(box_depths.size(), n_rgb + thermal_boxes.size()));
  for (auto& d : box_depths) d.clear();
  for (std::size_t b = 0; b < n_rgb; ++b) {
    const PreparedBox& pb = rgb_boxes[b];
    for (int v = 0; v < H; ++v) {
      if (!pb.covers_row(row_centre(v, f.box_sy))) continue;
      const float* z = z_all + static_cast<std::size_t>(v) * W;
      for (int u = pb.u0; u < pb.u1; ++u) {
        if (z[u] > 0.f) box_depths[b].push_back(z[u]);
      }
    }
  }
  if (f.thermal_active) {
    s.tu.resize(static_cast<std::size_t>(W));
    s.tv.resize(static_cast<std::size_t>(W));
    s.selected.resize(static_cast<std::size_t>(W));
    for (int v = 0; v < H; ++v) {
      const std::size_t row0 = static_cast<std::size_t>(v) * W;
      const float* z = z_all + row0;
      simd::project_row(ray_x.data() + row0, ray_y.data() + row0, z, W, f.T_t_rgb, f.thermal_cam,
                        s.tu.data(), s.tv.data());
      if (simd::select_in_box_row(s.tu.data(), s.tv.data(), W, f.thermal_union,
                                  s.selected.data()) == 0) {
        continue;
      }
      for (std::size_t k = 0; k < thermal_boxes.size(); ++k) {
        const int n_in = simd::select_in_box_row(s.tu.data(), s.tv.data(), W, thermal_boxes[k].box,
                                                 s.selected.data());
        for (int i = 0; i < n_in; ++i) {
          const float zu = z[s.selected[static_cast<std::size_t>(i)]];
          if (zu > 0.f) box_depths[n_rgb + k].push_back(zu);
        }
      }
    }
  }
  const auto foreground_of = [&](std::vector<float>& d) {
    DepthRange r;
    if (d.empty()) {  // no pixel with depth: nothing takes the detection
      r.lo = std::numeric_limits<float>::infinity();
      r.hi = -std::numeric_limits<float>::infinity();
      return r;
    }
    std::sort(d.begin(), d.end());
    const DepthCluster c = foreground_cluster(d, config.foreground_quantile, config.depth_gap_m);
    r.lo = d[c.begin];
    r.hi = d[c.end - 1];
    return r;
  };
  for (std::size_t b = 0; b < n_rgb; ++b) rgb_boxes[b].depths = foreground_of(box_depths[b]);
  for (std::size_t k = 0; k < thermal_boxes.size(); ++k) {
    thermal_depths[k] = foreground_of(box_depths[n_rgb + k]);
  }
}

void ImageFusion::Impl::fuse_rows(const FramePlan& f, ImageFusionResult* result) {
  // Per row: warp (eq. 4 history) → blend (eq. 4) → boxes (eq. 5) → labels and state.
  const ImageFusionConfig& cfg = config;
  const int H = f.H;
  const int prev = 1 - cur;
  RowPass p;
  p.prev_depth = (f.depth_warp && prev_has_depth) ? depth[prev].data() : nullptr;
  p.bp.classes = classes;
  p.bp.stride = stride;
  p.bp.alpha = alpha.data();
  p.bp.beta = beta.data();
  p.bp.scale = state_scale();
  switch (cfg.storage) {
    case ImageStateStorage::kUint8:
      p.prev_state = state8[prev].data();
      p.cur_state = state8[cur].data();
      break;
    case ImageStateStorage::kUint16:
      p.prev_state = state16[prev].data();
      p.cur_state = state16[cur].data();
      break;
    case ImageStateStorage::kFloat32:
      p.prev_state = state32[prev].data();
      p.cur_state = state32[cur].data();
      break;
  }
  p.depth_cur = depth[cur].data();

  const int blocks = std::min(cfg.threads, H);
  if (blocks <= 1) {
    fuse_row_block(0, 0, H, f, p, result);
  } else {
    ForkJoinEdges edges;
    edges.fork();
    arena->execute([&] {
      tbb::parallel_for(
          tbb::blocked_range<int>(0, blocks, 1),
          [&](const tbb::blocked_range<int>& r) {
            edges.enter();
            for (int b = r.begin(); b < r.end(); ++b) {
              fuse_row_block(b, static_cast<int>(static_cast<long>(H) * b / blocks),
                             static_cast<int>(static_cast<long>(H) * (b + 1) / blocks), f, p,
                             result);
            }
            edges.leave();
          },
          tbb::simple_partitioner());
    });
    edges.join();
  }
  ImageFusionCounters& c = result->counters;
  c.pixels = f.n;
  c.pixels_with_depth += f.pixels_with_depth;
  for (int b = 0; b < blocks; ++b) {
    const ImageFusionCounters& s = scratch[static_cast<std::size_t>(b)].counters;
    c.pixels_with_depth += s.pixels_with_depth;
    c.pixels_with_history += s.pixels_with_history;
    c.pixels_warped += s.pixels_warped;
    c.rgb_detection_pixels += s.rgb_detection_pixels;
    c.thermal_pixels_transferred += s.thermal_pixels_transferred;
  }
}

void ImageFusion::Impl::fuse_row_block(int block, int v_begin, int v_end, const FramePlan& f,
                                       const RowPass& p, ImageFusionResult* result) {
  const ImageFusionConfig& cfg = config;
  const int W = f.W;
  RowScratch& s = scratch[static_cast<std::size_t>(block)];
  s.counters = {};
  s.det_add.resize(static_cast<std::size_t>(W) * stride);
  s.det_scale.resize(static_cast<std::size_t>(W));
  s.src.resize(static_cast<std::size_t>(W));
  s.z_pred.resize(static_cast<std::size_t>(W));
  s.flags.resize(static_cast<std::size_t>(W));
  if (cfg.output_probabilities) s.out.resize(static_cast<std::size_t>(W) * classes);
  if (f.thermal_active) {
    s.tu.resize(static_cast<std::size_t>(W));
    s.tv.resize(static_cast<std::size_t>(W));
    s.selected.resize(static_cast<std::size_t>(W));
  }
  for (int v = v_begin; v < v_end; ++v) {
    const std::size_t row0 = static_cast<std::size_t>(v) * W;
    float* z = p.depth_cur + row0;
    if (f.has_depth && !f.depth_gathered) gather_row_depth(s, f, v, z);
    if (f.history) find_row_history(s, f, p, row0, z);
    compose_row_detections(s, f, v, row0, z);
    blend_row(s, f, p, row0, result);
  }
  simd::stream_fence();
}

void ImageFusion::Impl::gather_row_depth(RowScratch& s, const FramePlan& f, int v, float* z) const {
  // Depth at the fused resolution (0 = invalid).
  const cv::Mat* depth_img = f.depth;
  const float zmin = config.min_depth_m, zmax = config.max_depth_m;
  const int dv = depth_rows[v];
  if (depth_img->type() == CV_32FC1) {
    s.counters.pixels_with_depth += simd::gather_depth_row(
        depth_img->ptr<float>(dv), depth_cols.data(), f.W, 1.f, zmin, zmax, z, f.depth_at_probs);
  } else {
    s.counters.pixels_with_depth +=
        simd::gather_depth_row(depth_img->ptr<std::uint16_t>(dv), depth_cols.data(), f.W, 1e-3f,
                               zmin, zmax, z, f.depth_at_probs);
  }
}

void ImageFusion::Impl::find_row_history(RowScratch& s, const FramePlan& f, const RowPass& p,
                                         std::size_t row0, const float* z) const {
  // Where each pixel was in the previous frame.
  const int W = f.W;
  if (f.depth_warp) {
    simd::warp_row(ray_x.data() + row0, ray_y.data() + row0, z, W, f.T_prev_cur, f.prev_cam,
                   config.warp_invalid_depth_at_infinity, p.prev_depth,
                   config.depth_consistency_rel, s.src.data(), s.z_pred.data());
  } else {
    for (int u = 0; u < W; ++u) s.src[u] = static_cast<std::int32_t>(row0 + u);
  }
}

void ImageFusion::Impl::compose_row_detections(RowScratch& s, const FramePlan& f, int v,
                                               std::size_t row0, const float* z) const {
  // Eq. 5 per pixel, composed over the boxes in order (RGB boxes, then thermal boxes).
  const int W = f.W;
  std::fill(s.flags.begin(), s.flags.end(), std::uint8_t{0});
  const auto add_detection = [&](int u, Label label, float w, std::uint8_t bit) {
    simd::compose_detection(s.det_add.data() + static_cast<std::size_t>(u) * stride,
                            &s.det_scale[u], s.flags[u] == 0, stride, label, w);
    s.flags[u] |= bit;
  };
  const float vc = row_centre(v, f.box_sy);
  for (const PreparedBox& b : rgb_boxes) {
    if (!b.covers_row(vc)) continue;
    const float dv = (vc - b.det.box.cy()) / (0.5f * b.det.box.height());
    const float wv = b.det.score * std::exp(-0.5f * dv * dv);
    const float* wu = wu_table.data() + b.wu - b.u0;
    for (int u = b.u0; u < b.u1; ++u) {
      if (f.foreground && !b.depths.contains(z[u])) continue;  // not the box's foreground
      const float w = wv * wu[u];  // eq. 5: w_det = score · Gaussian(row) · Gaussian(column)
      if (w > 0.f) add_detection(u, b.det.label, w, 1);
    }
  }
  if (f.thermal_active) {
    simd::project_row(ray_x.data() + row0, ray_y.data() + row0, z, W, f.T_t_rgb, f.thermal_cam,
                      s.tu.data(), s.tv.data());
    // Box by box (the order of eq. 5 per pixel), only the pixels that land inside the box.
    if (simd::select_in_box_row(s.tu.data(), s.tv.data(), W, f.thermal_union, s.selected.data()) >
        0) {
      for (std::size_t k = 0; k < thermal_boxes.size(); ++k) {
        const Detection& d = thermal_boxes[k];
        const DepthRange& range = thermal_depths[k];
        const int n_in =
            simd::select_in_box_row(s.tu.data(), s.tv.data(), W, d.box, s.selected.data());
        for (int i = 0; i < n_in; ++i) {
          const int u = s.selected[static_cast<std::size_t>(i)];
          if (f.foreground && !range.contains(z[u])) continue;
          const float w = detection_weight(d, s.tu[u], s.tv[u]);  // eq. 5: w_det
          if (w > 0.f) add_detection(u, d.label, w, 2);
        }
      }
    }
  }
  if (!rgb_boxes.empty() || f.thermal_active) {
    std::size_t rgb_px = 0, thermal_px = 0;  // locals: flag bytes may alias the counters
    for (int u = 0; u < W; ++u) {
      rgb_px += s.flags[u] & 1u;
      thermal_px += (s.flags[u] >> 1) & 1u;
    }
    s.counters.rgb_detection_pixels += rgb_px;
    s.counters.thermal_pixels_transferred += thermal_px;
  }
}

void ImageFusion::Impl::blend_row(RowScratch& s, const FramePlan& f, const RowPass& p,
                                  std::size_t row0, ImageFusionResult* result) const {
  // Eq. 4 + eq. 5 + labels + compact state + float output (staged, then streamed out).
  const ImageFusionConfig& cfg = config;
  simd::RowIo io;
  io.in = f.probs->data() + row0 * classes;
  io.width = f.W;
  io.prev = f.history ? p.prev_state : nullptr;
  io.src = s.src.data();
  io.det = {s.flags.data(), s.det_scale.data(), s.det_add.data()};
  io.state = static_cast<char*>(p.cur_state) + row0 * stride * state_bytes();
  io.labels = result->labels.data() + row0;
  io.out = cfg.output_probabilities ? s.out.data() : nullptr;
  // Eq. 4: c_smoothed = α∘c_img + (1 − α)∘c_fused(t−1); eq. 5: c_fused = (1 − w_det)·c_smoothed
  // + w_det·c_det (simd::fuse_row, with the composed boxes of compose_row_detections).
  const std::size_t with_history = simd::fuse_row(cfg.storage, p.bp, io);
  s.counters.pixels_with_history += with_history;
  if (f.depth_warp) s.counters.pixels_warped += with_history;
  if (cfg.output_probabilities) {
    simd::stream_copy(result->probabilities.data() + row0 * classes, s.out.data(),
                      static_cast<std::size_t>(f.W) * classes);
  }
}

void ImageFusion::Impl::keep_as_history(const ImageFusionInput& in, const FramePlan& f) {
  // The fused frame becomes the history of the next one.
  has_state = true;
  prev_has_depth = f.has_depth;
  prev_stamp = in.stamp;
  width = f.W;
  height = f.H;
  prev_camera = f.cam;
  prev_T_B_C = in.T_B_Crgb;
  cur = 1 - cur;
}

}  // namespace semfuse::fusion
