// Fuzz target: the simulator's YAML configs (sim::parse_sim_config, parse_sim_perception_config).
#include <string>

#include "fuzz_support.hpp"
#include "semfuse/sim/config_yaml.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string text(semfuse::fuzz::as_bytes(data, size));
  semfuse::fuzz::expect_only_input_errors([&] { (void)semfuse::sim::parse_sim_config(text, "s"); });
  semfuse::fuzz::expect_only_input_errors(
      [&] { (void)semfuse::sim::parse_sim_perception_config(text, "p"); });
  return 0;
}
