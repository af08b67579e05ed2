// Fuzz target: a camera's boxes_gt.csv (io::read_boxes_csv): bad rows must become warnings.
#include "fuzz_support.hpp"
#include "semfuse/io/sequence.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const auto path = semfuse::fuzz::write_input("boxes_gt.csv", semfuse::fuzz::as_bytes(data, size));
  semfuse::fuzz::expect_only_input_errors([&] {
    const semfuse::io::GtBoxTable t = semfuse::io::read_boxes_csv(path, 8);
    if (t.frames.size() != 8) __builtin_trap();  // one entry per frame, whatever the rows
  });
  return 0;
}
