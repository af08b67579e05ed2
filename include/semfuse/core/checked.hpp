#pragma once
/// Overflow-checked size arithmetic for readers: a count read from a file times an element size
/// must be checked before it is multiplied (a wrapped product passes a size check).

#include <cstddef>
#include <optional>

namespace semfuse {

/// a · b, or nullopt when the product does not fit in std::size_t.
[[nodiscard]] inline std::optional<std::size_t> checked_mul(std::size_t a, std::size_t b) {
  std::size_t r = 0;
  if (__builtin_mul_overflow(a, b, &r)) return std::nullopt;
  return r;
}

/// a + b, or nullopt when the sum does not fit in std::size_t.
[[nodiscard]] inline std::optional<std::size_t> checked_add(std::size_t a, std::size_t b) {
  std::size_t r = 0;
  if (__builtin_add_overflow(a, b, &r)) return std::nullopt;
  return r;
}

/// header + count · element + trailer, or nullopt on overflow (the expected size of a file
/// holding `count` records).
[[nodiscard]] inline std::optional<std::size_t> checked_file_size(std::size_t header,
                                                                  std::size_t count,
                                                                  std::size_t element,
                                                                  std::size_t trailer) {
  const auto body = checked_mul(count, element);
  if (!body) return std::nullopt;
  const auto with_header = checked_add(header, *body);
  if (!with_header) return std::nullopt;
  return checked_add(*with_header, trailer);
}

}  // namespace semfuse
