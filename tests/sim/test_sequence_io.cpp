// The on-disk sequence format: round trip of everything the simulator writes, byte-identical
// re-writes, and clear errors naming the file for damaged or missing parts.

#include <gtest/gtest.h>

#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <functional>
#include <sstream>

#include "semfuse/core/error.hpp"
#include "semfuse/eval/gt_voxel_map.hpp"
#include "semfuse/io/sequence.hpp"
#include "sim_test_util.hpp"

namespace semfuse::io {
namespace {

namespace fs = std::filesystem;

/// Writes a short simulated sequence (a few frames of each sensor) into a fresh folder.
class SequenceFolder : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    sim_ = new sim::Simulator(sim::test::small_config(), default_taxonomy());
    dir_ = new fs::path(fs::temp_directory_path() /
                        ("semfuse_test_seq_" + std::to_string(::getpid())));
    write(*dir_);
  }
  static void TearDownTestSuite() {
    std::error_code ec;
    fs::remove_all(*dir_, ec);
    delete dir_;
    delete sim_;
  }
  /// Writes 3 scans and 3 frames per camera (the stamp lists are truncated to match).
  static void write(const fs::path& dir) {
    const sim::Simulator& s = *sim_;
    std::vector<Stamp> scans(s.scan_stamps().begin(), s.scan_stamps().begin() + 3);
    std::vector<std::vector<Stamp>> images;
    for (std::size_t c = 0; c < s.num_cameras(); ++c) {
      images.emplace_back(s.image_stamps(c).begin(), s.image_stamps(c).begin() + 3);
    }
    SequenceInfo info;
    info.name = "test";
    info.seed = s.config().seed;
    info.taxonomy = s.taxonomy().name();
    for (const auto& c : s.taxonomy().classes()) info.class_names.push_back(c.name);
    SequenceWriter w(dir, info, s.calibration(), s.trajectory(), scans, images);
    eval::GtVoxelAccumulator acc(0.25, s.taxonomy().size());
    for (std::size_t i = 0; i < 3; ++i) {
      const data::LidarScan scan = s.render_scan(i);
      acc.add(scan, s.trajectory(), s.calibration().T_B_L);
      w.write_scan(scan);
    }
    for (std::size_t c = 0; c < s.num_cameras(); ++c) {
      for (std::size_t i = 0; i < 3; ++i) w.write_image(c, s.render_image(c, i));
    }
    const data::GtVoxelMap map = acc.result();
    w.finish(&map);
  }
  static std::string bytes(const fs::path& p) {
    std::ifstream in(p, std::ios::binary);
    std::ostringstream ss;
    ss << in.rdbuf();
    return ss.str();
  }
  /// A copy of the folder to damage.
  static fs::path copy() {
    const fs::path d =
        fs::temp_directory_path() / ("semfuse_test_seq_damaged_" + std::to_string(::getpid()) +
                                     "_" + std::to_string(counter_++));
    fs::remove_all(d);
    fs::copy(*dir_, d, fs::copy_options::recursive);
    return d;
  }
  static void expect_error_naming(const std::function<void()>& f, const std::string& file) {
    try {
      f();
      ADD_FAILURE() << "expected InputError naming " << file;
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find(file), std::string::npos) << e.what();
    }
  }
  static sim::Simulator* sim_;
  static fs::path* dir_;
  static int counter_;
};
sim::Simulator* SequenceFolder::sim_ = nullptr;
fs::path* SequenceFolder::dir_ = nullptr;
int SequenceFolder::counter_ = 0;

