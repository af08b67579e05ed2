// Readers against hostile files (found by fuzzing and by trying them as a new user): declared
// counts that do not fit the file, malformed counts, repeated YAML keys, singular calibrations,
// repeated or decreasing times. Each must be an InputError naming the file (and line or field).

#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <functional>
#include <string>

#include "semfuse/core/error.hpp"
#include "semfuse/core/yaml_util.hpp"
#include "semfuse/io/kitti.hpp"
#include "semfuse/io/ply.hpp"
#include "semfuse/io/semantickitti.hpp"
#include "semfuse/io/taxonomy_yaml.hpp"

namespace semfuse::io {
namespace {

namespace fs = std::filesystem;

/// A file in the temporary folder, removed at the end of the test.
class TempFile {
 public:
  explicit TempFile(const std::string& name, const std::string& contents)
      : path_(fs::temp_directory_path() / (std::to_string(::getpid()) + "_" + name)) {
    std::ofstream(path_, std::ios::binary | std::ios::trunc) << contents;
  }
  ~TempFile() {
    std::error_code ec;
    fs::remove(path_, ec);
  }
  TempFile(const TempFile&) = delete;
  TempFile& operator=(const TempFile&) = delete;
  [[nodiscard]] const fs::path& path() const { return path_; }

 private:
  fs::path path_;
};

/// f() must throw InputError whose message contains every one of `parts`.
void expect_input_error(const std::function<void()>& f, const std::vector<std::string>& parts) {
  try {
    f();
    ADD_FAILURE() << "expected InputError";
  } catch (const InputError& e) {
    for (const auto& p : parts) {
      EXPECT_NE(std::string(e.what()).find(p), std::string::npos)
          << "'" << p << "' in " << e.what();
    }
  }
}

std::string ply_header(const std::string& count, const std::string& format) {
  return "ply\nformat " + format + " 1.0\nelement vertex " + count +
         "\nproperty float x\nproperty float y\nproperty float z\nproperty uchar label\n"
         "end_header\n";
}

TEST(PlyLimits, VertexCountBeyondTheFileIsAnInputErrorBeforeAnyAllocation) {
  // 2^64 − 1 vertices threw std::bad_alloc; 30 M vertices in 2.8 KB took 2.4 GB before failing.
  for (const std::string count : {"18446744073709551615", "30000000", "6148914691236517206"}) {
    const TempFile f("huge.ply",
                     ply_header(count, "binary_little_endian") + std::string(2800, 'x'));
    expect_input_error([&] { (void)read_ply(f.path()); },
                       {f.path().string(), "element vertex", count});
    const TempFile a("huge_ascii.ply", ply_header(count, "ascii") + "1 2 3 4\n");
    expect_input_error([&] { (void)read_ply(a.path()); }, {a.path().string(), count});
  }
}

TEST(PlyLimits, NonNumericVertexCountIsAnErrorNotZero) {
  for (const std::string count : {"abc", "-1", "12x", ""}) {
    const TempFile f("abc.ply", ply_header(count, "ascii"));
    expect_input_error([&] { (void)read_ply(f.path()); }, {f.path().string(), ":3:", "count"});
  }
  const TempFile ok("ok.ply", ply_header("2", "ascii") + "1 2 3 4\n5 6 7 8\n");
  const PlyData d = read_ply(ok.path());
  ASSERT_EQ(d.vertex_count, 2u);
  EXPECT_EQ(d.column("z")[1], 7.0);
}

TEST(PlyLimits, VerticesWithoutPropertiesAreRejected) {
  const TempFile f("noprop.ply",
                   "ply\nformat binary_little_endian 1.0\nelement vertex 18446744073709551615\n"
                   "end_header\n");
  expect_input_error([&] { (void)read_ply(f.path()); }, {f.path().string(), "without properties"});
}

TEST(YamlStrict, DuplicateKeysAreErrorsNamingFileLineAndKey) {
  expect_input_error(
      [] { (void)yaml::parse_yaml("a: 1\nmap:\n  x: 1\n  y: 2\n  x: 3\n", "cfg.yaml"); },
      {"cfg.yaml:5", "'x'", "line 3"});
  expect_input_error([] { (void)yaml::parse_yaml("top: 1\nlist: [{k: 1, k: 2}]\ntop: 2\n", "c"); },
                     {"c:", "duplicate key 'k'"});
  // Equal keys in different maps are fine.
  EXPECT_NO_THROW((void)yaml::parse_yaml("a: {x: 1}\nb: {x: 2}\n", "ok"));
}

TEST(YamlStrict, NonScalarKeysAreInputErrors) {
  const yaml::YamlDocument d = yaml::parse_yaml("? [a, b]\n: 1\n", "k.yaml");
  expect_input_error([&] { yaml::check_keys(d.root, {"a"}, d.source, "top"); }, {"k.yaml"});
}

const char* kCalibIdentity =
    "P2: 700 0 600 40 0 700 180 0.2 0 0 1 0.003\n"
    "R0_rect: 1 0 0 0 1 0 0 0 1\n"
    "Tr_velo_to_cam: 0 -1 0 0 0 0 -1 -0.08 1 0 0 -0.27\n";

TEST(KittiLimits, AllZeroOrSingularCalibrationIsAnErrorNamingFileAndKey) {
  const TempFile good("calib_ok.txt", kCalibIdentity);
  EXPECT_NO_THROW((void)read_kitti_calib(good.path()));
  const TempFile zero_tr("calib_zero.txt",
                         "P2: 700 0 600 40 0 700 180 0.2 0 0 1 0.003\n"
                         "R0_rect: 1 0 0 0 1 0 0 0 1\nTr_velo_to_cam: 0 0 0 0 0 0 0 0 0 0 0 0\n");
  expect_input_error([&] { (void)read_kitti_calib(zero_tr.path()); },
                     {zero_tr.path().string() + ":3", "'Tr_velo_to_cam'"});
  const TempFile singular_r0("calib_r0.txt",
                             "P2: 700 0 600 40 0 700 180 0.2 0 0 1 0.003\n"
                             "R0_rect: 1 0 0 1 0 0 0 0 1\n"
                             "Tr_velo_to_cam: 0 -1 0 0 0 0 -1 -0.08 1 0 0 -0.27\n");
  expect_input_error([&] { (void)read_kitti_calib(singular_r0.path()); },
                     {singular_r0.path().string() + ":2", "'R0_rect'"});
  const TempFile zero_p2("calib_p2.txt",
                         "P2: 0 0 0 0 0 0 0 0 0 0 0 0\nTr: 0 -1 0 0 0 0 -1 -0.08 1 0 0 -0.27\n");
  expect_input_error([&] { (void)read_kitti_calib(zero_p2.path()); },
                     {zero_p2.path().string(), "'P2'"});
  const TempFile flat_p2("calib_flat.txt",
                         "P2: 700 0 600 40 0 700 180 0.2 0 0 0 0\n"
                         "Tr: 0 -1 0 0 0 0 -1 -0.08 1 0 0 -0.27\n");
  expect_input_error([&] { (void)read_kitti_calib(flat_p2.path()); },
                     {flat_p2.path().string(), "singular"});
}

TEST(KittiLimits, RepeatedOrDecreasingTimesAreErrorsNamingFileAndLine) {
  const TempFile ok("times_ok.txt", "0.0\n0.1\n0.2\n");
  EXPECT_EQ(read_kitti_times(ok.path()).size(), 3u);
  const TempFile dup("times_dup.txt", "0.0\n0.1\n0.1\n");
  expect_input_error([&] { (void)read_kitti_times(dup.path()); },
                     {dup.path().string() + ":3", "not after"});
  const TempFile back("times_back.txt", "0.0\n0.2\n\n0.1\n");
  expect_input_error([&] { (void)read_kitti_times(back.path()); },
                     {back.path().string() + ":4", "not after"});
}

TEST(KittiLimits, PosesWithNonFiniteOrSingularValuesAreErrorsNamingFileAndLine) {
  const TempFile ok("poses_ok.txt", "1 0 0 0 0 1 0 0 0 0 1 0\n1 0 0 1 0 1 0 0 0 0 1 0\n");
  EXPECT_EQ(read_kitti_poses(ok.path()).size(), 2u);
  const TempFile nan("poses_nan.txt", "1 0 0 0 0 1 0 0 0 0 1 0\n1 0 0 nan 0 1 0 0 0 0 1 0\n");
  expect_input_error([&] { (void)read_kitti_poses(nan.path()); }, {nan.path().string() + ":2"});
  const TempFile zero("poses_zero.txt", "0 0 0 0 0 0 0 0 0 0 0 0\n");
  expect_input_error([&] { (void)read_kitti_poses(zero.path()); },
                     {zero.path().string() + ":1", "not a rotation"});
}

TEST(SemanticKittiLimits, LearningClassBeyondTheBoundIsAnErrorNamingFileAndKey) {
  // The class-name list is sized by the largest learning class: 2^31 − 1 overflowed and threw
  // std::length_error naming no file.
  const TempFile f("skitti.yaml",
                   "labels: {0: unlabeled, 10: car}\nlearning_map: {0: 0, 10: 2147483647}\n"
                   "learning_map_inv: {0: 0}\n");
  expect_input_error([&] { (void)load_semantickitti_mapping(f.path(), default_taxonomy()); },
                     {f.path().string() + ":2", "learning_map", "2147483647"});
  const TempFile ok("skitti_ok.yaml",
                    "labels: {0: unlabeled, 10: car}\nlearning_map: {0: 0, 10: 1}\n"
                    "learning_map_inv: {0: 0, 1: 10}\n");
  const SemanticKittiMapping m = load_semantickitti_mapping(ok.path(), default_taxonomy());
  EXPECT_EQ(m.map(10u), default_taxonomy().find("car").value());
}

}  // namespace
}  // namespace semfuse::io
