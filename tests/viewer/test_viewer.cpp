// The viewer library without HTTP: the map message, people in the map, the sink's bounded
// hand-over, a finished run's folder, and the rules on which files may be served.

#include <gtest/gtest.h>

#include <chrono>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <thread>

#include "semfuse/core/error.hpp"
#include "semfuse/io/atomic_file.hpp"
#include "semfuse/io/taxonomy_yaml.hpp"
#include "semfuse/map/semantic_map.hpp"
#include "semfuse/viewer/people.hpp"
#include "semfuse/viewer/run_folder.hpp"
#include "semfuse/viewer/viewer_sink.hpp"
#include "semfuse/viewer/viewer_state.hpp"
#include "semfuse/viewer/web_paths.hpp"

namespace semfuse::viewer {
namespace {
namespace fs = std::filesystem;

fs::path fresh_dir(const std::string& name) {
  const fs::path d = fs::temp_directory_path() / ("semfuse_viewer_" + name);
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

VoxelSample voxel(int x, int y, int z, Label label, float conf = 0.9f) {
  VoxelSample v;
  v.index = {x, y, z};
  v.mean_W = v.index.cast<float>() * 0.25f + Eigen::Vector3f::Constant(0.125f);
  v.label = label;
  v.confidence = conf;
  return v;
}

/// Decoded map message: sequence number and voxels per block key.
struct Delta {
  std::uint32_t seq = 0;
  std::map<std::tuple<int, int, int>, std::vector<Label>> blocks;
};

template <typename T>
T get(const std::string& s, std::size_t& off) {
  T v;
  std::memcpy(&v, s.data() + off, sizeof(T));
  off += sizeof(T);
  return v;
}

Delta decode(const std::string& msg) {
  EXPECT_EQ(msg.substr(0, 4), "SFVM");
  std::size_t off = 4;
  EXPECT_EQ(get<std::uint32_t>(msg, off), 1u);
  Delta d;
  d.seq = get<std::uint32_t>(msg, off);
  const auto blocks = get<std::uint32_t>(msg, off);
  off += 8;  // voxel size, reserved
  for (std::uint32_t b = 0; b < blocks; ++b) {
    const int x = get<std::int32_t>(msg, off), y = get<std::int32_t>(msg, off),
              z = get<std::int32_t>(msg, off);
    const auto n = get<std::uint32_t>(msg, off);
    auto& labels = d.blocks[{x, y, z}];
    for (std::uint32_t i = 0; i < n; ++i) {
      off += 12;
      labels.push_back(static_cast<Label>(msg[off]));
      off += 4;
    }
  }
  EXPECT_EQ(off, msg.size());
  return d;
}

TEST(ViewerState, MapDeltaHoldsOnlyTheBlocksChangedSinceTheGivenSequence) {
  ViewerState state(io::default_taxonomy(), 0.25, "test");
  const std::vector<VoxelSample> first{voxel(0, 0, 0, 1), voxel(1, 0, 0, 1), voxel(8, 0, 0, 2),
                                       voxel(-1, 0, 0, 3)};
  state.update_voxels(first);
  const Delta all = decode(state.map_delta(0));
  ASSERT_EQ(all.blocks.size(), 3u);  // blocks (0,0,0), (2,0,0) and (-1,0,0): floor division
  EXPECT_EQ(all.blocks.at({0, 0, 0}).size(), 2u);
  EXPECT_EQ(all.blocks.count({-1, 0, 0}), 1u);

  state.update_voxels(std::vector<VoxelSample>{voxel(9, 1, 1, 4)});  // block (2,0,0) again
  const Delta since = decode(state.map_delta(all.seq));
  ASSERT_EQ(since.blocks.size(), 1u);
  EXPECT_EQ(since.blocks.at({2, 0, 0}).size(), 2u);  // the whole block, both voxels
  EXPECT_TRUE(decode(state.map_delta(since.seq)).blocks.empty());
}

TEST(ViewerState, CountsFollowRelabelledVoxelsAndAReplacedMap) {
  const Taxonomy tax = io::default_taxonomy();
  ViewerState state(tax, 0.25, "test");
  state.update_voxels(std::vector<VoxelSample>{voxel(0, 0, 0, 1), voxel(5, 5, 5, 1)});
  state.update_voxels(std::vector<VoxelSample>{voxel(0, 0, 0, 2)});  // relabelled
  auto counts = state.voxel_counts_by_class();
  EXPECT_EQ(counts[1], 1u);
  EXPECT_EQ(counts[2], 1u);
  const std::uint32_t before = decode(state.map_delta(0)).seq;
  state.replace_voxels(std::vector<VoxelSample>{voxel(100, 0, 0, 3)});
  counts = state.voxel_counts_by_class();
  EXPECT_EQ(counts[1] + counts[2], 0u);
  EXPECT_EQ(counts[3], 1u);
  const Delta d = decode(state.map_delta(before));  // the emptied blocks are sent, empty
  EXPECT_TRUE(d.blocks.at({0, 0, 0}).empty());
  EXPECT_EQ(d.blocks.at({25, 0, 0}).size(), 1u);
}

TEST(ViewerState, ImagesReplacedBeforeAnyPageFetchedThemAreCounted) {
  ViewerState state(io::default_taxonomy(), 0.25, "test");
  const auto bytes = std::make_shared<const std::string>("jpeg");
  state.set_image(0, {"rgb0", "000001", "image/jpeg", bytes, 0});
  state.set_image(0, {"rgb0", "000002", "image/jpeg", bytes, 0});
  ASSERT_TRUE(state.image(0).has_value());
  EXPECT_EQ(state.image(0)->id, "000002");
  state.set_image(0, {"rgb0", "000003", "image/jpeg", bytes, 0});
  EXPECT_FALSE(state.image(1).has_value());
  io::Json s = state.summary();
  EXPECT_NE(s.dump(-1).find("\"unseen_images\":1"), std::string::npos) << s.dump(-1);
}

TEST(People, TouchingPersonVoxelsAreOneGroupAtTheirMeanPosition) {
  std::vector<PersonVoxel> v;
  for (int z = 0; z < 6; ++z) v.push_back({{0, 0, z}, {0.f, 0.f, 0.25f * z}, 0.8f});  // a person
  v.push_back({{0, 2, 0}, {0.f, 0.5f, 0.f}, 0.6f});  // one empty voxel apart: bridged
  for (int z = 0; z < 4; ++z) v.push_back({{40, 0, z}, {10.f, 0.f, 0.25f * z}, 0.5f});
  for (int z = 0; z < 3; ++z) v.push_back({{-40, 0, z}, {-10.f, 0.f, 0.f}, 0.5f});  // noise
  const auto people = find_people(v);
  ASSERT_EQ(people.size(), 2u);
  EXPECT_EQ(people[0].voxels, 7u);
  EXPECT_NEAR(people[0].position_W.z(), (0.25f * 15) / 7, 1e-5);
  EXPECT_NEAR(people[1].position_W.x(), 10.f, 1e-5);
  EXPECT_NEAR(people[1].confidence, 0.5f, 1e-6);
}

TEST(WebPaths, OnlyPlainFilesInsideTheFolderAreResolved) {
  const fs::path root = fresh_dir("paths") / "out";
  fs::create_directories(root / "images");
  io::write_file_atomic(root / "images" / "a.png", "png");
  io::write_file_atomic(root.parent_path() / "secret.txt", "secret");
  fs::create_symlink(root.parent_path() / "secret.txt", root / "link.txt");
  fs::create_symlink(root / "images" / "a.png", root / "inside.png");
  EXPECT_TRUE(resolve_under(root, "images/a.png").has_value());
  EXPECT_TRUE(resolve_under(root, "inside.png").has_value());  // a link that stays inside
  for (const char* bad :
       {"../secret.txt", "images/../../secret.txt", "/etc/passwd", "link.txt", "images", "images/",
        "./images/a.png", "images//a.png", "images\\a.png", "missing.png", ""}) {
    EXPECT_FALSE(resolve_under(root, bad).has_value()) << bad;
  }
  EXPECT_FALSE(resolve_under(root, std::string("images/a.png\0x", 14)).has_value());
}

TEST(WebPaths, BindAddressesAndTokens) {
  EXPECT_EQ(parse_bind("0.0.0.0:9000").host, "0.0.0.0");
  EXPECT_EQ(parse_bind("0.0.0.0:9000").port, 9000);
  EXPECT_EQ(parse_bind(":0").host, "127.0.0.1");
  EXPECT_EQ(parse_bind("[::1]:80").host, "::1");
  EXPECT_THROW((void)parse_bind("localhost"), InputError);
  EXPECT_THROW((void)parse_bind("1.2.3.4:http"), InputError);
  EXPECT_THROW((void)parse_bind("1.2.3.4:70000"), InputError);
  EXPECT_TRUE(is_loopback("127.0.0.1"));
  EXPECT_TRUE(is_loopback("::1"));
  EXPECT_FALSE(is_loopback("0.0.0.0"));
  EXPECT_FALSE(is_loopback("192.168.1.2"));
  EXPECT_TRUE(token_matches("s3cret", "s3cret"));
  EXPECT_FALSE(token_matches("s3cret", "s3cre"));
  EXPECT_FALSE(token_matches("s3cret", "s3cret!"));
  EXPECT_FALSE(token_matches("", ""));
}

map::VoxelInfo info(int x, Label label) {
  map::VoxelInfo v;
  v.index = {x, 0, 0};
  v.mean_W = {0.25f * x, 0.f, 0.f};
  v.probabilities.assign(15, 0.f);
  v.probabilities[label] = 1.f;
  v.label = label;
  return v;
}

TEST(ViewerSink, MapUpdatesArriveMergedAndFramesBeyondTheWorkerAreDroppedAndCounted) {
  const Taxonomy tax = io::default_taxonomy();
  ViewerState state(tax, 0.25, "test");
  ViewerSink sink(state);
  data::RigCalibration calib;
  calib.cameras.resize(1);
  calib.cameras[0].name = "rgb0";
  const ProbabilityImage raw(64, 48, tax.size());
  const std::vector<Label> labels(64 * 48, 3);
  data::CameraFrame cf;
  cf.image = cv::Mat(480, 640, CV_8UC3, cv::Scalar(40, 80, 120));
  pipeline::FusedFrame f;
  f.calibration = &calib;
  f.frame = &cf;
  f.raw = &raw;
  f.labels = &labels;
  constexpr int kFrames = 200;
  for (int i = 0; i < kFrames; ++i) {
    f.id = std::to_string(i);
    sink.on_frame(f);  // far faster than the worker renders and encodes 640×480 JPEGs
    const std::vector<map::VoxelInfo> changed{info(i, 1), info(0, i % 2 == 0 ? 2 : 4)};
    pipeline::MapUpdate u;
    u.changed = &changed;
    sink.on_map(u);
  }
  sink.flush();
  const ViewerCounters c = sink.counters();
  EXPECT_EQ(c.frames, static_cast<std::uint64_t>(kFrames));
  EXPECT_GT(c.dropped_frames, 0u);
  ASSERT_TRUE(state.image(0).has_value());
  EXPECT_EQ(state.image(0)->id, std::to_string(kFrames - 1));  // the newest frame always shows
  const auto counts = state.voxel_counts_by_class();
  EXPECT_EQ(counts[1], static_cast<std::size_t>(kFrames - 1));  // voxels 1..199
  EXPECT_EQ(counts[4], 1u);                                     // voxel 0: its last state
  EXPECT_EQ(counts[2], 0u);
}

TEST(RunFolder, AFinishedRunsMapOverlaysAndStagesAreLoaded) {
  const Taxonomy tax = io::default_taxonomy();
  const fs::path dir = fresh_dir("run");
  map::SemanticMap m(map::MapConfig{}, tax.size());
  PointCloud p;
  p.x = {0.1f, 5.1f, 5.2f};
  p.y = {0.1f, 0.1f, 0.1f};
  p.z = {0.1f, 0.1f, 0.1f};
  ClassProbabilities probs(3, tax.size());
  for (std::size_t i = 0; i < 3; ++i) probs.row(i)[i == 0 ? 0 : 8] = 1.f;
  (void)m.integrate(p, probs, 0, 0);
  io::write_file_atomic(dir / "map.semfuse-map",
                        [&](std::ostream& out) { m.save(out, tax.fingerprint()); });
  io::write_file_atomic(dir / "images" / "rgb0" / "000001_overlay.png", "older");
  io::write_file_atomic(dir / "images" / "rgb0" / "000016_overlay.png", "newer");
  io::write_file_atomic(dir / "images" / "rgb0" / "000016_labels.png", "labels");
  io::write_file_atomic(dir / "metrics.json",
                        R"({"timing": {"stages": {"map": {"rate_hz": 9.5, "drops": 2}},
                            "wall_s": 3.0}})");
  const auto state = open_run_folder(dir, tax);
  const auto counts = state->voxel_counts_by_class();
  EXPECT_EQ(counts[0], 1u);
  EXPECT_EQ(counts[8], 1u);  // two points in one voxel
  ASSERT_TRUE(state->image(0).has_value());
  EXPECT_EQ(*state->image(0)->bytes, "newer");
  const std::string s = state->summary().dump(-1);
  EXPECT_NE(s.find(R"("stages":{"map":{)"), std::string::npos) << s;
  EXPECT_NE(s.find(R"("drops":2)"), std::string::npos) << s;
  EXPECT_NE(s.find(R"("finished":true)"), std::string::npos) << s;
}

TEST(RunFolder, AFolderWithoutRunOutputOrADamagedMapIsAnErrorNamingIt) {
  const Taxonomy tax = io::default_taxonomy();
  const fs::path dir = fresh_dir("empty");
  try {
    (void)open_run_folder(dir, tax);
    FAIL() << "no error";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find(dir.string()), std::string::npos) << e.what();
  }
  io::write_file_atomic(dir / "map.semfuse-map", "not a map");
  try {
    (void)open_run_folder(dir, tax);
    FAIL() << "no error";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("map.semfuse-map"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace semfuse::viewer
