#pragma once
/// Paths named in configs and manifests are checked before the filesystem sees them: a component
/// longer than NAME_MAX makes std::filesystem throw an error that names no file or key.

#include <cstddef>
#include <string>
#include <string_view>

#include "semfuse/core/error.hpp"

namespace semfuse::config::detail {

inline constexpr std::size_t kMaxPathComponent = 255;  // NAME_MAX of Linux file systems
inline constexpr std::size_t kMaxPath = 4095;          // PATH_MAX − 1

/// Throws InputError "WHERE: field 'KEY': ..." when `path` is empty of meaning for the OS: a
/// component over 255 bytes, the whole over 4095 bytes, or a NUL byte.
inline void check_config_path(const std::string& path, const std::string& where_text,
                              std::string_view key) {
  ensure<InputError>(path.size() <= kMaxPath,
                     "{}: field '{}': path of {} bytes is longer than {} bytes", where_text, key,
                     path.size(), kMaxPath);
  ensure<InputError>(path.find('\0') == std::string::npos,
                     "{}: field '{}': path contains a NUL byte", where_text, key);
  std::size_t start = 0;
  while (start <= path.size()) {
    const std::size_t slash = path.find('/', start);
    const std::size_t end = slash == std::string::npos ? path.size() : slash;
    ensure<InputError>(end - start <= kMaxPathComponent,
                       "{}: field '{}': path component '{}...' is {} bytes long (at most {} bytes)",
                       where_text, key, path.substr(start, 32), end - start, kMaxPathComponent);
    if (slash == std::string::npos) break;
    start = slash + 1;
  }
}

}  // namespace semfuse::config::detail
