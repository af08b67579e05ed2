#pragma once
/// Error types of semfuse: every failure caused by outside input is reported as an exception
/// whose message says what was wrong, where (file, line, field) and what was expected.

#include <fmt/format.h>

#include <stdexcept>
#include <string>
#include <utility>

namespace semfuse {

/// Base class of all semfuse errors; the message is meant for the user.
class Error : public std::runtime_error {
 public:
  explicit Error(const std::string& message) : std::runtime_error(message) {}
};

/// Bad configuration or data file (YAML, manifests, datasets); the message names file and field.
class InputError : public Error {
 public:
  explicit InputError(const std::string& message) : Error(message) {}
};

/// A value was asked for outside the range where it is defined (e.g. trajectory time).
class RangeError : public Error {
 public:
  explicit RangeError(const std::string& message) : Error(message) {}
};

/// Throws E with a fmt-formatted message.
template <typename E = Error, typename... Args>
[[noreturn]] void fail(fmt::format_string<Args...> format, Args&&... args) {
  throw E(fmt::format(format, std::forward<Args>(args)...));
}

/// Checks a precondition on input data; throws E with the formatted message when it fails.
template <typename E = Error, typename... Args>
void ensure(bool condition, fmt::format_string<Args...> format, Args&&... args) {
  if (!condition) throw E(fmt::format(format, std::forward<Args>(args)...));
}

}  // namespace semfuse
