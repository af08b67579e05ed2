#include "semfuse/io/atomic_file.hpp"

#include <fcntl.h>
#include <unistd.h>

#include <cstdint>
#include <fstream>
#include <random>
#include <string>

#include "semfuse/core/error.hpp"

namespace semfuse::io {

namespace {

std::filesystem::path temp_path_for(const std::filesystem::path& path) {
  // pid + 64 random bits: unique among concurrent writers of one folder.
  std::random_device rd;
  const std::uint64_t r = (std::uint64_t{rd()} << 32) ^ rd();
  return path.parent_path() /
         fmt::format(".{}.tmp-{}-{:016x}", path.filename().string(), ::getpid(), r);
}

void fsync_file(const std::filesystem::path& p) {
  const int fd = ::open(p.c_str(), O_RDONLY);
  if (fd >= 0) {
    ::fsync(fd);
    ::close(fd);
  }
}

}  // namespace

void write_file_atomic(const std::filesystem::path& path,
                       const std::function<void(std::ostream&)>& writer) {
  std::error_code ec;
  if (path.has_parent_path()) {
    std::filesystem::create_directories(path.parent_path(), ec);
    ensure(!ec, "cannot create folder '{}': {}", path.parent_path().string(), ec.message());
  }
  const std::filesystem::path tmp = temp_path_for(path);
  try {
    {
      std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
      ensure(out.good(), "cannot write '{}' (temporary '{}')", path.string(), tmp.string());
      writer(out);
      out.flush();
      ensure(out.good(), "write to '{}' failed (disk full?)", path.string());
    }
    fsync_file(tmp);
    std::filesystem::rename(tmp, path, ec);
    ensure(!ec, "cannot rename '{}' to '{}': {}", tmp.string(), path.string(), ec.message());
  } catch (...) {
    std::filesystem::remove(tmp, ec);
    throw;
  }
}

void write_file_atomic(const std::filesystem::path& path, std::string_view contents) {
  write_file_atomic(path, [&](std::ostream& out) {
    out.write(contents.data(), static_cast<std::streamsize>(contents.size()));
  });
}

}  // namespace semfuse::io
