#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <sstream>

#include "semfuse/core/error.hpp"
#include "semfuse/io/atomic_file.hpp"

namespace semfuse {
namespace {

namespace fs = std::filesystem;

std::string slurp(const fs::path& p) {
  std::ifstream in(p);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

TEST(AtomicFile, FailedWriterLeavesOldFileAndNoTemporaries) {
  const fs::path dir = fs::temp_directory_path() / ("semfuse_atomic_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  const fs::path p = dir / "sub" / "map.bin";
  io::write_file_atomic(p, "old contents");
  EXPECT_EQ(slurp(p), "old contents");
  EXPECT_THROW(io::write_file_atomic(p,
                                     [](std::ostream& out) {
                                       out << "half of the new";
                                       throw Error("interrupted");
                                     }),
               Error);
  EXPECT_EQ(slurp(p), "old contents");
  int files = 0;
  for ([[maybe_unused]] const auto& e : fs::directory_iterator(dir / "sub")) ++files;
  EXPECT_EQ(files, 1);
  io::write_file_atomic(p, "new");
  EXPECT_EQ(slurp(p), "new");
  fs::remove_all(dir);
}

TEST(AtomicFile, UnwritableFolderNamesThePath) {
  try {
    io::write_file_atomic("/proc/semfuse_cannot/x.bin", "x");
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("/proc/semfuse_cannot"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace semfuse
