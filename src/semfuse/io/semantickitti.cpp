#include "semfuse/io/semantickitti.hpp"

#include <fstream>
#include <map>

#include "semfuse/core/error.hpp"
#include "semfuse/core/yaml_util.hpp"

namespace semfuse::io {

using namespace semfuse::yaml;  // strict YAML helpers (core/yaml_util.hpp)
namespace fs = std::filesystem;

namespace {
constexpr int kMaxLearningClass = 1023;  // SemanticKITTI has 20 learning classes
}  // namespace

std::vector<std::uint32_t> read_semantickitti_label(const fs::path& path,
                                                    std::size_t expected_points) {
  std::ifstream in(path, std::ios::binary | std::ios::ate);
  ensure<InputError>(in.good(), "SemanticKITTI labels '{}' cannot be read", path.string());
  const auto bytes = static_cast<std::size_t>(in.tellg());
  ensure<InputError>(bytes % 4 == 0, "SemanticKITTI labels '{}': {} bytes is not a multiple of 4",
                     path.string(), bytes);
  ensure<InputError>(expected_points == 0 || bytes / 4 == expected_points,
                     "SemanticKITTI labels '{}' hold {} labels but the scan has {} points",
                     path.string(), bytes / 4, expected_points);
  std::vector<std::uint32_t> v(bytes / 4);
  in.seekg(0);
  in.read(reinterpret_cast<char*>(v.data()), static_cast<std::streamsize>(bytes));
  ensure<InputError>(in.good(), "SemanticKITTI labels '{}': read failed", path.string());
  return v;
}

Label SemanticKittiMapping::map(std::uint32_t raw) const {
  const auto it = learning.find(raw & 0xFFFFu);
  if (it == learning.end() || it->second < 0 ||
      static_cast<std::size_t>(it->second) >= learning_to_taxonomy.size()) {
    return unknown;
  }
  return learning_to_taxonomy[static_cast<std::size_t>(it->second)];
}

std::vector<Label> SemanticKittiMapping::map(const std::vector<std::uint32_t>& raw) const {
  std::vector<Label> out(raw.size());
  for (std::size_t i = 0; i < raw.size(); ++i) out[i] = map(raw[i]);
  return out;
}

namespace {

SemanticKittiMapping load_semantickitti_mapping_checked(const fs::path& yaml,
                                                        const Taxonomy& taxonomy) {
  const YamlDocument doc = load_yaml_file(yaml);
  const YAML::Node& root = doc.root;
  ensure<InputError>(is_map(root), "{}: expected a map with labels, learning_map, learning_map_inv",
                     doc.source);
  for (const char* key : {"labels", "learning_map", "learning_map_inv"}) {
    ensure<InputError>(is_map(root[key]), "{}: missing map '{}'", doc.source, key);
  }
  SemanticKittiMapping m;
  const auto ign = taxonomy.ignore_label();
  m.unknown = ign ? *ign : Label(0);
  std::map<int, std::string> raw_names;
  for (const auto& kv : root["labels"]) {
    raw_names[as<int>(kv.first, doc.source, "labels", "an integer id")] =
        as<std::string>(kv.second, doc.source, "labels", "a class name");
  }
  int max_learning = -1;
  for (const auto& kv : root["learning_map"]) {
    const auto raw = as<int>(kv.first, doc.source, "learning_map", "an integer id");
    const auto l = as<int>(kv.second, doc.source, "learning_map", "an integer class");
    // The class list is allocated from the largest class: bound it (2^31 − 1 took all memory).
    ensure<InputError>(l >= -1 && l <= kMaxLearningClass,
                       "{}: field 'learning_map': class {} of raw id {} is outside -1..{}",
                       where(doc.source, kv.second), l, raw, kMaxLearningClass);
    m.learning[static_cast<std::uint32_t>(raw)] = l;
    max_learning = std::max(max_learning, l);
  }
  m.learning_names.assign(static_cast<std::size_t>(max_learning + 1), "unlabeled");
  for (const auto& kv : root["learning_map_inv"]) {
    const auto l = as<int>(kv.first, doc.source, "learning_map_inv", "an integer class");
    const auto raw = as<int>(kv.second, doc.source, "learning_map_inv", "an integer id");
    if (l >= 0 && l <= max_learning && raw_names.count(raw)) {
      m.learning_names[static_cast<std::size_t>(l)] = raw_names[raw];
    }
  }
  const std::map<std::string, std::string> synonyms = {
      {"motorcycle", "bicycle"}, {"bicyclist", "person"},     {"motorcyclist", "person"},
      {"parking", "road"},       {"lane-marking", "road"},    {"fence", "barrier"},
      {"trunk", "vegetation"},   {"other-ground", "terrain"}, {"other-vehicle", "truck"},
      {"bus", "truck"},          {"on-rails", "truck"},       {"other-structure", "building"},
      {"other-object", "object"}};
  m.learning_to_taxonomy.resize(m.learning_names.size(), m.unknown);
  for (std::size_t l = 0; l < m.learning_names.size(); ++l) {
    std::string name = m.learning_names[l];
    if (auto t = taxonomy.find(name)) {
      m.learning_to_taxonomy[l] = *t;
    } else if (const auto s = synonyms.find(name); s != synonyms.end()) {
      if (auto t2 = taxonomy.find(s->second)) m.learning_to_taxonomy[l] = *t2;
    }
  }
  return m;
}

}  // namespace

SemanticKittiMapping load_semantickitti_mapping(const fs::path& yaml, const Taxonomy& taxonomy) {
  return with_yaml_errors(yaml.string(),
                          [&] { return load_semantickitti_mapping_checked(yaml, taxonomy); });
}

}  // namespace semfuse::io
