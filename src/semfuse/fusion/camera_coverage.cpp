#include "semfuse/fusion/camera_coverage.hpp"

#include <Eigen/Core>
#include <cmath>
#include <limits>

#include "semfuse/core/error.hpp"

namespace semfuse::fusion {

double CameraCoverage::share() const {
  return in_fov == 0 ? std::numeric_limits<double>::quiet_NaN()
                     : static_cast<double>(covered) / static_cast<double>(in_fov);
}

namespace {

/// One camera's static view of the LiDAR frame.
struct View {
  Eigen::Matrix3f R_C_L;
  Eigen::Vector3f t_C_L;
  const PinholeCamera* camera;
};

bool in_any_view(const std::vector<View>& views, const Eigen::Vector3f& p_L, float min_depth) {
  for (const View& v : views) {
    Eigen::Vector2f uv;
    if (v.camera->project(Eigen::Vector3f(v.R_C_L * p_L + v.t_C_L), &uv, min_depth) &&
        v.camera->in_image(uv))
      return true;
  }
  return false;
}

}  // namespace

CameraCoverage camera_coverage(const SemanticCloud& cloud, const data::RigCalibration& calibration,
                               const std::vector<std::size_t>& cameras, float min_range_m,
                               float max_range_m, float min_depth_m) {
  std::vector<View> views;
  for (const std::size_t k : cameras) {
    ensure<InputError>(k < calibration.cameras.size(),
                       "camera coverage: camera index {} out of range ({} cameras)", k,
                       calibration.cameras.size());
    const auto& cc = calibration.cameras[k];
    const Pose T_C_L = cc.T_B_C.inverse() * calibration.T_B_L;
    views.push_back(
        {T_C_L.rotation_matrix().cast<float>(), T_C_L.translation().cast<float>(), &cc.camera});
  }
  CameraCoverage c;
  const PointCloud& p = cloud.points;
  const bool have_sources = cloud.sources.size() == p.size();
  const float r2_min = min_range_m * min_range_m, r2_max = max_range_m * max_range_m;
  for (std::size_t i = 0; i < p.size(); ++i) {
    const Eigen::Vector3f p_L(p.x[i], p.y[i], p.z[i]);
    const float r2 = p_L.squaredNorm();
    if (!std::isfinite(r2) || r2 < r2_min || r2 > r2_max) continue;
    if (!in_any_view(views, p_L, min_depth_m)) continue;
    ++c.in_fov;
    if (have_sources && (cloud.sources[i] & ~static_cast<std::uint16_t>(kSourceLidar)) != 0)
      ++c.covered;
  }
  return c;
}

}  // namespace semfuse::fusion
