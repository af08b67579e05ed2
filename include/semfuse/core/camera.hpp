#pragma once
/// Pinhole camera with OpenCV's radial-tangential ("plumb_bob") distortion.
/// Camera frame C: x right, y down, z forward (optical axis); pixel (u, v) = (column, row), with
/// the centre of the top-left pixel at (0, 0) as in OpenCV.

#include <Eigen/Core>
#include <optional>
#include <string>

namespace semfuse {

/// Plumb-bob distortion coefficients (k1, k2, p1, p2, k3), OpenCV's order.
struct Distortion {
  double k1 = 0, k2 = 0, p1 = 0, p2 = 0, k3 = 0;
  [[nodiscard]] bool is_zero() const { return k1 == 0 && k2 == 0 && p1 == 0 && p2 == 0 && k3 == 0; }
  friend bool operator==(const Distortion&, const Distortion&) = default;
};

/// Pinhole intrinsics + distortion + image size.
class PinholeCamera {
 public:
  PinholeCamera() = default;
  /// Throws InputError for non-positive size or focal length.
  PinholeCamera(int width, int height, double fx, double fy, double cx, double cy,
                Distortion distortion = {});
  /// A distortion-free camera with the given horizontal field of view (rad), centred principal
  /// point.
  static PinholeCamera from_fov(int width, int height, double horizontal_fov_rad);

  /// Same size, intrinsics and distortion.
  friend bool operator==(const PinholeCamera&, const PinholeCamera&) = default;

  [[nodiscard]] int width() const { return width_; }
  [[nodiscard]] int height() const { return height_; }
  [[nodiscard]] double fx() const { return fx_; }
  [[nodiscard]] double fy() const { return fy_; }
  [[nodiscard]] double cx() const { return cx_; }
  [[nodiscard]] double cy() const { return cy_; }
  [[nodiscard]] const Distortion& distortion() const { return dist_; }
  /// Largest normalised radius² (x² + y² at z = 1) that project() accepts (1e12 without
  /// distortion).
  [[nodiscard]] double max_normalized_radius2() const { return max_r2_; }
  /// 3×3 intrinsic matrix K.
  [[nodiscard]] Eigen::Matrix3d K() const;

  /// Distorts normalised coordinates (x/z, y/z).
  template <typename T>
  [[nodiscard]] Eigen::Matrix<T, 2, 1> distort(const Eigen::Matrix<T, 2, 1>& xn) const {
    const T x = xn.x(), y = xn.y();
    const T r2 = x * x + y * y;
    const T radial = T(1) + r2 * (T(dist_.k1) + r2 * (T(dist_.k2) + r2 * T(dist_.k3)));
    const T xd = x * radial + T(2) * T(dist_.p1) * x * y + T(dist_.p2) * (r2 + T(2) * x * x);
    const T yd = y * radial + T(dist_.p1) * (r2 + T(2) * y * y) + T(2) * T(dist_.p2) * x * y;
    return {xd, yd};
  }

  /// Projects p_C to pixel coordinates. Returns false for points with z ≤ min_depth (behind the
  /// camera); the pixel may still lie outside the image (see in_image()).
  template <typename T>
  [[nodiscard]] bool project(const Eigen::Matrix<T, 3, 1>& p_C, Eigen::Matrix<T, 2, 1>* uv,
                             T min_depth = T(1e-3)) const {
    if (!(p_C.z() > min_depth)) return false;
    const T inv_z = T(1) / p_C.z();
    Eigen::Matrix<T, 2, 1> xn(p_C.x() * inv_z, p_C.y() * inv_z);
    if (!dist_.is_zero()) {
      // Plumb-bob is only monotonic inside a limited radius; beyond it, distant points would fold
      // back into the image. Reject rays too far off-axis for this model.
      if (xn.squaredNorm() > T(max_r2_)) return false;
      xn = distort(xn);
    }
    *uv = {T(fx_) * xn.x() + T(cx_), T(fy_) * xn.y() + T(cy_)};
    return true;
  }

  /// True when the pixel lies inside the image, at least `margin` px from the border
  /// (pixel centres at integers, so the valid range is [-0.5, width - 0.5)).
  template <typename T>
  [[nodiscard]] bool in_image(const Eigen::Matrix<T, 2, 1>& uv, T margin = T(0)) const {
    return uv.x() >= T(-0.5) + margin && uv.y() >= T(-0.5) + margin &&
           uv.x() < T(width_) - T(0.5) - margin && uv.y() < T(height_) - T(0.5) - margin;
  }

  /// Undistorted normalised coordinates (x/z, y/z) of a pixel (iterative inversion, < 1e-9 px).
  [[nodiscard]] Eigen::Vector2d undistort_normalized(const Eigen::Vector2d& uv) const;
  /// Ray through a pixel scaled to z = 1 in the camera frame.
  [[nodiscard]] Eigen::Vector3d unproject(const Eigen::Vector2d& uv) const;
  /// 3D point of a pixel with depth z (metres along the optical axis, as depth cameras report).
  [[nodiscard]] Eigen::Vector3d unproject(const Eigen::Vector2d& uv, double depth_z) const {
    return unproject(uv) * depth_z;
  }
  /// Same camera model for an image scaled by (sx, sy) (e.g. a network's output resolution).
  [[nodiscard]] PinholeCamera scaled(int new_width, int new_height) const;

 private:
  int width_ = 0, height_ = 0;
  double fx_ = 1, fy_ = 1, cx_ = 0, cy_ = 0;
  Distortion dist_;
  double max_r2_ = 1e12;  ///< largest normalised radius² for which distortion is monotonic
};

}  // namespace semfuse
