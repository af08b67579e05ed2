#pragma once
/// Strict YAML reading for configs: every error names the file, line and key, and says what was
/// expected. Unknown keys are errors (a typo must not silently fall back to a default).

#include <yaml-cpp/yaml.h>

#include <filesystem>
#include <initializer_list>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "semfuse/core/error.hpp"

namespace semfuse::yaml {

/// A YAML document together with the name of the file it came from.
struct YamlDocument {
  YAML::Node root;
  std::string source;  ///< file path (or a description for in-memory text)
};

/// Reads and parses a YAML file; InputError names the file (and line for syntax errors).
[[nodiscard]] YamlDocument load_yaml_file(const std::filesystem::path& path);
/// Whole file as text; InputError naming the path when it is missing or unreadable.
[[nodiscard]] std::string read_text_file(const std::filesystem::path& path);
/// Parses YAML text; `source` names it in errors.
[[nodiscard]] YamlDocument parse_yaml(const std::string& text, const std::string& source);

/// Whether `node` is a map / a list. Unlike node.IsMap(), false (not YAML::InvalidNode) for the
/// missing key of a const node.
[[nodiscard]] inline bool is_map(const YAML::Node& node) {
  return node.IsDefined() && node.IsMap();
}
[[nodiscard]] inline bool is_list(const YAML::Node& node) {
  return node.IsDefined() && node.IsSequence();
}

/// "file:line" of a node (1-based line), for messages.
[[nodiscard]] std::string where(const std::string& source, const YAML::Node& node);

/// Throws InputError unless `node` is a map whose keys are all in `allowed`.
void check_keys(const YAML::Node& node, std::initializer_list<std::string_view> allowed,
                const std::string& source, std::string_view context);
void check_keys(const YAML::Node& node, const std::vector<std::string>& allowed,
                const std::string& source, std::string_view context);

/// Converts `node` (the value of `key`) to T, or throws InputError naming file, line, key and type.
template <typename T>
[[nodiscard]] T as(const YAML::Node& node, const std::string& source, std::string_view key,
                   std::string_view expected_type) {
  try {
    return node.as<T>();
  } catch (const YAML::Exception&) {
    std::string got = !node.IsDefined()   ? std::string("nothing")
                      : node.IsScalar()   ? "'" + node.Scalar() + "'"
                      : node.IsSequence() ? std::string("a list")
                      : node.IsMap()      ? std::string("a map")
                                          : std::string("nothing");
    fail<InputError>("{}: field '{}' must be {}, got {}", where(source, node), key, expected_type,
                     got);
  }
}

/// map[key] as T; InputError when absent.
template <typename T>
[[nodiscard]] T required(const YAML::Node& map, std::string_view key, const std::string& source,
                         std::string_view expected_type) {
  ensure<InputError>(is_map(map), "{}: expected a map with field '{}' ({})", where(source, map),
                     key, expected_type);
  const YAML::Node n = map[std::string(key)];
  ensure<InputError>(n.IsDefined() && !n.IsNull(), "{}: missing required field '{}' ({})",
                     where(source, map), key, expected_type);
  return as<T>(n, source, key, expected_type);
}

/// map[key] as T, or `fallback` when absent.
template <typename T>
[[nodiscard]] T optional(const YAML::Node& map, std::string_view key, const std::string& source,
                         std::string_view expected_type, T fallback) {
  ensure<InputError>(is_map(map), "{}: expected a map with field '{}' ({})", where(source, map),
                     key, expected_type);
  const YAML::Node n = map[std::string(key)];
  if (!n.IsDefined() || n.IsNull()) return fallback;
  return as<T>(n, source, key, expected_type);
}

/// Runs f() and returns its result; a yaml-cpp exception escaping it (a node of an unexpected
/// kind deep in a reader: operator[] on a scalar, ...) becomes an InputError naming `source`.
template <typename F>
auto with_yaml_errors(const std::string& source, F&& f) -> decltype(f()) {
  try {
    return f();
  } catch (const YAML::Exception& e) {
    fail<InputError>("{}: {}", source, e.what());
  }
}

/// As optional(), then checks lo <= value <= hi (InputError naming the range otherwise).
template <typename T>
[[nodiscard]] T optional_in_range(const YAML::Node& map, std::string_view key,
                                  const std::string& source, T fallback, T lo, T hi) {
  const T v = optional<T>(map, key, source, "a number", fallback);
  ensure<InputError>(v >= lo && v <= hi, "{}: field '{}' = {} is out of range [{}, {}]",
                     where(source, map[std::string(key)].IsDefined() ? map[std::string(key)] : map),
                     key, v, lo, hi);
  return v;
}

}  // namespace semfuse::yaml