TEST_F(SequenceFolder, RoundTripReproducesEveryFrameAndTheMetadata) {
  const sim::Simulator& s = *sim_;
  const SequenceReader r(*dir_);
  EXPECT_EQ(r.info().name, "test");
  EXPECT_EQ(r.info().class_names.size(), s.taxonomy().size());
  ASSERT_EQ(r.num_scans(), 3u);
  ASSERT_EQ(r.num_cameras(), s.num_cameras());
  const data::RigCalibration& c = r.calibration();
  EXPECT_EQ(c.lidar.beam_elevation_rad, s.calibration().lidar.beam_elevation_rad);
  EXPECT_EQ(c.lidar.columns, s.calibration().lidar.columns);
  EXPECT_TRUE(is_approx(c.T_B_L, s.calibration().T_B_L, 1e-12, 1e-12));
  for (std::size_t k = 0; k < c.cameras.size(); ++k) {
    const data::CameraCalibration &a = c.cameras[k], &b = s.calibration().cameras[k];
    EXPECT_EQ(a.name, b.name);
    EXPECT_EQ(a.kind, b.kind);
    EXPECT_EQ(a.has_depth, b.has_depth);
    EXPECT_EQ(a.camera.width(), b.camera.width());
    EXPECT_DOUBLE_EQ(a.camera.fx(), b.camera.fx());
    EXPECT_DOUBLE_EQ(a.camera.distortion().k1, b.camera.distortion().k1);
    EXPECT_TRUE(is_approx(a.T_B_C, b.T_B_C, 1e-12, 1e-12));
  }
  EXPECT_EQ(r.camera_index("thermal"), s.calibration().find_camera("thermal"));
  for (std::size_t i = 0; i < 3; ++i) {
    const data::LidarScan a = r.load_scan(i), b = s.render_scan(i);
    EXPECT_EQ(a.index, i);
    EXPECT_EQ(a.cloud.stamp, b.cloud.stamp);
    EXPECT_EQ(a.cloud.x, b.cloud.x);
    EXPECT_EQ(a.cloud.z, b.cloud.z);
    EXPECT_EQ(a.cloud.time_offset_ns, b.cloud.time_offset_ns);
    EXPECT_EQ(a.cloud.ring, b.cloud.ring);
    EXPECT_EQ(a.gt_labels, b.gt_labels);
  }
  for (std::size_t cam = 0; cam < r.num_cameras(); ++cam) {
    for (std::size_t i = 0; i < 3; ++i) {
      const data::CameraFrame a = r.load_image(cam, i), b = s.render_image(cam, i);
      EXPECT_EQ(a.stamp, b.stamp);
      EXPECT_EQ(a.camera, b.camera);
      EXPECT_EQ(cv::norm(a.image, b.image, cv::NORM_INF), 0.0);
      EXPECT_EQ(cv::norm(a.gt_labels, b.gt_labels, cv::NORM_INF), 0.0);
      EXPECT_EQ(a.depth_mm.empty(), b.depth_mm.empty());
      if (!b.depth_mm.empty()) {
        EXPECT_EQ(cv::norm(a.depth_mm, b.depth_mm, cv::NORM_INF), 0.0);
      }
      if (!b.thermal_raw.empty()) {
        EXPECT_EQ(cv::norm(a.thermal_raw, b.thermal_raw, cv::NORM_INF), 0.0);
      }
      ASSERT_EQ(a.gt_boxes.size(), b.gt_boxes.size());
      for (std::size_t k = 0; k < a.gt_boxes.size(); ++k) {
        EXPECT_EQ(a.gt_boxes[k].instance_id, b.gt_boxes[k].instance_id);
        EXPECT_EQ(a.gt_boxes[k].label, b.gt_boxes[k].label);
        EXPECT_EQ(a.gt_boxes[k].box.x1, b.gt_boxes[k].box.x1);
      }
    }
  }
  // Parts can be skipped.
  const data::CameraFrame only_labels = r.load_image(0, 1, ImageParts{false, false, false, true});
  EXPECT_TRUE(only_labels.image.empty());
  EXPECT_TRUE(only_labels.depth_mm.empty());
  EXPECT_FALSE(only_labels.gt_labels.empty());
  // GT poses at full precision, GT map.
  ASSERT_EQ(r.gt_trajectory().size(), s.trajectory().size());
  const Stamp t = r.scan_stamp(1) + 12'345'678;
  EXPECT_TRUE(is_approx(r.gt_trajectory().at(t), s.trajectory().at(t), 1e-12, 1e-9));
  ASSERT_TRUE(r.has_gt_voxel_map());
  const data::GtVoxelMap map = r.load_gt_voxel_map();
  EXPECT_DOUBLE_EQ(map.voxel_size_m, 0.25);
  EXPECT_GT(map.voxels.size(), 1000u);
}

