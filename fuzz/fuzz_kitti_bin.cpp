// Fuzz target: a KITTI velodyne scan (io::read_kitti_velodyne).
#include "fuzz_support.hpp"
#include "semfuse/io/kitti.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const auto path = semfuse::fuzz::write_input("000000.bin", semfuse::fuzz::as_bytes(data, size));
  semfuse::fuzz::expect_only_input_errors([&] {
    const semfuse::PointCloud c = semfuse::io::read_kitti_velodyne(path);
    if (c.size() != size / 16) __builtin_trap();  // every 16 bytes are one point
  });
  return 0;
}
