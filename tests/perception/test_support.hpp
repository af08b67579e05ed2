#pragma once
// Helpers shared by the perception tests: temporary manifests and paths of the fixtures.

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <string>

namespace semfuse::testing {

/// tests/perception/data (tiny hand-built ONNX fixtures).
inline std::filesystem::path fixture_dir() {
  return std::filesystem::path(SEMFUSE_SOURCE_DIR) / "tests" / "perception" / "data";
}

/// ../shared/data, or empty when it is absent.
inline std::filesystem::path shared_data() {
  const std::filesystem::path p(SEMFUSE_TEST_DATA_DIR);
  return std::filesystem::exists(p) ? p : std::filesystem::path();
}

/// Writes `text` to a fresh file under the test's temporary folder and returns its path.
inline std::filesystem::path write_temp(const std::string& name, const std::string& text) {
  const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
  const std::filesystem::path dir =
      std::filesystem::temp_directory_path() / ("semfuse_perception_" + std::string(info->name()));
  std::filesystem::create_directories(dir);
  const auto path = dir / name;
  std::ofstream(path) << text;
  return path;
}

}  // namespace semfuse::testing