TEST_F(SequenceFolder, WritingTwiceGivesByteIdenticalFiles) {
  const fs::path other =
      fs::temp_directory_path() / ("semfuse_test_seq_again_" + std::to_string(::getpid()));
  fs::remove_all(other);
  write(other);
  std::size_t files = 0;
  for (const auto& e : fs::recursive_directory_iterator(*dir_)) {
    if (!e.is_regular_file()) continue;
    const fs::path rel = fs::relative(e.path(), *dir_);
    ASSERT_TRUE(fs::exists(other / rel)) << rel;
    EXPECT_EQ(bytes(e.path()), bytes(other / rel)) << rel;
    ++files;
  }
  EXPECT_GT(files, 20u);
  fs::remove_all(other);
}

TEST_F(SequenceFolder, DamagedOrMissingFilesGiveErrorsNamingTheFile) {
  const fs::path d = copy();
  // Truncated scan: only that frame fails.
  {
    const fs::path scan = d / "lidar" / "000001.scan";
    fs::resize_file(scan, fs::file_size(scan) / 2);
    const SequenceReader r(d);
    expect_error_naming([&] { (void)r.load_scan(1); }, "000001.scan");
    EXPECT_NO_THROW((void)r.load_scan(0));
    EXPECT_NO_THROW((void)r.load_scan(2));
  }
  // Flipped byte inside a scan: the checksum catches it.
  {
    const fs::path scan = d / "lidar" / "000002.scan";
    std::string b = bytes(scan);
    b[b.size() / 2] ^= 0x40;
    std::ofstream(scan, std::ios::binary | std::ios::trunc) << b;
    const SequenceReader r(d);
    expect_error_naming([&] { (void)r.load_scan(2); }, "000002.scan");
  }
  // Missing and corrupt PNGs.
  {
    fs::remove(d / "rgb0" / "depth" / "000000.png");
    std::ofstream(d / "thermal" / "image" / "000001.png", std::ios::trunc) << "not a png";
    const SequenceReader r(d);
    expect_error_naming([&] { (void)r.load_image(0, 0); }, "000000.png");
    const std::size_t th = r.camera_index("thermal").value();
    expect_error_naming([&] { (void)r.load_image(th, 1); }, "thermal/image/000001.png");
    EXPECT_NO_THROW((void)r.load_image(th, 2));
  }
  // Broken metadata: open() fails naming the file.
  {
    const std::string original = bytes(d / "calibration.yaml");
    std::string cal = original;
    const std::size_t p = cal.find("fx: ");
    cal.replace(p, 4, "fx: nope #");
    std::ofstream(d / "calibration.yaml", std::ios::trunc) << cal;
    expect_error_naming([&] { SequenceReader r(d); }, "calibration.yaml");
    std::ofstream(d / "calibration.yaml", std::ios::trunc) << original;
  }
  {
    std::ofstream(d / "lidar" / "stamps.csv", std::ios::app) << "3,17\n";
    expect_error_naming([&] { SequenceReader r(d); }, "stamps.csv");
  }
  fs::remove(d / "sequence.yaml");
  expect_error_naming([&] { SequenceReader r(d); }, "sequence.yaml");
  expect_error_naming([&] { SequenceReader r(d / "nope"); }, "nope");
  fs::remove_all(d);
}

/// Bytes of a scan file holding `points` zero points whose header claims `claimed` points, with a
/// valid checksum (what a writer with a bug or a hostile file produces).
std::string scan_with_claimed_count(std::uint64_t claimed, std::size_t points) {
  std::string b("SFSCAN01", 8);
  const auto put = [&b](const auto& v) { b.append(reinterpret_cast<const char*>(&v), sizeof(v)); };
  put(std::uint32_t{1});
  put(std::uint32_t{0});
  put(claimed);
  put(std::int64_t{0});
  b.append(points * 24, '\0');
  put(sequence_file_checksum(b.data(), b.size()));
  return b;
}

