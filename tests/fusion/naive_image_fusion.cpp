#include "naive_image_fusion.hpp"

#include <cmath>

#include "semfuse/core/error.hpp"
#include "semfuse/fusion/detection_weight.hpp"

namespace semfuse::fusion::testing {

NaiveImageFusion::NaiveImageFusion(ImageFusionConfig config, std::size_t num_classes)
    : config_(std::move(config)), classes_(num_classes) {
  if (config_.smoothing_alpha.empty()) config_.smoothing_alpha.assign(num_classes, 0.5f);
}

NaiveImageFusionResult NaiveImageFusion::fuse(const ImageFusionInput& in) {
  const ImageFusionConfig& cfg = config_;
  const ProbabilityImage& probs = *in.rgb_probabilities;
  const int W = probs.width(), H = probs.height();
  const PinholeCamera cam = (W == in.rgb_camera.width() && H == in.rgb_camera.height())
                                ? in.rgb_camera
                                : in.rgb_camera.scaled(W, H);
  const cv::Mat* depth = (in.depth != nullptr && !in.depth->empty()) ? in.depth : nullptr;
  const auto depth_at = [&](int u, int v) -> float {  // 0 = invalid
    if (depth == nullptr) return 0.f;
    int du = u, dv = v;
    if (depth->cols != W || depth->rows != H) {
      const float sx = static_cast<float>(depth->cols) / W,
                  sy = static_cast<float>(depth->rows) / H;
      du = std::clamp(static_cast<int>(std::floor((u + 0.5f) * sx)), 0, depth->cols - 1);
      dv = std::clamp(static_cast<int>(std::floor((v + 0.5f) * sy)), 0, depth->rows - 1);
    }
    const float d = depth->type() == CV_32FC1
                        ? depth->at<float>(dv, du)
                        : static_cast<float>(depth->at<std::uint16_t>(dv, du)) * 1e-3f;
    return (d >= cfg.min_depth_m && d <= cfg.max_depth_m) ? d : 0.f;
  };

  NaiveImageFusionResult out;
  // Temporal state usable?
  bool history = false;
  Pose T_Bp_Bc;
  if (cfg.temporal_smoothing) {
    TemporalReset reason = TemporalReset::kNone;
    if (!has_state_) {
      reason = TemporalReset::kFirstFrame;
    } else if (state_.width() != W || state_.height() != H) {
      reason = TemporalReset::kResolutionChange;
    } else if (in.stamp <= prev_stamp_) {
      reason = TemporalReset::kNonMonotonic;
    } else if (in.stamp - prev_stamp_ > cfg.max_time_gap_ns) {
      reason = TemporalReset::kTimeJump;
    } else if (cfg.warp == WarpMode::kDepth && depth != nullptr && in.trajectory != nullptr) {
      const auto a = in.trajectory->try_at(prev_stamp_);
      const auto b = in.trajectory->try_at(in.stamp);
      if (a && b) {
        T_Bp_Bc = a->inverse() * *b;
      } else {
        reason = TemporalReset::kNoPose;
      }
    }
    out.reset = reason;
    history = reason == TemporalReset::kNone;
  }
  const bool depth_warp = history && cfg.warp == WarpMode::kDepth && depth != nullptr;
  out.warp_applied = depth_warp;
  const Pose T_prev_cur = prev_T_B_C_.inverse() * T_Bp_Bc * in.T_B_Crgb;

  const bool thermal =
      cfg.detection_fusion && in.thermal && in.thermal->detections != nullptr && depth != nullptr;
  Pose T_t_rgb;
  if (thermal) {
    Pose T_Bt_Bc;
    if (in.trajectory != nullptr && in.thermal->stamp != in.stamp) {
      const auto a = in.trajectory->try_at(in.thermal->stamp);
      const auto b = in.trajectory->try_at(in.stamp);
      if (a && b) T_Bt_Bc = a->inverse() * *b;
    }
    T_t_rgb = in.thermal->T_B_Ct.inverse() * T_Bt_Bc * in.T_B_Crgb;
  }
  const float sx = static_cast<float>(in.rgb_camera.width()) / W;
  const float sy = static_cast<float>(in.rgb_camera.height()) / H;

  ProbabilityImage fused(W, H, classes_);
  std::vector<float> cur_depth(fused.pixels());
  out.labels.resize(fused.pixels());
  out.counters.pixels = fused.pixels();
  for (int v = 0; v < H; ++v) {
    for (int u = 0; u < W; ++u) {
      const std::size_t i = static_cast<std::size_t>(v) * W + u;
      float* c = fused.at(u, v);
      std::copy(probs.at(u, v), probs.at(u, v) + classes_, c);
      const float z = depth_at(u, v);
      cur_depth[i] = z;
      out.counters.pixels_with_depth += z > 0.f;
      // Eq. 4: find the pixel at t−1 (backward warp), blend.
      if (history) {
        long src = static_cast<long>(i);
        if (depth_warp) {
          src = -1;
          const Eigen::Vector3d ray = cam.unproject(Eigen::Vector2d(u, v));
          if (z > 0.f || cfg.warp_invalid_depth_at_infinity) {
            const Eigen::Vector3d q = z > 0.f ? Eigen::Vector3d(T_prev_cur * (ray * z))
                                              : Eigen::Vector3d(T_prev_cur.rotation() * ray);
            Eigen::Vector2d uv;
            if (prev_camera_.project(q, &uv) && prev_camera_.in_image(uv)) {
              const long iu = static_cast<long>(std::floor(uv.x() + 0.5));
              const long iv = static_cast<long>(std::floor(uv.y() + 0.5));
              src = iv * W + iu;
              if (prev_has_depth_) {
                const float zp = prev_depth_[static_cast<std::size_t>(src)];
                const double zq = z > 0.f ? q.z() : 0.0;
                const bool ok =
                    zq == 0.0 ? zp == 0.f
                              : (zp > 0.f && std::abs(zq - zp) <= cfg.depth_consistency_rel * zq);
                if (!ok) src = -1;
              }
            }
          }
        }
        if (src >= 0) {
          const float* p = state_.data() + static_cast<std::size_t>(src) * classes_;
          for (std::size_t k = 0; k < classes_; ++k) {
            const float a = cfg.smoothing_alpha[k];
            c[k] = a * c[k] + (1.f - a) * p[k];
          }
          normalize(c, classes_);
          ++out.counters.pixels_with_history;
          if (depth_warp) ++out.counters.pixels_warped;
        }
      }
      // Eq. 5: RGB boxes in camera pixels, then thermal boxes through depth.
      if (cfg.detection_fusion && in.rgb_detections != nullptr) {
        const float uc = (u + 0.5f) * sx - 0.5f, vc = (v + 0.5f) * sy - 0.5f;
        bool hit = false;
        for (const Detection& d : *in.rgb_detections) {
          const float w = detection_weight(d, uc, vc);
          if (w > 0.f) {
            fuse_detection(c, classes_, d.label, w);
            hit = true;
          }
        }
        out.counters.rgb_detection_pixels += hit;
      }
      if (thermal && z > 0.f) {
        const Eigen::Vector3d p_T = T_t_rgb * cam.unproject(Eigen::Vector2d(u, v), z);
        Eigen::Vector2d tuv;
        if (in.thermal->camera.project(p_T, &tuv)) {
          bool hit = false;
          for (const Detection& d : *in.thermal->detections) {
            const float w =
                detection_weight(d, static_cast<float>(tuv.x()), static_cast<float>(tuv.y()));
            if (w > 0.f) {
              fuse_detection(c, classes_, d.label, w);
              hit = true;
            }
          }
          out.counters.thermal_pixels_transferred += hit;
        }
      }
      out.labels[i] = argmax(c, classes_);
    }
  }
  state_ = fused;
  out.probabilities = std::move(fused);
  prev_depth_ = std::move(cur_depth);
  has_state_ = true;
  prev_has_depth_ = depth != nullptr;
  prev_stamp_ = in.stamp;
  prev_camera_ = cam;
  prev_T_B_C_ = in.T_B_Crgb;
  return out;
}

}  // namespace semfuse::fusion::testing
