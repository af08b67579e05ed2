#pragma once
/// Shared by the fuzz targets (fuzz/*.cpp): inputs written to files in a per-process scratch
/// folder (the readers under test take paths, as users call them), and the oracle: a reader may
/// reject an input only with semfuse::InputError. Any other exception escapes and ends the
/// process (libFuzzer reports it as a crash; the replay driver's test fails).

#include <unistd.h>

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <string>
#include <string_view>

#include "semfuse/core/error.hpp"

namespace semfuse::fuzz {

/// A folder removed with everything in it when the process ends.
struct ScratchFolder {
  std::filesystem::path path;
  ScratchFolder()
      : path(std::filesystem::temp_directory_path() /
             ("semfuse-fuzz-" + std::to_string(::getpid()))) {
    std::filesystem::create_directories(path);
  }
  ~ScratchFolder() {
    std::error_code ec;
    std::filesystem::remove_all(path, ec);
  }
  ScratchFolder(const ScratchFolder&) = delete;
  ScratchFolder& operator=(const ScratchFolder&) = delete;
};

/// The scratch folder of this process (under $TMPDIR or /tmp). A function-local static on
/// purpose: a fuzz target is one process running one input at a time, and the folder must
/// outlive every input.
inline const std::filesystem::path& scratch_dir() {
  static const ScratchFolder folder;
  return folder.path;
}

/// Writes `bytes` to scratch_dir()/name (parents created) and returns the path.
inline std::filesystem::path write_input(const std::string& name, std::string_view bytes) {
  const std::filesystem::path p = scratch_dir() / name;
  std::filesystem::create_directories(p.parent_path());
  std::ofstream out(p, std::ios::binary | std::ios::trunc);
  out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  return p;
}

inline std::string_view as_bytes(const std::uint8_t* data, std::size_t size) {
  return {reinterpret_cast<const char*>(data), size};
}

/// Runs f(); InputError is the one accepted way to refuse an input.
template <typename F>
void expect_only_input_errors(F&& f) {
  try {
    f();
  } catch (const InputError&) {
  }
}

}  // namespace semfuse::fuzz
