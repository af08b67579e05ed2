// Fuzz target: a KITTI odometry poses file (io::read_kitti_poses).
#include "fuzz_support.hpp"
#include "semfuse/io/kitti.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const auto path = semfuse::fuzz::write_input("poses.txt", semfuse::fuzz::as_bytes(data, size));
  semfuse::fuzz::expect_only_input_errors([&] {
    for (const semfuse::Pose& T : semfuse::io::read_kitti_poses(path)) {
      if (!T.translation().allFinite() || !T.rotation().coeffs().allFinite()) __builtin_trap();
    }
  });
  return 0;
}
