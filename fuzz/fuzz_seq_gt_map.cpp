// Fuzz target: the ground-truth voxel map of a sequence folder (io::read_gt_voxel_map), with the
// trailing checksum repaired so that mutations reach the field checks.
#include <cstring>
#include <string>

#include "fuzz_support.hpp"
#include "semfuse/io/sequence.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  std::string bytes(semfuse::fuzz::as_bytes(data, size));
  if (bytes.size() >= 16) {
    const std::uint64_t sum = semfuse::io::sequence_file_checksum(bytes.data(), bytes.size() - 8);
    std::memcpy(bytes.data() + bytes.size() - 8, &sum, 8);
  }
  const auto path = semfuse::fuzz::write_input("voxel_map.bin", bytes);
  semfuse::fuzz::expect_only_input_errors([&] { (void)semfuse::io::read_gt_voxel_map(path); });
  return 0;
}
