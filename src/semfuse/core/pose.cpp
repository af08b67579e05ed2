#include "semfuse/core/pose.hpp"

#include <cmath>

namespace semfuse {

Pose Pose::from_matrix(const Eigen::Matrix4d& m) {
  return {Eigen::Quaterniond(Eigen::Matrix3d(m.block<3, 3>(0, 0))), m.block<3, 1>(0, 3)};
}

Pose Pose::from_isometry(const Eigen::Isometry3d& iso) {
  return {Eigen::Quaterniond(iso.rotation()), iso.translation()};
}

Pose Pose::from_rpy(double roll, double pitch, double yaw, const Eigen::Vector3d& t) {
  const Eigen::Quaterniond q = Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()) *
                               Eigen::AngleAxisd(pitch, Eigen::Vector3d::UnitY()) *
                               Eigen::AngleAxisd(roll, Eigen::Vector3d::UnitX());
  return {q, t};
}

Eigen::Matrix4d Pose::matrix() const {
  Eigen::Matrix4d m = Eigen::Matrix4d::Identity();
  m.block<3, 3>(0, 0) = q_.toRotationMatrix();
  m.block<3, 1>(0, 3) = t_;
  return m;
}

Eigen::Isometry3d Pose::isometry() const {
  Eigen::Isometry3d iso = Eigen::Isometry3d::Identity();
  iso.linear() = q_.toRotationMatrix();
  iso.translation() = t_;
  return iso;
}

Pose Pose::inverse() const {
  const Eigen::Quaterniond qi = q_.conjugate();
  return {qi, -(qi * t_)};
}

double Pose::angle() const { return Eigen::AngleAxisd(q_).angle(); }

Pose interpolate(const Pose& a, const Pose& b, double s) {
  // Slerp along the shortest arc; Eigen's slerp handles the sign flip of q ~ -q. For s outside
  // [0,1] we extrapolate with the relative rotation's axis-angle scaled by s.
  Eigen::Quaterniond q;
  if (s >= 0.0 && s <= 1.0) {
    q = a.rotation().slerp(s, b.rotation());
  } else {
    Eigen::Quaterniond d = a.rotation().conjugate() * b.rotation();
    if (d.w() < 0) d.coeffs() = -d.coeffs();
    const Eigen::AngleAxisd aa(d);
    q = a.rotation() * Eigen::Quaterniond(Eigen::AngleAxisd(aa.angle() * s, aa.axis()));
  }
  const Eigen::Vector3d t = (1.0 - s) * a.translation() + s * b.translation();
  return {q, t};
}

bool is_approx(const Pose& a, const Pose& b, double angle_tol, double dist_tol) {
  const Pose d = a.inverse() * b;
  return d.angle() <= angle_tol && d.translation().norm() <= dist_tol;
}

}  // namespace semfuse
