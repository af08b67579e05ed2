#include "semfuse/core/yaml_util.hpp"

#include <algorithm>
#include <fstream>
#include <sstream>

namespace semfuse::yaml {

YamlDocument parse_yaml(const std::string& text, const std::string& source) {
  try {
    return {YAML::Load(text), source};
  } catch (const YAML::ParserException& e) {
    fail<InputError>("{}:{}: YAML syntax error: {}", source, e.mark.line + 1, e.msg);
  }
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
  const YAML::Mark m = node.Mark();
  if (m.line < 0) return source;
  return fmt::format("{}:{}", source, m.line + 1);
}

namespace {
template <typename Container>
void check_keys_impl(const YAML::Node& node, const Container& allowed, const std::string& source,
                     std::string_view context) {
  ensure<InputError>(node.IsMap(), "{}: '{}' must be a map of fields", where(source, node),
                     context);
  for (const auto& kv : node) {
    const std::string key = kv.first.as<std::string>();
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