TEST(SequenceFiles, ScanPointCountThatWrapsTheSizeCheckIsAnInputErrorNamingTheFile) {
  // 2^62 + 3 points × 24 bytes wraps to 72 bytes: the product check used to pass and resize()
  // threw std::length_error naming no file.
  const fs::path p = fs::temp_directory_path() / ("semfuse_wrap_" + std::to_string(::getpid()));
  std::ofstream(p, std::ios::binary | std::ios::trunc)
      << scan_with_claimed_count((std::uint64_t{1} << 62) + 3, 3);
  try {
    (void)read_scan_file(p);
    ADD_FAILURE() << "expected InputError";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find(p.string()), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("point count"), std::string::npos) << e.what();
  }
  // The honest count reads.
  std::ofstream(p, std::ios::binary | std::ios::trunc) << scan_with_claimed_count(3, 3);
  EXPECT_EQ(read_scan_file(p).cloud.size(), 3u);
  fs::remove(p);
}

TEST(SequenceFiles, GtVoxelCountThatWrapsTheSizeCheckIsAnInputErrorNamingTheFile) {
  // 17 is odd, so every size has a count n with 32 + 17 n + 8 == size mod 2^64: n = X / 17.
  std::uint64_t inv17 = 17;  // Newton: x ← x (2 − 17 x) doubles the correct low bits
  for (int i = 0; i < 6; ++i) inv17 *= 2 - 17 * inv17;
  ASSERT_EQ(inv17 * 17, 1u);
  const std::size_t body = 20;  // not a multiple of 17
  std::string b("SFVOXEL1", 8);
  const auto put = [&b](const auto& v) { b.append(reinterpret_cast<const char*>(&v), sizeof(v)); };
  put(std::uint32_t{1});
  put(std::uint32_t{0});
  put(0.25);
  put(std::uint64_t{body} * inv17);
  b.append(body, '\0');
  put(sequence_file_checksum(b.data(), b.size()));
  const fs::path p = fs::temp_directory_path() / ("semfuse_vwrap_" + std::to_string(::getpid()));
  std::ofstream(p, std::ios::binary | std::ios::trunc) << b;
  try {
    (void)read_gt_voxel_map(p);
    ADD_FAILURE() << "expected InputError";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find(p.string()), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("voxel count"), std::string::npos) << e.what();
  }
  fs::remove(p);
}

TEST_F(SequenceFolder, RingColumnAndLabelBeyondTheCalibrationAreErrorsNamingFileAndField) {
  const fs::path d = copy();
  const SequenceReader r(d);
  const data::LidarScan good = r.load_scan(0);
  ASSERT_GT(good.cloud.size(), 0u);
  const auto damaged = [&](const std::function<void(data::LidarScan&)>& damage,
                           const std::string& field) {
    data::LidarScan s = good;
    damage(s);
    write_scan_file(r.scan_path(0), s);
    try {
      (void)r.load_scan(0);
      ADD_FAILURE() << "expected InputError for " << field;
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find("000000.scan"), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find(field), std::string::npos) << e.what();
    }
  };
  const auto rings = static_cast<std::uint16_t>(r.calibration().lidar.rings());
  const auto columns = static_cast<std::uint16_t>(r.calibration().lidar.columns);
  damaged([&](data::LidarScan& s) { s.cloud.ring.back() = rings; }, "'ring'");
  damaged([&](data::LidarScan& s) { s.cloud.column.front() = columns; }, "'column'");
  if (!good.gt_labels.empty()) {
    damaged([&](data::LidarScan& s) { s.gt_labels[1] = 250; }, "'label'");
  }
  write_scan_file(r.scan_path(0), good);
  EXPECT_NO_THROW((void)r.load_scan(0));
  fs::remove_all(d);
}

