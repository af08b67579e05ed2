#pragma once
/// The ground-truth voxel map of a labelled sequence (simulator, sequence folder, SemanticKITTI):
/// every labelled LiDAR return placed in the world frame, majority label per voxel.

#include <cstddef>
#include <memory>
#include <mutex>

#include "semfuse/core/pose.hpp"
#include "semfuse/core/trajectory.hpp"
#include "semfuse/data/sensor_data.hpp"
#include "semfuse/data/source.hpp"

namespace semfuse::eval {

/// Accumulates LiDAR returns with GT labels into a labelled voxel map in the world frame (majority
/// label per voxel). Works on any sequence with GT point labels and poses. add() is thread-safe
/// and the result does not depend on the order of the scans.
class GtVoxelAccumulator {
 public:
  GtVoxelAccumulator(double voxel_size_m, std::size_t classes);
  ~GtVoxelAccumulator();
  /// Adds every labelled point of `scan`, placed with T_W_B(point time) · T_B_L.
  void add(const data::LidarScan& scan, const Trajectory& trajectory, const Pose& T_B_L);
  /// The map, voxels sorted by (ix, iy, iz); ties between labels go to the lower label.
  [[nodiscard]] data::GtVoxelMap result() const;
  [[nodiscard]] std::size_t voxel_count() const;

 private:
  struct Table;
  double voxel_size_m_;
  std::size_t classes_;
  mutable std::mutex mutex_;
  std::unique_ptr<Table> table_;
};

/// Builds the GT voxel map from every labelled scan of `scans` (a Source's scan_pass()).
[[nodiscard]] data::GtVoxelMap accumulate_gt_voxel_map(data::Source& scans, double voxel_size_m,
                                                       std::size_t classes);

}  // namespace semfuse::eval
