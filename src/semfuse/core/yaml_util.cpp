#include "semfuse/core/yaml_util.hpp"

#include <algorithm>
#include <fstream>
#include <sstream>

namespace semfuse::yaml {

namespace {

/// Nodes visited by the duplicate-key check at most (aliases can make a small file a huge tree).
constexpr std::size_t kMaxNodes = 1'000'000;

/// Throws InputError at the first map, anywhere under `node`, that repeats a key: yaml-cpp keeps
/// both entries and a lookup silently takes one of them.
void check_unique_keys(const YAML::Node& node, const std::string& source, std::size_t& visited) {
  ensure<InputError>(++visited <= kMaxNodes, "{}: more than {} YAML nodes (alias expansion?)",
                     source, kMaxNodes);
  if (node.IsSequence()) {
    for (const YAML::Node& child : node) check_unique_keys(child, source, visited);
    return;
  }
  if (!node.IsMap()) return;
  std::vector<std::pair<std::string, int>> seen;  // key, line
  for (const auto& kv : node) {
    if (kv.first.IsScalar()) {
      const std::string& key = kv.first.Scalar();
      const auto it =
          std::find_if(seen.begin(), seen.end(), [&](const auto& s) { return s.first == key; });
      ensure<InputError>(it == seen.end(), "{}: duplicate key '{}' (first given on line {})",
                         where(source, kv.first), key, it == seen.end() ? 0 : it->second);
      seen.emplace_back(key, kv.first.Mark().line + 1);
    }
    check_unique_keys(kv.second, source, visited);
  }
}

}  // namespace

YamlDocument parse_yaml(const std::string& text, const std::string& source) {
  YAML::Node root;
  try {
    root = YAML::Load(text);
  } catch (const YAML::ParserException& e) {
    fail<InputError>("{}:{}: YAML syntax error: {}", source, e.mark.line + 1, e.msg);
  } catch (const YAML::Exception& e) {
    fail<InputError>("{}: YAML error: {}", source, e.what());
  }
  std::size_t visited = 0;
  check_unique_keys(root, source, visited);
  return {root, source};
}

std::string read_text_file(const std::filesystem::path& path) {
  std::error_code ec;
  ensure<InputError>(std::filesystem::is_regular_file(path, ec), "{}: file not found",
                     path.string());
  std::ifstream in(path, std::ios::binary);
  ensure<InputError>(in.good(), "{}: cannot open file for reading", path.string());
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

YamlDocument load_yaml_file(const std::filesystem::path& path) {
  return parse_yaml(read_text_file(path), path.string());
}

std::string where(const std::string& source, const YAML::Node& node) {
  // A missing key of a const node is an invalid node whose Mark() throws: no line then.
  if (!node.IsDefined()) return source;
  const YAML::Mark m = node.Mark();
  if (m.line < 0) return source;
  return fmt::format("{}:{}", source, m.line + 1);
}

namespace {
template <typename Container>
void check_keys_impl(const YAML::Node& node, const Container& allowed, const std::string& source,
                     std::string_view context) {
  ensure<InputError>(is_map(node), "{}: '{}' must be a map of fields", where(source, node),
                     context);
  for (const auto& kv : node) {
    ensure<InputError>(kv.first.IsScalar(), "{}: a key in '{}' is a list or map, not a name",
                       where(source, kv.first), context);
    const std::string key = kv.first.Scalar();
    const bool known =
        std::any_of(allowed.begin(), allowed.end(), [&](std::string_view a) { return a == key; });
    if (!known) {
      std::string list;
      for (std::string_view a : allowed) list += (list.empty() ? "" : ", ") + std::string(a);
      fail<InputError>("{}: unknown field '{}' in '{}' (known fields: {})", where(source, kv.first),
                       key, context, list);
    }
  }
}
}  // namespace

void check_keys(const YAML::Node& node, std::initializer_list<std::string_view> allowed,
                const std::string& source, std::string_view context) {
  check_keys_impl(node, allowed, source, context);
}

void check_keys(const YAML::Node& node, const std::vector<std::string>& allowed,
                const std::string& source, std::string_view context) {
  check_keys_impl(node, allowed, source, context);
}

}  // namespace semfuse::yaml
