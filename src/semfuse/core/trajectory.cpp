#include "semfuse/core/trajectory.hpp"

#include <algorithm>

#include "semfuse/core/error.hpp"

namespace semfuse {

Trajectory::Trajectory(std::vector<StampedPose> poses, TrajectoryConfig config)
    : poses_(std::move(poses)), config_(config) {
  for (std::size_t i = 1; i < poses_.size(); ++i) {
    ensure<InputError>(poses_[i].stamp > poses_[i - 1].stamp,
                       "trajectory: stamps must increase strictly, but pose {} has stamp {} ns "
                       "after {} ns",
                       i, poses_[i].stamp, poses_[i - 1].stamp);
  }
}

void Trajectory::push_back(Stamp stamp, const Pose& T_W_B) {
  ensure<InputError>(poses_.empty() || stamp > poses_.back().stamp,
                     "trajectory: pose stamp {} ns is not after the last one ({} ns)", stamp,
                     poses_.empty() ? 0 : poses_.back().stamp);
  poses_.push_back({stamp, T_W_B});
}

Stamp Trajectory::start() const {
  ensure<RangeError>(!poses_.empty(), "trajectory is empty");
  return poses_.front().stamp;
}

Stamp Trajectory::end() const {
  ensure<RangeError>(!poses_.empty(), "trajectory is empty");
  return poses_.back().stamp;
}

bool Trajectory::covers(Stamp t) const {
  if (poses_.empty()) return false;
  if (t >= poses_.front().stamp && t <= poses_.back().stamp) return true;
  if (config_.out_of_range == OutOfRangePolicy::kError) return false;
  const Stamp outside =
      t < poses_.front().stamp ? poses_.front().stamp - t : t - poses_.back().stamp;
  return outside <= config_.max_outside_ns;
}

std::optional<Pose> Trajectory::try_at(Stamp t) const {
  if (!covers(t)) return std::nullopt;
  if (poses_.size() == 1) return poses_.front().T_W_B;
  const auto segment_pose = [&](std::size_t i) {  // interpolate on [i, i+1]
    const StampedPose& a = poses_[i];
    const StampedPose& b = poses_[i + 1];
    const double s = static_cast<double>(t - a.stamp) / static_cast<double>(b.stamp - a.stamp);
    return interpolate(a.T_W_B, b.T_W_B, s);
  };
  if (t < poses_.front().stamp) {
    return config_.out_of_range == OutOfRangePolicy::kClamp ? poses_.front().T_W_B
                                                            : segment_pose(0);
  }
  if (t > poses_.back().stamp) {
    return config_.out_of_range == OutOfRangePolicy::kClamp ? poses_.back().T_W_B
                                                            : segment_pose(poses_.size() - 2);
  }
  // First pose with stamp > t; the segment starts one before it.
  const auto it = std::upper_bound(poses_.begin(), poses_.end(), t,
                                   [](Stamp v, const StampedPose& p) { return v < p.stamp; });
  std::size_t i = static_cast<std::size_t>(std::distance(poses_.begin(), it));
  i = i == 0 ? 0 : i - 1;
  if (i >= poses_.size() - 1) return poses_.back().T_W_B;
  return segment_pose(i);
}

Pose Trajectory::at(Stamp t) const {
  if (auto pose = try_at(t)) return *pose;
  if (poses_.empty()) fail<RangeError>("trajectory is empty: no pose for t = {} ns", t);
  fail<RangeError>(
      "trajectory has no pose for t = {:.6f} s: it covers [{:.6f}, {:.6f}] s (policy allows {:.3f} "
      "s "
      "outside)",
      to_seconds(t), to_seconds(poses_.front().stamp), to_seconds(poses_.back().stamp),
      config_.out_of_range == OutOfRangePolicy::kError ? 0.0 : to_seconds(config_.max_outside_ns));
}

Pose Trajectory::relative(Stamp t_to, Stamp t_from) const {
  return at(t_to).inverse() * at(t_from);
}

}  // namespace semfuse
