// Fuzz target: a KITTI times.txt (io::read_kitti_times): accepted times strictly increase.
#include <cmath>

#include "fuzz_support.hpp"
#include "semfuse/io/kitti.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const auto path = semfuse::fuzz::write_input("times.txt", semfuse::fuzz::as_bytes(data, size));
  semfuse::fuzz::expect_only_input_errors([&] {
    const auto t = semfuse::io::read_kitti_times(path);
    for (std::size_t i = 0; i < t.size(); ++i) {
      if (!std::isfinite(t[i]) || (i > 0 && !(t[i] > t[i - 1]))) __builtin_trap();
      (void)semfuse::from_seconds(t[i]);
    }
  });
  return 0;
}
