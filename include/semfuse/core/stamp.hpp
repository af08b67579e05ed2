#pragma once
/// Timestamps: int64 nanoseconds since an arbitrary epoch (the data set's or the clock's).

#include <cmath>
#include <cstdint>

namespace semfuse {

/// Time stamp in integer nanoseconds.
using Stamp = std::int64_t;

inline constexpr Stamp kNanosPerSecond = 1'000'000'000;

/// Stamp → seconds (double keeps 1 ns resolution for ~100 days).
[[nodiscard]] constexpr double to_seconds(Stamp t) { return static_cast<double>(t) * 1e-9; }

/// Seconds → Stamp, rounded to the nearest nanosecond.
[[nodiscard]] inline Stamp from_seconds(double seconds) {
  return static_cast<Stamp>(std::llround(seconds * 1e9));
}

/// Milliseconds → Stamp.
[[nodiscard]] constexpr Stamp from_millis(std::int64_t ms) { return ms * 1'000'000; }

}  // namespace semfuse
