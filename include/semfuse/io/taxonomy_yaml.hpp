#pragma once
/// Taxonomy and label-mapping files (YAML). Formats are documented in configs/taxonomy/uav15.yaml
/// and configs/mappings/*.yaml.

#include <filesystem>
#include <string>

#include <yaml-cpp/yaml.h>

#include "semfuse/core/taxonomy.hpp"

namespace semfuse::io {

/// Parses a taxonomy from YAML text; `source` names it in error messages.
[[nodiscard]] Taxonomy parse_taxonomy(const std::string& yaml_text, const std::string& source);
/// Loads a taxonomy file; InputError names the file, line and field of any problem.
[[nodiscard]] Taxonomy load_taxonomy(const std::filesystem::path& path);
/// The built-in default taxonomy (configs/taxonomy/uav15.yaml, compiled in).
[[nodiscard]] Taxonomy default_taxonomy();

/// Parses a label mapping: native classes of a model → taxonomy classes.
[[nodiscard]] LabelMapping parse_label_mapping(const std::string& yaml_text,
                                               const std::string& source, const Taxonomy& taxonomy);
/// Loads a label-mapping file.
[[nodiscard]] LabelMapping load_label_mapping(const std::filesystem::path& path,
                                              const Taxonomy& taxonomy);
/// Builds a mapping from a YAML node (used inside model manifests); `source` names the file.
[[nodiscard]] LabelMapping label_mapping_from_node(const YAML::Node& node,
                                                   const std::string& source,
                                                   const Taxonomy& taxonomy);

/// Folder of the project's configs/ (from $SEMFUSE_CONFIG_DIR, else the source tree it was built
/// from).
[[nodiscard]] std::filesystem::path config_dir();

/// Models root: `cli_value` if not empty, else $SEMFUSE_MODELS_ROOT, else ../shared/data next to
/// the repository this was built from.
[[nodiscard]] std::filesystem::path resolve_models_root(const std::string& cli_value = {});

}  // namespace semfuse::io
