// Fuzz target: label-mapping YAML, native model classes → taxonomy (io::parse_label_mapping).
#include <string>

#include "fuzz_support.hpp"
#include "semfuse/io/taxonomy_yaml.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static const semfuse::Taxonomy taxonomy = semfuse::io::default_taxonomy();
  const std::string text(semfuse::fuzz::as_bytes(data, size));
  semfuse::fuzz::expect_only_input_errors([&] {
    const semfuse::LabelMapping m = semfuse::io::parse_label_mapping(text, "fuzz.yaml", taxonomy);
    for (std::size_t i = 0; i < m.native_size(); ++i) {
      const auto t = m.target(i);
      if (t && *t >= taxonomy.size()) __builtin_trap();
    }
  });
  return 0;
}
