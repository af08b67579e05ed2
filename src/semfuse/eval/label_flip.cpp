#include "semfuse/eval/label_flip.hpp"

#include <cmath>
#include <limits>

#include "semfuse/core/error.hpp"

namespace semfuse::eval {

LabelFlipRate::LabelFlipRate(const Taxonomy& taxonomy, LabelFlipConfig config) : config_(config) {
  ensure<InputError>(config_.pixel_stride >= 1, "label flip: pixel_stride must be >= 1");
  static_class_.resize(taxonomy.size());
  for (std::size_t c = 0; c < taxonomy.size(); ++c) {
    static_class_[c] = !taxonomy[c].dynamic && !taxonomy[c].ignore_in_eval;
  }
}

void LabelFlipRate::add(const FlipFrame& f) {
  ensure(f.predicted && f.ground_truth, "label flip: frame without labels");
  const std::size_t n = static_cast<std::size_t>(f.width) * static_cast<std::size_t>(f.height);
  ensure<InputError>(f.predicted->size() == n && f.ground_truth->size() == n,
                     "label flip: label images must have {}x{} pixels", f.width, f.height);
  const bool depth = f.depth_m != nullptr && f.depth_m->size() == n;
  if (have_prev_ && (!depth || !prev_depth_.empty())) {
    const Pose T_Cprev_C = prev_T_W_C_.inverse() * f.T_W_C;
    const Eigen::Matrix3d R = T_Cprev_C.rotation_matrix();
    const Eigen::Vector3d t = T_Cprev_C.translation();
    const int s = config_.pixel_stride;
    const int nu = (f.width + s - 1) / s;
    if (depth && (rays_.empty() || rays_camera_ != f.camera)) {
      rays_.clear();
      for (int v = 0; v < f.height; v += s) {
        for (int u = 0; u < f.width; u += s)
          rays_.push_back(f.camera.unproject(Eigen::Vector2d(u, v)));
      }
      rays_camera_ = f.camera;
    }
    for (int v = 0; v < f.height; v += s) {
      for (int u = 0; u < f.width; u += s) {
        const std::size_t i = static_cast<std::size_t>(v) * f.width + u;
        const Label g = (*f.ground_truth)[i];
        if (g >= static_class_.size() || !static_class_[g]) continue;
        std::size_t j = i;
        if (depth) {
          const float z = (*f.depth_m)[i];
          if (!(z > 0.f) || !std::isfinite(z)) continue;
          // = f.camera.unproject(uv, z), which is unproject(uv) * z
          const Eigen::Vector3d p_C =
              rays_[static_cast<std::size_t>(v / s) * nu + static_cast<std::size_t>(u / s)] *
              static_cast<double>(z);
          const Eigen::Vector3d p_P = R * p_C + t;
          Eigen::Vector2d uv;
          if (!prev_camera_.project(p_P, &uv) || !prev_camera_.in_image(uv)) continue;
          const int pu = static_cast<int>(std::lround(uv.x()));
          const int pv = static_cast<int>(std::lround(uv.y()));
          if (pu < 0 || pv < 0 || pu >= prev_w_ || pv >= prev_h_) continue;
          j = static_cast<std::size_t>(pv) * prev_w_ + pu;
          const float pz = prev_depth_[j];
          if (!(pz > 0.f) || std::abs(pz - p_P.z()) > config_.depth_tolerance_ratio * p_P.z()) {
            continue;
          }
        } else if (f.width != prev_w_ || f.height != prev_h_) {
          continue;
        }
        if (prev_gt_[j] != g) continue;
        ++compared_;
        if (prev_pred_[j] != (*f.predicted)[i]) ++flips_;
      }
    }
  }
  prev_pred_ = *f.predicted;
  prev_gt_ = *f.ground_truth;
  if (depth) {
    prev_depth_ = *f.depth_m;
  } else {
    prev_depth_.clear();
  }
  prev_w_ = f.width;
  prev_h_ = f.height;
  prev_camera_ = f.camera;
  prev_T_W_C_ = f.T_W_C;
  have_prev_ = true;
}

double LabelFlipRate::rate() const {
  if (compared_ == 0) return std::numeric_limits<double>::quiet_NaN();
  return static_cast<double>(flips_) / static_cast<double>(compared_);
}

}  // namespace semfuse::eval
