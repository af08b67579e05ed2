#include "semfuse/map/observation_weights.hpp"

#include <cmath>

#include "semfuse/core/error.hpp"
#include "semfuse/core/semantic_cloud.hpp"

namespace semfuse::map {

void validate_weighting(const ObservationWeighting& w) {
  ensure<InputError>(std::isfinite(w.full_range_m) && w.full_range_m > 0.f,
                     "map.observation_weight.full_range_m = {} (expected > 0)", w.full_range_m);
  ensure<InputError>(w.range_exponent >= 0.f && w.range_exponent <= 8.f,
                     "map.observation_weight.range_exponent = {} (expected 0..8)",
                     w.range_exponent);
  ensure<InputError>(w.without_camera > 0.f && w.without_camera <= 1.f,
                     "map.observation_weight.without_camera = {} (expected in (0, 1])",
                     w.without_camera);
  ensure<InputError>(w.min_weight > 0.f && w.min_weight <= 1.f,
                     "map.observation_weight.min_weight = {} (expected in (0, 1])", w.min_weight);
}

void observation_weights(const PointCloud& points_S, std::span<const std::uint16_t> sources,
                         const ObservationWeighting& weighting, std::vector<float>& out) {
  validate_weighting(weighting);
  const std::size_t n = points_S.size();
  ensure<InputError>(sources.empty() || sources.size() == n,
                     "observation weights: {} source masks for {} points", sources.size(), n);
  out.resize(n);
  const float r0_sq = weighting.full_range_m * weighting.full_range_m;
  const float half_k = 0.5f * weighting.range_exponent;
  const bool square = weighting.range_exponent == 2.f;  // the default: no pow per point
  const auto camera_bits = static_cast<std::uint16_t>(~std::uint16_t{kSourceLidar});
  for (std::size_t i = 0; i < n; ++i) {
    const float r_sq = points_S.point(i).squaredNorm();
    if (!std::isfinite(r_sq)) {
      out[i] = 1.f;
      continue;
    }
    float w = 1.f;
    if (r_sq > r0_sq) {
      const float q = r0_sq / r_sq;  // (r0 / r)^2
      w = square ? q : std::pow(q, half_k);
    }
    if (!sources.empty() && (sources[i] & camera_bits) == 0) w *= weighting.without_camera;
    out[i] = std::max(w, weighting.min_weight);
  }
}

}  // namespace semfuse::map
