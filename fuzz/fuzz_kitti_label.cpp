// Fuzz target: a KITTI label_2 file (io::read_kitti_labels).
#include "fuzz_support.hpp"
#include "semfuse/io/kitti.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const auto path = semfuse::fuzz::write_input("label.txt", semfuse::fuzz::as_bytes(data, size));
  semfuse::fuzz::expect_only_input_errors([&] {
    for (const auto& o : semfuse::io::read_kitti_labels(path)) {
      (void)o.contains(Eigen::Vector3d(1.0, 1.5, 10.0), 0.1);
    }
  });
  return 0;
}
