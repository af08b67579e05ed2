// Fuzz target: a SemanticKITTI .label file (io::read_semantickitti_label) mapped to the taxonomy.
#include "fuzz_support.hpp"
#include "semfuse/io/semantickitti.hpp"
#include "semfuse/io/taxonomy_yaml.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const auto path = semfuse::fuzz::write_input("000000.label", semfuse::fuzz::as_bytes(data, size));
  semfuse::fuzz::expect_only_input_errors([&] {
    const auto raw = semfuse::io::read_semantickitti_label(path);
    const auto checked = semfuse::io::read_semantickitti_label(path, raw.size() + 1);
    (void)checked;
  });
  semfuse::fuzz::expect_only_input_errors([&] {
    const auto raw = semfuse::io::read_semantickitti_label(path, size / 4);
    semfuse::io::SemanticKittiMapping m;
    m.learning = {{10, 1}, {40, 2}};
    m.learning_to_taxonomy = {0, 1, 2};
    for (const semfuse::Label l : m.map(raw)) {
      if (l > 2) __builtin_trap();
    }
  });
  return 0;
}