TEST_F(SequenceFolder, OneBadBoxRowDropsOnlyThatRowWithAWarningNamingFileAndLine) {
  const fs::path d = copy();
  std::size_t camera = 0, frame = 0, boxes = 0;
  {
    const SequenceReader r(d);
    for (std::size_t c = 0; c < r.num_cameras() && boxes == 0; ++c) {
      for (std::size_t i = 0; i < r.num_images(c) && boxes == 0; ++i) {
        boxes = r.gt_boxes(c, i).size();
        camera = c;
        frame = i;
      }
    }
  }
  ASSERT_GT(boxes, 0u) << "the test scene must give at least one GT box";
  const SequenceReader probe(d);
  const fs::path csv = d / probe.calibration().cameras[camera].name / "boxes_gt.csv";
  { std::ofstream(csv, std::ios::app) << "0,0,7,not-a-label,1,2,3,4,5\n"; }
  const SequenceReader r(d);
  EXPECT_EQ(r.gt_boxes(camera, frame).size(), boxes);  // the good rows stay
  EXPECT_EQ(r.skipped_box_rows(), 1u);
  const GtBoxTable t = read_boxes_csv(csv, r.num_images(camera));
  ASSERT_EQ(t.warnings.size(), 1u);
  std::size_t lines = 0;
  {
    std::ifstream in(csv);
    std::string line;
    while (std::getline(in, line)) ++lines;
  }
  EXPECT_NE(t.warnings[0].find(csv.string() + ":" + std::to_string(lines)), std::string::npos)
      << t.warnings[0];
  EXPECT_NE(t.warnings[0].find("'label'"), std::string::npos) << t.warnings[0];
  fs::remove_all(d);
}

TEST(SequenceFiles, NonFinitePoseValuesAreErrorsNamingTheFile) {
  const fs::path p = fs::temp_directory_path() / ("semfuse_poses_" + std::to_string(::getpid()));
  std::ofstream(p, std::ios::trunc) << "stamp_ns,tx,ty,tz,qx,qy,qz,qw\n0,0,0,0,0,0,0,1\n"
                                       "100,nan,0,0,0,0,0,1\n";
  try {
    (void)read_gt_poses_csv(p);
    ADD_FAILURE() << "expected InputError";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find(p.string()), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("nan"), std::string::npos) << e.what();
  }
  std::ofstream(p, std::ios::trunc) << "stamp_ns,tx,ty,tz,qx,qy,qz,qw\n0,0,0,0,0,0,0,1\n"
                                       "100,1,0,0,0,0,0,1\n";
  EXPECT_EQ(read_gt_poses_csv(p).size(), 2u);
  fs::remove(p);
}

TEST_F(SequenceFolder, MissingMapsInTheMetadataAreErrorsNamingTheFile) {
  // A missing key of a const YAML node is an invalid node: IsMap() on it threw
  // YAML::InvalidNode ("invalid node; first invalid key: \"lidar\"", no file). Found by
  // fuzz_seq_metadata (fuzz/regress/seq_metadata/).
  const fs::path d = copy();
  const std::string seq = bytes(d / "sequence.yaml");
  const auto without = [](std::string text, const std::string& key) {
    const std::size_t a = text.find("\n" + key + ":");
    const std::size_t b = text.find('\n', a + 1);
    return text.erase(a, b - a);
  };
  std::ofstream(d / "sequence.yaml", std::ios::trunc) << without(seq, "lidar");
  expect_error_naming([&] { SequenceReader r(d); }, "sequence.yaml");
  std::ofstream(d / "sequence.yaml", std::ios::trunc) << seq;
  const std::string cal = bytes(d / "calibration.yaml");
  std::string no_pose = cal;
  const std::size_t p = no_pose.find("  T_B_S:");
  no_pose.erase(p, no_pose.find('\n', p) - p + 1);
  std::ofstream(d / "calibration.yaml", std::ios::trunc) << no_pose;
  expect_error_naming([&] { SequenceReader r(d); }, "calibration.yaml");
  std::ofstream(d / "calibration.yaml", std::ios::trunc) << cal;
  EXPECT_NO_THROW(SequenceReader r(d));
  fs::remove_all(d);
}

TEST(SequenceWriter, UnwritableFolderIsAnErrorNamingIt) {
  try {
    SequenceWriter w("/proc/semfuse-cannot-write-here", {}, {}, Trajectory{}, {}, {});
    FAIL() << "expected an error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("/proc/semfuse-cannot-write-here"), std::string::npos);
  }
}

}  // namespace
}  // namespace semfuse::io
