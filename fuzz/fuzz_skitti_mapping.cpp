// Fuzz target: a SemanticKITTI class config (semantic-kitti.yaml, io::load_semantickitti_mapping).
#include "fuzz_support.hpp"
#include "semfuse/io/semantickitti.hpp"
#include "semfuse/io/taxonomy_yaml.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static const semfuse::Taxonomy taxonomy = semfuse::io::default_taxonomy();
  const auto path =
      semfuse::fuzz::write_input("semantic-kitti.yaml", semfuse::fuzz::as_bytes(data, size));
  semfuse::fuzz::expect_only_input_errors([&] {
    const auto m = semfuse::io::load_semantickitti_mapping(path, taxonomy);
    for (std::uint32_t raw : {0u, 10u, 40u, 252u, 0x10000u | 10u}) {
      if (m.map(raw) >= taxonomy.size()) __builtin_trap();
    }
  });
  return 0;
}
