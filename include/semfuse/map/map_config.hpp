#pragma once
/// Configuration of SemanticMap (configs/default.yaml, section map).

#include <cstdint>

namespace semfuse::map {

/// Which time horizons a map keeps.
enum class HorizonMode : std::uint8_t {
  infinite,  ///< fuse every scan into one estimate per voxel (no window)
  window,    ///< only the window of recent scans; scans leaving it are dropped
  both       ///< window, and scans leaving it are folded into the infinite estimate
};

/// The horizon a query asks for.
enum class Horizon : std::uint8_t {
  infinite,  ///< all scans ever integrated (modes infinite and both)
  window     ///< the scans in the voxel's window (modes window and both)
};

/// What happens to a voxel not observed within the horizon (window modes).
enum class OutsideHorizon : std::uint8_t {
  free,         ///< window-only: the voxel is erased; both: its window is folded and emptied
  report_empty  ///< the voxel is kept, window queries report it as empty until seen again
};

/// What integrate() does with bad points (NaN/Inf coordinates, bad probability rows).
enum class BadInput : std::uint8_t {
  skip,  ///< skip the point and count it in IntegrateResult
  error  ///< throw InputError naming the first bad point; the map is left untouched
};

/// Upper bound of MapConfig::window_seconds (11.6 days; the pipeline config has the same bound).
inline constexpr double kMaxWindowSeconds = 1e6;

/// Configuration of a SemanticMap (flat, with defaults).
struct MapConfig {
  float voxel_size_m = 0.25f;  ///< voxel edge length (the paper's 0.25 m)
  HorizonMode mode = HorizonMode::infinite;
  /// Window length n: a voxel keeps the last n scans that observed it (paper deque; 1..255).
  std::uint32_t window_scans = 10;
  /// When > 0, scans older than (latest stamp − window_seconds) also leave the window, and the
  /// horizon of a voxel is measured in seconds instead of map scans. 0 = off.
  double window_seconds = 0.0;
  /// Voxels not observed within the horizon (last window_scans map scans, or window_seconds).
  OutsideHorizon outside_horizon = OutsideHorizon::free;
  /// Clamp each class log-probability from below at log(clamp_min_probability) after every
  /// update (like OctoMap's clamping thresholds) so the map can follow change. Off by default:
  /// then fusion is plain Bayes (up to the 16-bit storage floor of about −512 nats).
  bool clamp = false;
  float clamp_min_probability = 1e-3f;  ///< used when clamp is on; in (0, 1/num_classes)
  /// A probability row is bad if a value is < 0, non-finite, or the row sum is off 1 by more.
  float probability_sum_tolerance = 1e-2f;
  BadInput bad_input = BadInput::skip;
  int num_threads = 1;  ///< threads of the per-block update phase (a TBB arena owned by the map)
};

/// Observation weights for tempered Bayesian fusion (observation_weights(), docs/map.md): how
/// far each point of a scan moves the map. The paper fuses every observation with weight 1; a
/// LiDAR network is less reliable far away and where no camera confirms it. The values are the
/// ones chosen on the validation seeds (the pipeline turns them on by default).
struct ObservationWeighting {
  bool enabled = false;         ///< false: every weight 1 (plain Bayes, the paper)
  float full_range_m = 10.f;    ///< weight 1 up to this range from the sensor
  float range_exponent = 2.f;   ///< beyond: (full_range_m / range)^range_exponent
  float without_camera = 0.3f;  ///< factor for points no camera contributed to (sources)
  float min_weight = 0.05f;     ///< lower bound of every weight, in (0, 1]
};

}  // namespace semfuse::map
