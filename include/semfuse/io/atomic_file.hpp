#pragma once
/// Atomic file writes: data goes to a temporary file in the same folder, is flushed, and is
/// renamed over the target, so readers see the old file or the complete new one, never a part.

#include <filesystem>
#include <functional>
#include <ostream>
#include <string_view>

namespace semfuse::io {

/// Writes `contents` to `path` atomically (creating parent folders). Throws Error naming the path.
void write_file_atomic(const std::filesystem::path& path, std::string_view contents);
/// Calls `writer` with a binary stream onto a temporary file, then renames it to `path`.
/// If the writer throws, the temporary file is removed and the old file is untouched.
void write_file_atomic(const std::filesystem::path& path,
                       const std::function<void(std::ostream&)>& writer);

}  // namespace semfuse::io
