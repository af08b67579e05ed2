// The UAV flight: a random walk over the street graph, smoothed into a curve, flown with a
// varying speed (slower in turns), swaying sideways and in altitude, with yaw oscillating around
// the flight direction and roll/pitch from the accelerations (a multicopter tilts its thrust).

#include <Eigen/Geometry>
#include <algorithm>
#include <array>
#include <cmath>
#include <numbers>

#include "semfuse/core/error.hpp"
#include "semfuse/sim/random.hpp"
#include "semfuse/sim/scene.hpp"

namespace semfuse::sim {

namespace {

constexpr double kTwoPi = 2.0 * std::numbers::pi;
constexpr double kGravity = 9.81;

/// Moving average over ±half samples (ends clamped), applied in place.
template <typename T>
void smooth(std::vector<T>& v, int half) {
  if (v.size() < 3 || half < 1) return;
  std::vector<T> out(v.size());
  const int n = static_cast<int>(v.size());
  for (int i = 0; i < n; ++i) {
    T acc = v[i] * 0.0;
    for (int k = -half; k <= half; ++k) acc += v[std::clamp(i + k, 0, n - 1)];
    out[i] = acc / static_cast<double>(2 * half + 1);
  }
  v.swap(out);
}

using Vec2s = std::vector<Eigen::Vector2d>;

/// Step 1: a random walk over the street intersections (no U-turns, preferring to go straight)
/// until it is `needed_m` long; returns the corners.
Vec2s corner_walk(const std::vector<double>& sx, const std::vector<double>& sy, double needed_m,
                  Rng& rng) {
  struct Step {
    int di, dj;
  };
  const int nx = static_cast<int>(sx.size()), ny = static_cast<int>(sy.size());
  int ci = rng.uniform_int(0, nx - 1), cj = rng.uniform_int(0, ny - 1);
  int di = 0, dj = 0;
  Vec2s corners = {{sx[ci], sy[cj]}};
  double length = 0.0;
  while (length < needed_m) {
    std::vector<Step> options;
    for (Step st : {Step{1, 0}, Step{-1, 0}, Step{0, 1}, Step{0, -1}}) {
      const int ni = ci + st.di, nj = cj + st.dj;
      if (ni < 0 || nj < 0 || ni >= nx || nj >= ny) continue;
      if (st.di == -di && st.dj == -dj && (di != 0 || dj != 0)) continue;  // no U-turn
      options.push_back(st);
    }
    if (options.empty()) options.push_back({-di, -dj});
    Step pick = options[rng.next() % options.size()];
    for (const Step& st : options) {
      if (st.di == di && st.dj == dj && rng.bernoulli(0.45)) pick = st;
    }
    ci += pick.di;
    cj += pick.dj;
    di = pick.di;
    dj = pick.dj;
    corners.emplace_back(sx[ci], sy[cj]);
    length += (corners.back() - corners[corners.size() - 2]).norm();
  }
  return corners;
}

/// Step 2: dense samples every 0.5 m, smoothed (two passes of ±6 m ≈ Gaussian): rounded corners.
Vec2s rounded_path(const Vec2s& corners) {
  constexpr double kStep = 0.5;
  Vec2s path;
  for (std::size_t k = 0; k + 1 < corners.size(); ++k) {
    const Eigen::Vector2d a = corners[k], b = corners[k + 1];
    const int n = static_cast<int>(std::ceil((b - a).norm() / kStep));
    for (int i = 0; i < n; ++i) path.push_back(a + (b - a) * (static_cast<double>(i) / n));
  }
  path.push_back(corners.back());
  smooth(path, 12);
  smooth(path, 12);
  return path;
}

/// Step 3: the time at each path sample, from a smooth random speed profile limited by the
/// lateral acceleration in turns.
std::vector<double> sample_times(const Vec2s& path, const UavTrajectoryConfig& cfg, Rng& rng) {
  const std::size_t n = path.size();
  std::vector<double> arc(n, 0.0);
  for (std::size_t i = 1; i < n; ++i) arc[i] = arc[i - 1] + (path[i] - path[i - 1]).norm();
  std::vector<double> speed(n);
  const double p1 = rng.uniform(0, kTwoPi), p2 = rng.uniform(0, kTwoPi);
  for (std::size_t i = 0; i < n; ++i) {
    const std::size_t a = i == 0 ? 0 : i - 1, b = std::min(n - 1, i + 1);
    const Eigen::Vector2d t0 = path[std::min(n - 1, a + 1)] - path[a];
    const Eigen::Vector2d t1 = path[b] - path[b == 0 ? 0 : b - 1];
    const double ang = std::abs(std::atan2(t0.x() * t1.y() - t0.y() * t1.x(), t0.dot(t1)));
    const double ds = std::max(1e-6, 0.5 * (t0.norm() + t1.norm()));
    const double curvature = ang / ds;
    const double w = 0.5 + 0.5 * (0.6 * std::sin(kTwoPi * arc[i] / 70.0 + p1) +
                                  0.4 * std::sin(kTwoPi * arc[i] / 31.0 + p2));
    double v = cfg.speed_min_mps + (cfg.speed_max_mps - cfg.speed_min_mps) * w;
    v = std::min(v, std::sqrt(cfg.lateral_accel_max_mps2 / std::max(curvature, 1e-4)));
    speed[i] = std::max(v, 0.5 * cfg.speed_min_mps);
  }
  smooth(speed, 10);
  smooth(speed, 10);
  std::vector<double> time(n, 0.0);
  for (std::size_t i = 1; i < n; ++i) {
    time[i] = time[i - 1] + (arc[i] - arc[i - 1]) / (0.5 * (speed[i] + speed[i - 1]));
  }
  return time;
}

/// Sideways, vertical, yaw and vibration sway: sums of two sines with random phases.
struct Sway {
  explicit Sway(Rng& rng) {
    for (double& ph : phase) ph = rng.uniform(0, kTwoPi);  // lateral, z, yaw, vibration pairs
  }
  std::array<double, 8> phase{};
};

struct Sample {
  Eigen::Vector3d p;
  double yaw;
};

/// Step 4: position on the path at time t plus the sway; yaw from the path tangent plus sway.
Sample sample_at(const Vec2s& path, const std::vector<double>& time, double t,
                 const UavTrajectoryConfig& cfg, const Sway& sw) {
  const std::size_t n = path.size();
  const auto it = std::upper_bound(time.begin(), time.end(), t);
  const std::size_t i =
      std::clamp<std::size_t>(static_cast<std::size_t>(it - time.begin()), 1, n - 1);
  const double f = std::clamp((t - time[i - 1]) / std::max(1e-9, time[i] - time[i - 1]), 0.0, 1.0);
  const Eigen::Vector2d xy = path[i - 1] + f * (path[i] - path[i - 1]);
  const std::size_t a = i >= 4 ? i - 4 : 0, b = std::min(n - 1, i + 4);
  const Eigen::Vector2d tan = (path[b] - path[a]).normalized();
  const Eigen::Vector2d normal(-tan.y(), tan.x());
  const auto& ph = sw.phase;
  const double z_mid = 0.5 * (cfg.altitude_min_m + cfg.altitude_max_m);
  const double z_amp = 0.5 * (cfg.altitude_max_m - cfg.altitude_min_m);
  const double yaw_amp = cfg.yaw_sway_deg * std::numbers::pi / 180.0;
  const double lateral = cfg.lateral_max_m * (0.7 * std::sin(kTwoPi * t / 17.0 + ph[0]) +
                                              0.3 * std::sin(kTwoPi * t / 7.3 + ph[1]));
  const double z = z_mid + z_amp * (0.65 * std::sin(kTwoPi * t / 29.0 + ph[2]) +
                                    0.35 * std::sin(kTwoPi * t / 11.0 + ph[3]));
  const Eigen::Vector2d q = xy + lateral * normal;
  const double yaw =
      std::atan2(tan.y(), tan.x()) + yaw_amp * (0.7 * std::sin(kTwoPi * t / 13.0 + ph[4]) +
                                                0.3 * std::sin(kTwoPi * t / 5.9 + ph[5]));
  return {{q.x(), q.y(), z}, yaw};
}

/// Step 5: roll and pitch from the horizontal acceleration (finite differences over 0.1 s, a
/// multicopter tilts its thrust), smoothed.
std::vector<Eigen::Vector2d> tilt_from_acceleration(const std::vector<Sample>& samples, double dt) {
  const std::size_t count = samples.size();
  const int h = std::max(1, static_cast<int>(std::lround(0.1 / dt)));
  std::vector<Eigen::Vector2d> tilt(count);
  for (std::size_t k = 0; k < count; ++k) {
    const std::size_t a = k >= static_cast<std::size_t>(h) ? k - h : 0;
    const std::size_t b = std::min(count - 1, k + h);
    const std::size_t m = std::clamp<std::size_t>(k, a + 1, b - 1);
    const double ta = static_cast<double>(m - a) * dt, tb = static_cast<double>(b - m) * dt;
    const Eigen::Vector3d va = (samples[m].p - samples[a].p) / ta;
    const Eigen::Vector3d vb = (samples[b].p - samples[m].p) / tb;
    const Eigen::Vector3d acc = (vb - va) / (0.5 * (ta + tb));
    const double c = std::cos(samples[k].yaw), s = std::sin(samples[k].yaw);
    const double a_fwd = c * acc.x() + s * acc.y(), a_left = -s * acc.x() + c * acc.y();
    tilt[k] = {-std::atan2(a_left, kGravity + acc.z()), std::atan2(a_fwd, kGravity + acc.z())};
  }
  smooth(tilt, h / 2);
  return tilt;
}

void check_config(const Scene& scene, const UavTrajectoryConfig& cfg, double seconds) {
  ensure<InputError>(seconds > 0, "trajectory: duration must be > 0 s, got {}", seconds);
  ensure<InputError>(cfg.altitude_min_m > 0 && cfg.altitude_max_m >= cfg.altitude_min_m,
                     "trajectory: need 0 < altitude_min_m <= altitude_max_m, got {} / {}",
                     cfg.altitude_min_m, cfg.altitude_max_m);
  ensure<InputError>(cfg.speed_min_mps > 0 && cfg.speed_max_mps >= cfg.speed_min_mps,
                     "trajectory: need 0 < speed_min_mps <= speed_max_mps, got {} / {}",
                     cfg.speed_min_mps, cfg.speed_max_mps);
  ensure<InputError>(cfg.pose_rate_hz >= 20, "trajectory: pose_rate_hz must be >= 20, got {}",
                     cfg.pose_rate_hz);
  ensure<InputError>(scene.streets.street_x.size() >= 2 && scene.streets.street_y.size() >= 2,
                     "trajectory: scene has no street grid");
}

}  // namespace

Trajectory generate_uav_trajectory(const Scene& scene, const UavTrajectoryConfig& cfg,
                                   std::uint64_t seed, Stamp start, double seconds) {
  check_config(scene, cfg, seconds);
  Rng rng(hash2(seed, 0x7a1ec));
  const double margin_s = 0.5;  // poses before and after the flight for interpolation
  const double total_s = seconds + 2.0 * margin_s;
  const double needed_m = cfg.speed_max_mps * total_s + 80.0;
  const Vec2s path =
      rounded_path(corner_walk(scene.streets.street_x, scene.streets.street_y, needed_m, rng));
  const std::vector<double> time = sample_times(path, cfg, rng);
  ensure<Error>(time.back() >= total_s, "trajectory: internal error, path too short");

  const double dt = 1.0 / cfg.pose_rate_hz;
  const std::size_t count = static_cast<std::size_t>(std::ceil(total_s / dt)) + 1;
  const Sway sway(rng);
  std::vector<Sample> samples(count);
  for (std::size_t k = 0; k < count; ++k) {
    samples[k] = sample_at(path, time, static_cast<double>(k) * dt, cfg, sway);
  }
  for (std::size_t k = 1; k < count; ++k) {  // unwrap yaw (the tangent angle jumps at ±π)
    samples[k].yaw =
        samples[k - 1].yaw + std::remainder(samples[k].yaw - samples[k - 1].yaw, kTwoPi);
  }
  const std::vector<Eigen::Vector2d> tilt = tilt_from_acceleration(samples, dt);
  const double vib = cfg.vibration_deg * std::numbers::pi / 180.0;
  std::vector<StampedPose> poses(count);
  for (std::size_t k = 0; k < count; ++k) {
    const double t = static_cast<double>(k) * dt;
    const double roll = tilt[k].x() + vib * std::sin(kTwoPi * 7.0 * t + sway.phase[6]);
    const double pitch = tilt[k].y() + vib * std::sin(kTwoPi * 11.0 * t + sway.phase[7]);
    poses[k].stamp = start - from_seconds(margin_s) + from_seconds(t);
    poses[k].T_W_B = Pose::from_rpy(roll, pitch, samples[k].yaw, samples[k].p);
  }
  return Trajectory(std::move(poses));
}

}  // namespace semfuse::sim
