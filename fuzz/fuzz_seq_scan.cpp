// Fuzz target: a sequence-folder LiDAR scan file (io::read_scan_file). The harness repairs the
// trailing checksum so that mutations reach the field checks behind it.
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
  const auto path = semfuse::fuzz::write_input("000000.scan", bytes);
  semfuse::fuzz::expect_only_input_errors([&] { (void)semfuse::io::read_scan_file(path); });
  return 0;
}
