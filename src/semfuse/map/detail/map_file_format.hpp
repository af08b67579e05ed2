#pragma once
/// Constants of the binary map file (docs/map.md) and its checksum, shared by the reader, the
/// writer, the tests and the fuzz target (which repairs size and checksum of mutated files).

#include <cstddef>
#include <cstdint>
#include <cstring>

namespace semfuse::map::detail {

inline constexpr char kMapMagic[8] = {'S', 'E', 'M', 'F', 'M', 'A', 'P', '\n'};
inline constexpr std::uint32_t kMapVersion = 1;
inline constexpr std::size_t kMapSizeOffset = 16;         // u64 file size
inline constexpr std::size_t kMapFingerprintOffset = 24;  // u64 taxonomy fingerprint
inline constexpr std::size_t kMapHeaderBytes = 32;        // magic, version, reserved, size, print
/// Offset of config.window_seconds (f64): after classes u32, voxel f32, 4 flag bytes, window u32.
inline constexpr std::size_t kMapWindowSecondsOffset = kMapHeaderBytes + 16;

/// FNV-1a over 64-bit words (the tail zero-padded): fast and stable across platforms.
[[nodiscard]] inline std::uint64_t map_file_checksum(const char* data, std::size_t n) {
  std::uint64_t h = 0xcbf29ce484222325ull;
  std::size_t i = 0;
  for (; i + 8 <= n; i += 8) {
    std::uint64_t w;
    std::memcpy(&w, data + i, 8);
    h = (h ^ w) * 0x100000001b3ull;
  }
  if (i < n) {
    std::uint64_t w = 0;
    std::memcpy(&w, data + i, n - i);
    h = (h ^ w) * 0x100000001b3ull;
  }
  return h;
}

}  // namespace semfuse::map::detail
