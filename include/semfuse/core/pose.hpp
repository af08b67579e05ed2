#pragma once
/// Rigid-body transforms (SE(3)) as unit quaternion + translation.
/// Convention: T_A_B maps coordinates from frame B into frame A, p_A = T_A_B * p_B.

#include <Eigen/Geometry>

namespace semfuse {

/// A rigid transform T_A_B = (rotation q, translation t): p_A = q * p_B + t.
class Pose {
 public:
  Pose() = default;
  Pose(const Eigen::Quaterniond& rotation, const Eigen::Vector3d& translation)
      : q_(rotation.normalized()), t_(translation) {}
  /// From a 4×4 homogeneous matrix (the rotation block must be a rotation).
  static Pose from_matrix(const Eigen::Matrix4d& m);
  /// From an Eigen isometry.
  static Pose from_isometry(const Eigen::Isometry3d& iso);
  /// Pure translation.
  static Pose translation_only(const Eigen::Vector3d& t) {
    return {Eigen::Quaterniond::Identity(), t};
  }
  /// Rotation from roll-pitch-yaw (rad, applied as Rz(yaw)·Ry(pitch)·Rx(roll)) and a translation.
  static Pose from_rpy(double roll, double pitch, double yaw, const Eigen::Vector3d& t);

  [[nodiscard]] const Eigen::Quaterniond& rotation() const { return q_; }
  [[nodiscard]] const Eigen::Vector3d& translation() const { return t_; }
  [[nodiscard]] Eigen::Matrix3d rotation_matrix() const { return q_.toRotationMatrix(); }
  [[nodiscard]] Eigen::Matrix4d matrix() const;
  [[nodiscard]] Eigen::Isometry3d isometry() const;
  /// Single-precision isometry for hot loops.
  [[nodiscard]] Eigen::Isometry3f isometry3f() const { return isometry().cast<float>(); }

  [[nodiscard]] Pose inverse() const;
  [[nodiscard]] Pose operator*(const Pose& other) const {
    return {q_ * other.q_, q_ * other.t_ + t_};
  }
  [[nodiscard]] Eigen::Vector3d operator*(const Eigen::Vector3d& p) const { return q_ * p + t_; }

  /// Rotation angle (rad) and translation norm of this transform, for comparisons in tests.
  [[nodiscard]] double angle() const;

 private:
  Eigen::Quaterniond q_{Eigen::Quaterniond::Identity()};
  Eigen::Vector3d t_{Eigen::Vector3d::Zero()};
};

/// Interpolates between a (s = 0) and b (s = 1): slerp on rotation, lerp on translation.
/// s outside [0, 1] extrapolates along the same geodesic.
[[nodiscard]] Pose interpolate(const Pose& a, const Pose& b, double s);

/// True when the two poses agree within the given angle (rad) and distance (m).
[[nodiscard]] bool is_approx(const Pose& a, const Pose& b, double angle_tol = 1e-9,
                             double dist_tol = 1e-9);

}  // namespace semfuse
