// Fuzz target: taxonomy YAML (io::parse_taxonomy).
#include <string>

#include "fuzz_support.hpp"
#include "semfuse/io/taxonomy_yaml.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string text(semfuse::fuzz::as_bytes(data, size));
  semfuse::fuzz::expect_only_input_errors([&] {
    const semfuse::Taxonomy t = semfuse::io::parse_taxonomy(text, "fuzz.yaml");
    if (t.size() == 0 || t.size() > 255) __builtin_trap();
    (void)t.fingerprint();
  });
  return 0;
}
