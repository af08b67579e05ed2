// Fuzz target: the pipeline config YAML (config::parse_pipeline_config).
#include <string>

#include "fuzz_support.hpp"
#include "semfuse/config/pipeline_config.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string text(semfuse::fuzz::as_bytes(data, size));
  semfuse::fuzz::expect_only_input_errors([&] {
    const auto c =
        semfuse::config::parse_pipeline_config(text, "fuzz.yaml", semfuse::fuzz::scratch_dir());
    (void)c.modules.names();
  });
  return 0;
}
