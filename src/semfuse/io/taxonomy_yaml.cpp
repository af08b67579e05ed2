#include "semfuse/io/taxonomy_yaml.hpp"

#include <algorithm>
#include <cstdlib>
#include <unordered_set>

#include "semfuse/core/yaml_util.hpp"

namespace semfuse::io {

using namespace semfuse::yaml;  // strict YAML helpers (core/yaml_util.hpp)

namespace {

Rgb parse_color(const YAML::Node& n, const std::string& source, const std::string& class_name) {
  const std::string field = "classes[" + class_name + "].color";
  ensure<InputError>(n.IsSequence() && n.size() == 3,
                     "{}: field '{}' must be a list [r, g, b] of three integers 0-255",
                     where(source, n), field);
  int v[3];
  for (int i = 0; i < 3; ++i) {
    v[i] = as<int>(n[i], source, field, "an integer 0-255");
    ensure<InputError>(v[i] >= 0 && v[i] <= 255, "{}: field '{}' value {} is outside 0-255",
                       where(source, n[i]), field, v[i]);
  }
  return {static_cast<std::uint8_t>(v[0]), static_cast<std::uint8_t>(v[1]),
          static_cast<std::uint8_t>(v[2])};
}

}  // namespace

namespace {

Taxonomy parse_taxonomy_checked(const std::string& yaml_text, const std::string& source) {
  const YamlDocument doc = parse_yaml(yaml_text, source);
  const YAML::Node& root = doc.root;
  check_keys(root, {"name", "classes"}, source, "taxonomy");
  const std::string name = optional<std::string>(root, "name", source, "a string", "custom");
  const YAML::Node classes = root["classes"];
  ensure<InputError>(classes.IsDefined(), "{}: missing required field 'classes'",
                     where(source, root));
  ensure<InputError>(classes.IsSequence() && classes.size() > 0,
                     "{}: field 'classes' must be a non-empty list", where(source, classes));
  std::vector<ClassInfo> infos;
  std::unordered_set<std::string> seen;
  for (const YAML::Node& c : classes) {
    check_keys(c, {"name", "color", "smoothing_alpha", "dynamic", "ignore_in_eval"}, source,
               "classes[]");
    ClassInfo info;
    info.name = required<std::string>(c, "name", source, "a string");
    ensure<InputError>(seen.insert(info.name).second, "{}: duplicate class '{}' in 'classes'",
                       where(source, c), info.name);
    const YAML::Node color = c["color"];
    ensure<InputError>(color.IsDefined(), "{}: class '{}' is missing field 'color'",
                       where(source, c), info.name);
    info.color = parse_color(color, source, info.name);
    info.smoothing_alpha = optional_in_range<float>(c, "smoothing_alpha", source, 0.5f, 0.f, 1.f);
    info.dynamic = optional<bool>(c, "dynamic", source, "true or false", false);
    info.ignore_in_eval = optional<bool>(c, "ignore_in_eval", source, "true or false", false);
    infos.push_back(std::move(info));
  }
  ensure<InputError>(infos.size() <= 255, "{}: {} classes, at most 255 allowed", source,
                     infos.size());
  return Taxonomy(std::move(infos), name);
}

}  // namespace

Taxonomy parse_taxonomy(const std::string& yaml_text, const std::string& source) {
  return with_yaml_errors(source, [&] { return parse_taxonomy_checked(yaml_text, source); });
}

Taxonomy load_taxonomy(const std::filesystem::path& path) {
  return parse_taxonomy(read_text_file(path), path.string());
}

Taxonomy default_taxonomy() {
  static constexpr const char* kText =
#include "default_taxonomy.inc"
      ;
  return parse_taxonomy(kText, "built-in configs/taxonomy/uav15.yaml");
}

namespace {

LabelMapping label_mapping_from_node_checked(const YAML::Node& node, const std::string& source,
                                             const Taxonomy& taxonomy) {
  check_keys(node, {"name", "native_classes", "mapping"}, source, "label mapping");
  const YAML::Node natives = node["native_classes"];
  ensure<InputError>(
      natives.IsDefined() && natives.IsSequence() && natives.size() > 0,
      "{}: field 'native_classes' must be a non-empty list of the model's class names "
      "in output order",
      where(source, natives.IsDefined() ? natives : node));
  std::vector<std::string> names;
  std::unordered_set<std::string> seen;
  for (const YAML::Node& n : natives) {
    names.push_back(as<std::string>(n, source, "native_classes[]", "a class name"));
    ensure<InputError>(seen.insert(names.back()).second,
                       "{}: duplicate native class '{}' in 'native_classes'", where(source, n),
                       names.back());
  }
  const YAML::Node mapping = node["mapping"];
  ensure<InputError>(mapping.IsDefined() && mapping.IsMap(),
                     "{}: field 'mapping' must be a map native class -> taxonomy class (or null)",
                     where(source, mapping.IsDefined() ? mapping : node));
  std::vector<std::optional<Label>> targets(names.size());
  std::vector<bool> given(names.size(), false);
  for (const auto& kv : mapping) {
    const std::string native = kv.first.as<std::string>();
    const auto it = std::find(names.begin(), names.end(), native);
    ensure<InputError>(it != names.end(),
                       "{}: 'mapping' names '{}', which is not in 'native_classes'",
                       where(source, kv.first), native);
    const std::size_t idx = static_cast<std::size_t>(it - names.begin());
    given[idx] = true;
    if (kv.second.IsNull()) continue;  // dropped class
    const std::string target =
        as<std::string>(kv.second, source, "mapping." + native, "a class name");
    const auto label = taxonomy.find(target);
    ensure<InputError>(
        label.has_value(),
        "{}: field 'mapping.{}' names unknown taxonomy class '{}' (taxonomy '{}' has: {})",
        where(source, kv.second), native, target, taxonomy.name(), taxonomy.names_joined());
    targets[idx] = *label;
  }
  for (std::size_t i = 0; i < names.size(); ++i) {
    ensure<InputError>(
        given[i],
        "{}: native class '{}' has no entry in 'mapping' (map it to a taxonomy class "
        "or to null to drop it)",
        where(source, mapping), names[i]);
  }
  return LabelMapping(std::move(names), std::move(targets), taxonomy.size());
}

}  // namespace

LabelMapping label_mapping_from_node(const YAML::Node& node, const std::string& source,
                                     const Taxonomy& taxonomy) {
  return with_yaml_errors(source,
                          [&] { return label_mapping_from_node_checked(node, source, taxonomy); });
}

LabelMapping parse_label_mapping(const std::string& yaml_text, const std::string& source,
                                 const Taxonomy& taxonomy) {
  const YamlDocument doc = parse_yaml(yaml_text, source);
  return label_mapping_from_node(doc.root, source, taxonomy);
}

LabelMapping load_label_mapping(const std::filesystem::path& path, const Taxonomy& taxonomy) {
  const YamlDocument doc = load_yaml_file(path);
  return label_mapping_from_node(doc.root, doc.source, taxonomy);
}

std::filesystem::path config_dir() {
  if (const char* env = std::getenv("SEMFUSE_CONFIG_DIR"); env && *env) return env;
  return std::filesystem::path(SEMFUSE_SOURCE_DIR) / "configs";
}

std::filesystem::path resolve_models_root(const std::string& cli_value) {
  if (!cli_value.empty()) return cli_value;
  if (const char* env = std::getenv("SEMFUSE_MODELS_ROOT"); env && *env) return env;
  return std::filesystem::path(SEMFUSE_SOURCE_DIR).parent_path() / "shared" / "data";
}

}  // namespace semfuse::io
