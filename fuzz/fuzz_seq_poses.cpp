// Fuzz target: a sequence folder's ground-truth poses (io::read_gt_poses_csv).
#include "fuzz_support.hpp"
#include "semfuse/io/sequence.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const auto path = semfuse::fuzz::write_input("poses_gt.csv", semfuse::fuzz::as_bytes(data, size));
  semfuse::fuzz::expect_only_input_errors([&] {
    const semfuse::Trajectory t = semfuse::io::read_gt_poses_csv(path);
    if (!t.empty()) (void)t.poses().front();
  });
  return 0;
}
