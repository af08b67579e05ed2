#pragma once
/// Naive reference of CloudFusion: every point, every camera, in double precision, with its own
/// capture time through Trajectory::relative (no time bins, no sorting, no compaction). The fast
/// path is checked against it; the rules are the ones in docs/cloud-fusion.md.

#include <span>

#include "semfuse/fusion/cloud_fusion.hpp"

namespace semfuse::fusion::testing {

/// Per-point reference of CloudFusion::fuse with the same config and the same result layout.
/// Camera stats `in_view` count all in-image points (the fast path counts only the box region
/// for cameras with boxes only).
[[nodiscard]] CloudFusionResult naive_cloud_fusion(const CloudFusionConfig& config,
                                                   std::size_t num_classes,
                                                   const PointCloud& points_L,
                                                   const ClassProbabilities* lidar_probabilities,
                                                   const Trajectory& T_W_B, const Pose& T_B_L,
                                                   std::span<const CameraObservation> cameras);

}  // namespace semfuse::fusion::testing
