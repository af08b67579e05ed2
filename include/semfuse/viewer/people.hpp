#pragma once
/// People found in the semantic map, the rescue use: connected groups of voxels whose arg-max
/// class is "person", with their map position.

#include <Eigen/Core>
#include <cstddef>
#include <vector>

#include "semfuse/core/voxel_key.hpp"

namespace semfuse::viewer {

/// One group of person voxels.
struct Person {
  Eigen::Vector3f position_W = Eigen::Vector3f::Zero();  ///< mean of its voxels' points
  std::size_t voxels = 0;
  float confidence = 0.f;  ///< mean arg-max probability of its voxels
};

/// A person voxel handed to find_people.
struct PersonVoxel {
  VoxelIndex index = VoxelIndex::Zero();
  Eigen::Vector3f mean_W = Eigen::Vector3f::Zero();
  float confidence = 0.f;
};

/// Groups voxels that touch (26-neighbourhood, gaps up to `gap_voxels` empty voxels bridged) and
/// returns the groups of at least `min_voxels` (smaller ones are label noise: a standing person
/// fills some 2 × 2 × 7 voxels of 0.25 m), largest first.
[[nodiscard]] std::vector<Person> find_people(const std::vector<PersonVoxel>& voxels,
                                              int gap_voxels = 1, std::size_t min_voxels = 4);

}  // namespace semfuse::viewer
