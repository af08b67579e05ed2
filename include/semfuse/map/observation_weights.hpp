#pragma once
/// Per-point observation weights for SemanticMap::integrate (tempered Bayes, docs/map.md).

#include <cstdint>
#include <span>
#include <vector>

#include "semfuse/core/point_cloud.hpp"
#include "semfuse/map/map_config.hpp"

namespace semfuse::map {

/// One weight per point of `points_S` (in the frame of the sensor that measured them: the range
/// is |p|): 1 up to full_range_m, then (full_range_m / range)^range_exponent, times
/// without_camera where `sources` (SemanticCloud::sources; empty = unknown, no factor) has no
/// camera bit, bounded below by min_weight. A non-finite point gets 1 (the map skips it anyway).
/// Throws InputError when `sources` is neither empty nor one per point, or the weighting is
/// outside its ranges (validate_weighting).
void observation_weights(const PointCloud& points_S, std::span<const std::uint16_t> sources,
                         const ObservationWeighting& weighting, std::vector<float>& out);

/// Throws InputError naming the field when a value is outside its range: full_range_m > 0,
/// range_exponent in [0, 8], without_camera and min_weight in (0, 1].
void validate_weighting(const ObservationWeighting& weighting);

}  // namespace semfuse::map
