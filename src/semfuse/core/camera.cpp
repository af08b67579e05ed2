#include "semfuse/core/camera.hpp"

#include <Eigen/LU>
#include <cmath>

#include "semfuse/core/error.hpp"

namespace semfuse {

PinholeCamera::PinholeCamera(int width, int height, double fx, double fy, double cx, double cy,
                             Distortion distortion)
    : width_(width), height_(height), fx_(fx), fy_(fy), cx_(cx), cy_(cy), dist_(distortion) {
  ensure<InputError>(width > 0 && height > 0, "camera: image size must be positive, got {}x{}",
                     width, height);
  ensure<InputError>(fx > 0 && fy > 0 && std::isfinite(fx) && std::isfinite(fy),
                     "camera: focal lengths must be positive and finite, got fx={} fy={}", fx, fy);
  ensure<InputError>(std::isfinite(cx) && std::isfinite(cy), "camera: principal point not finite");
  if (!dist_.is_zero()) {
    // Largest radius along the diagonal where the radial factor r·(1+k1 r²+k2 r⁴+k3 r⁶) still
    // grows; beyond it projection is not injective. Search outward in small steps, and never
    // further than the image corner plus a margin.
    const double corner_x = std::max(cx, width - cx) / fx,
                 corner_y = std::max(cy, height - cy) / fy;
    const double r_corner = std::sqrt(corner_x * corner_x + corner_y * corner_y);
    double r_max = 3.0 * r_corner + 0.5, prev = 0.0;
    for (double r = 1e-3; r < 3.0 * r_corner + 0.5; r += 1e-3) {
      const double r2 = r * r;
      const double f = r * (1 + r2 * (dist_.k1 + r2 * (dist_.k2 + r2 * dist_.k3)));
      if (f <= prev) {
        r_max = r - 1e-3;
        break;
      }
      prev = f;
    }
    max_r2_ = r_max * r_max;
  }
}

PinholeCamera PinholeCamera::from_fov(int width, int height, double horizontal_fov_rad) {
  const double f = 0.5 * width / std::tan(0.5 * horizontal_fov_rad);
  return {width, height, f, f, 0.5 * (width - 1), 0.5 * (height - 1)};
}

Eigen::Matrix3d PinholeCamera::K() const {
  Eigen::Matrix3d k;
  k << fx_, 0, cx_, 0, fy_, cy_, 0, 0, 1;
  return k;
}

Eigen::Vector2d PinholeCamera::undistort_normalized(const Eigen::Vector2d& uv) const {
  const Eigen::Vector2d xd((uv.x() - cx_) / fx_, (uv.y() - cy_) / fy_);
  if (dist_.is_zero()) return xd;
  // Gauss-Newton on distort(x) = xd, starting from xd; converges in a few steps for
  // realistic lenses (the numeric Jacobian is cheap enough for unprojection).
  Eigen::Vector2d x = xd;
  for (int it = 0; it < 20; ++it) {
    const Eigen::Vector2d r = distort(x) - xd;
    if (r.squaredNorm() < 1e-24) break;
    constexpr double h = 1e-7;
    Eigen::Matrix2d J;
    J.col(0) = (distort(Eigen::Vector2d(x.x() + h, x.y())) - distort(x)) / h;
    J.col(1) = (distort(Eigen::Vector2d(x.x(), x.y() + h)) - distort(x)) / h;
    x -= J.inverse() * r;
  }
  return x;
}

Eigen::Vector3d PinholeCamera::unproject(const Eigen::Vector2d& uv) const {
  const Eigen::Vector2d x = undistort_normalized(uv);
  return {x.x(), x.y(), 1.0};
}

PinholeCamera PinholeCamera::scaled(int new_width, int new_height) const {
  const double sx = static_cast<double>(new_width) / width_;
  const double sy = static_cast<double>(new_height) / height_;
  // Pixel centres at integers: u' + 0.5 = s (u + 0.5).
  return {new_width, new_height, fx_ * sx, fy_ * sy, (cx_ + 0.5) * sx - 0.5, (cy_ + 0.5) * sy - 0.5,
          dist_};
}

}  // namespace semfuse
