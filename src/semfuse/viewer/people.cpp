#include "semfuse/viewer/people.hpp"

#include <algorithm>
#include <numeric>
#include <unordered_map>

namespace semfuse::viewer {

namespace {

/// Union-find root with path halving.
std::size_t root_of(std::vector<std::size_t>& parent, std::size_t i) {
  while (parent[i] != i) {
    parent[i] = parent[parent[i]];
    i = parent[i];
  }
  return i;
}

std::uint64_t key_of(const VoxelIndex& v) { return pack_voxel_key(v.x(), v.y(), v.z()); }

/// Joins every voxel with the voxels within `reach` along each axis.
std::vector<std::size_t> group_roots(const std::vector<PersonVoxel>& voxels, int reach) {
  std::unordered_map<std::uint64_t, std::size_t> by_key;
  for (std::size_t i = 0; i < voxels.size(); ++i) by_key.emplace(key_of(voxels[i].index), i);
  std::vector<std::size_t> parent(voxels.size());
  std::iota(parent.begin(), parent.end(), std::size_t{0});
  for (std::size_t i = 0; i < voxels.size(); ++i) {
    const VoxelIndex& c = voxels[i].index;
    for (int dx = -reach; dx <= reach; ++dx) {
      for (int dy = -reach; dy <= reach; ++dy) {
        for (int dz = -reach; dz <= reach; ++dz) {
          const VoxelIndex n = c + VoxelIndex(dx, dy, dz);
          if (!voxel_in_key_range(n.x(), n.y(), n.z())) continue;
          const auto it = by_key.find(key_of(n));
          if (it != by_key.end()) parent[root_of(parent, i)] = root_of(parent, it->second);
        }
      }
    }
  }
  for (std::size_t i = 0; i < voxels.size(); ++i) parent[i] = root_of(parent, i);
  return parent;
}

}  // namespace

std::vector<Person> find_people(const std::vector<PersonVoxel>& voxels, int gap_voxels,
                                std::size_t min_voxels) {
  const std::vector<std::size_t> roots = group_roots(voxels, std::max(0, gap_voxels) + 1);
  std::unordered_map<std::size_t, Person> groups;
  for (std::size_t i = 0; i < voxels.size(); ++i) {
    Person& p = groups[roots[i]];
    p.position_W += voxels[i].mean_W;
    p.confidence += voxels[i].confidence;
    ++p.voxels;
  }
  std::vector<Person> out;
  for (auto& [root, p] : groups) {
    if (p.voxels < min_voxels) continue;
    p.position_W /= static_cast<float>(p.voxels);
    p.confidence /= static_cast<float>(p.voxels);
    out.push_back(p);
  }
  std::sort(out.begin(), out.end(), [](const Person& a, const Person& b) {
    if (a.voxels != b.voxels) return a.voxels > b.voxels;
    return a.position_W.x() < b.position_W.x();
  });
  return out;
}

}  // namespace semfuse::viewer
