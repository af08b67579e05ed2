// Fuzz target: PLY clouds (io::read_ply, io::read_labelled_ply).
#include "fuzz_support.hpp"
#include "semfuse/io/ply.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const auto path = semfuse::fuzz::write_input("cloud.ply", semfuse::fuzz::as_bytes(data, size));
  semfuse::fuzz::expect_only_input_errors([&] {
    const semfuse::io::PlyData d = semfuse::io::read_ply(path);
    for (const auto& c : d.columns) {
      if (c.size() != d.vertex_count) __builtin_trap();
    }
  });
  semfuse::fuzz::expect_only_input_errors([&] {
    const auto l = semfuse::io::read_labelled_ply(path);
    if (l.labels.size() != l.points.size()) __builtin_trap();
  });
  return 0;
}
