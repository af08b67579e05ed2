// Fuzz target: a KITTI calibration file (io::read_kitti_calib) and the poses derived from it.
#include "fuzz_support.hpp"
#include "semfuse/io/kitti.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const auto path = semfuse::fuzz::write_input("calib.txt", semfuse::fuzz::as_bytes(data, size));
  semfuse::fuzz::expect_only_input_errors([&] {
    const semfuse::io::KittiCalib c = semfuse::io::read_kitti_calib(path);
    const semfuse::Pose T = c.T_C2_L();
    // An accepted calibration gives finite poses (singular matrices are refused).
    if (!T.translation().allFinite() || !T.rotation().coeffs().allFinite()) __builtin_trap();
    (void)c.camera2(1242, 375);
  });
  return 0;
}
