#pragma once
/// Binary little-endian PLY files (Open3D, CloudCompare and MeshLab read them).

#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "semfuse/core/semantic_cloud.hpp"
#include "semfuse/core/taxonomy.hpp"

namespace semfuse::io {

/// Options of write_semantic_ply().
struct SemanticPlyOptions {
  bool with_probabilities = false;  ///< add one float property `prob_<class>` per class
  bool with_sources = false;        ///< add `sources` (ushort bit mask, see SourceBit)
  bool with_intensity = false;      ///< add `intensity` (float) when the cloud has it
};

/// Writes `x y z` (float), `label` (uchar), `red green blue` (uchar, taxonomy colour),
/// `confidence` (float, the arg-max probability) and the options' extras, atomically.
/// The header carries `comment class <index> <name>` for every taxonomy class.
void write_semantic_ply(const std::filesystem::path& path, const SemanticCloud& cloud,
                        const Taxonomy& taxonomy, const SemanticPlyOptions& options = {});

/// A PLY file read back: vertex properties by name, as double columns.
struct PlyData {
  std::vector<std::string> comments;
  std::vector<std::string> property_names;
  std::vector<std::string> property_types;
  std::vector<std::vector<double>> columns;  ///< one per property, vertex_count values each
  std::size_t vertex_count = 0;
  /// Column of a property; throws InputError if absent.
  [[nodiscard]] const std::vector<double>& column(const std::string& name) const;
  [[nodiscard]] bool has(const std::string& name) const;
};

/// Reads a binary little-endian or ASCII PLY with one `vertex` element of scalar properties.
/// InputError names the file and what is wrong (truncated, unknown type, ...).
[[nodiscard]] PlyData read_ply(const std::filesystem::path& path);

/// Points and labels of a labelled cloud (write_semantic_ply, or any PLY with x, y, z, label).
struct LabelledPoints {
  PointCloud points;
  std::vector<Label> labels;
};
/// Reads x, y, z and label of every vertex; InputError names the file and a missing property
/// or a label outside 0..255.
[[nodiscard]] LabelledPoints read_labelled_ply(const std::filesystem::path& path);

}  // namespace semfuse::io
