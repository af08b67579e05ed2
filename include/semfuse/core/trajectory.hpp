#pragma once
/// A timestamped platform trajectory T_W_B(t) with interpolation and an explicit policy for
/// times outside the recorded range.

#include <optional>
#include <vector>

#include "semfuse/core/pose.hpp"
#include "semfuse/core/stamp.hpp"

namespace semfuse {

/// What Trajectory::at() does for a time before the first or after the last pose.
enum class OutOfRangePolicy {
  kError,        ///< throw RangeError (default: never silent garbage)
  kClamp,        ///< hold the end pose, up to max_outside_ns away from the range
  kExtrapolate,  ///< extrapolate with the end segment's velocity, up to max_outside_ns
};

/// Configuration of a Trajectory's behaviour at its ends.
struct TrajectoryConfig {
  OutOfRangePolicy out_of_range = OutOfRangePolicy::kError;
  /// How far outside [first, last] clamp/extrapolate may reach before it is an error. 100 ms is one
  /// LiDAR sweep: enough for the last scan of a log, short enough to catch unsynchronised clocks.
  Stamp max_outside_ns = 100'000'000;
};

/// One timestamped pose of the base in the world, T_W_B(stamp).
struct StampedPose {
  Stamp stamp = 0;
  Pose T_W_B;
};

/// Time-sorted poses T_W_B(t); at(t) interpolates (slerp + lerp) between neighbours.
class Trajectory {
 public:
  Trajectory() = default;
  explicit Trajectory(TrajectoryConfig config) : config_(config) {}
  /// Builds from poses; throws InputError unless stamps are strictly increasing.
  Trajectory(std::vector<StampedPose> poses, TrajectoryConfig config = {});

  /// Appends a pose; its stamp must be later than the last one (InputError otherwise).
  void push_back(Stamp stamp, const Pose& T_W_B);

  /// T_W_B(t), interpolated; out-of-range times follow the configured policy.
  [[nodiscard]] Pose at(Stamp t) const;
  /// As at(), but std::nullopt instead of an exception when t is not covered.
  [[nodiscard]] std::optional<Pose> try_at(Stamp t) const;
  /// T_B(to)_B(from) = T_W_B(to)⁻¹ · T_W_B(from): maps points measured at `from` into the base
  /// frame at time `to` (the motion-compensation term of paper eq. 1).
  [[nodiscard]] Pose relative(Stamp t_to, Stamp t_from) const;
  /// True when at(t) would succeed.
  [[nodiscard]] bool covers(Stamp t) const;

  [[nodiscard]] bool empty() const { return poses_.empty(); }
  [[nodiscard]] std::size_t size() const { return poses_.size(); }
  [[nodiscard]] Stamp start() const;
  [[nodiscard]] Stamp end() const;
  [[nodiscard]] const std::vector<StampedPose>& poses() const { return poses_; }
  [[nodiscard]] const TrajectoryConfig& config() const { return config_; }
  void set_config(const TrajectoryConfig& config) { config_ = config; }

 private:
  std::vector<StampedPose> poses_;
  TrajectoryConfig config_;
};

}  // namespace semfuse
