// Fuzz target: a sequence-folder stamp list, the image / scan index (io::read_stamps_csv).
#include "fuzz_support.hpp"
#include "semfuse/io/sequence.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const auto path = semfuse::fuzz::write_input("stamps.csv", semfuse::fuzz::as_bytes(data, size));
  semfuse::fuzz::expect_only_input_errors([&] { (void)semfuse::io::read_stamps_csv(path); });
  return 0;
}
