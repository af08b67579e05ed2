#pragma once
/// SemanticKITTI per-point labels (.label: uint32 per point, lower 16 bits semantic id, upper 16
/// instance id) and the remapping raw id → learning class (semantic-kitti.yaml) → taxonomy.

#include <cstdint>
#include <filesystem>
#include <string>
#include <unordered_map>
#include <vector>

#include "semfuse/core/probabilities.hpp"
#include "semfuse/core/taxonomy.hpp"

namespace semfuse::io {

/// Reads a .label file; InputError when its size is not 4 × `expected_points` (if given > 0).
[[nodiscard]] std::vector<std::uint32_t> read_semantickitti_label(const std::filesystem::path& path,
                                                                  std::size_t expected_points = 0);

/// Raw SemanticKITTI ids → taxonomy labels.
struct SemanticKittiMapping {
  std::vector<std::string> learning_names;          ///< learning class i's name
  std::unordered_map<std::uint32_t, int> learning;  ///< raw id → learning class
  std::vector<Label> learning_to_taxonomy;          ///< learning class → taxonomy label
  Label unknown = 0;                                ///< label of raw ids not in the map

  /// Taxonomy label of a raw .label entry (the instance bits are masked off).
  [[nodiscard]] Label map(std::uint32_t raw) const;
  /// Maps a whole label file.
  [[nodiscard]] std::vector<Label> map(const std::vector<std::uint32_t>& raw) const;
};

/// Loads semantic-kitti.yaml (keys labels, learning_map, learning_map_inv) and maps the learning
/// classes into `taxonomy` by name (car→car, motorcycle→bicycle, bicyclist→person, parking→road,
/// fence→barrier, trunk→vegetation, other-ground→terrain, other-vehicle/bus→truck, ...); classes
/// without a counterpart go to the taxonomy's ignore label. InputError names file and key.
[[nodiscard]] SemanticKittiMapping load_semantickitti_mapping(const std::filesystem::path& yaml,
                                                              const Taxonomy& taxonomy);

}  // namespace semfuse::io
