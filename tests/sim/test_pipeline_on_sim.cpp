// End-to-end tests of the runtime on a short simulated sequence (frames rendered once into
// memory and replayed). They live with the simulator's tests: only the simulator's folders and
// apps/ include simulator headers.

#include <fmt/format.h>
#include <gtest/gtest.h>
#include <yaml-cpp/yaml.h>

#include <atomic>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <map>
#include <set>
#include <stdexcept>
#include <thread>

#include "semfuse/core/voxel_key.hpp"
#include "semfuse/core/yaml_util.hpp"
#include "semfuse/eval/gt_voxel_map.hpp"
#include "semfuse/io/image_io.hpp"
#include "semfuse/io/ply.hpp"
#include "semfuse/io/sources.hpp"
#include "semfuse/io/taxonomy_yaml.hpp"
#include "semfuse/pipeline/models.hpp"
#include "semfuse/pipeline/pipeline.hpp"
#include "semfuse/pipeline/runtime.hpp"
#include "semfuse/sim/simulated_scene.hpp"

namespace semfuse::pipeline {
namespace {
namespace fs = std::filesystem;
using sim::SimulatedScene;
using sim::SimulatedSceneOptions;

/// Simulated perception for the modules a config enables (what the front-end does).
data::PerceptionModels make_perception_models(const config::PipelineConfig& cfg,
                                              const Taxonomy& tax, std::uint64_t seed) {
  sim::SimulatedModules m;
  m.lidar = cfg.modules.lidar_segmentation;
  m.image = cfg.modules.image_segmentation;
  m.rgb_detector = cfg.modules.rgb_detection;
  m.thermal_detector = cfg.modules.thermal_detection;
  return sim::make_simulated_perception(cfg.sim_perception_config, m, tax, seed);
}

class PipelineOnSim : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    tax_ = new Taxonomy(io::default_taxonomy());
    SimulatedSceneOptions so;
    so.seed = 7;
    so.seconds = 1.6;
    sim_ = new SimulatedScene(so, *tax_);
    auto src = sim_->source(2);
    messages_ = new std::shared_ptr<const std::vector<data::SourceMessage>>(io::read_all(*src));
    calib_ = new std::shared_ptr<const data::RigCalibration>(src->calibration());
    gt_map_ = new std::shared_ptr<const data::GtVoxelMap>(std::make_shared<data::GtVoxelMap>(
        eval::accumulate_gt_voxel_map(*src->scan_pass(), sim_->gt_voxel_size_m(), tax_->size())));
  }
  static void TearDownTestSuite() {
    delete messages_;
    delete calib_;
    delete gt_map_;
    delete sim_;
    delete tax_;
  }

  static std::unique_ptr<data::Source> replay(
      const std::function<bool(const data::SourceMessage&)>& keep = nullptr) {
    auto msgs = *messages_;
    if (keep) {
      auto filtered = std::make_shared<std::vector<data::SourceMessage>>();
      for (const auto& m : **messages_) {
        if (keep(m)) filtered->push_back(m);
      }
      msgs = filtered;
    }
    return io::make_memory_source(msgs, *calib_, sim_->trajectory(), "test scene", true, *gt_map_);
  }

  static RunSummary run(config::PipelineConfig cfg, const fs::path& out = {},
                        std::unique_ptr<data::Source> src = nullptr) {
    if (!src) src = replay();
    auto models = make_perception_models(cfg, *tax_, 0);
    Pipeline p(cfg, *tax_, std::move(models));
    RunOptions ro;
    ro.progress = false;
    return p.run(*src, out, ro);
  }

  static config::PipelineConfig config(int threads) {
    config::PipelineConfig c;
    c.runtime.threads = threads;
    c.output.images_every = 10;
    c.output.clouds_every = 5;
    return c;
  }

  static Taxonomy* tax_;
  static SimulatedScene* sim_;
  static std::shared_ptr<const std::vector<data::SourceMessage>>* messages_;
  static std::shared_ptr<const data::RigCalibration>* calib_;
  static std::shared_ptr<const data::GtVoxelMap>* gt_map_;
};
std::shared_ptr<const data::GtVoxelMap>* PipelineOnSim::gt_map_ = nullptr;
Taxonomy* PipelineOnSim::tax_ = nullptr;
SimulatedScene* PipelineOnSim::sim_ = nullptr;
std::shared_ptr<const std::vector<data::SourceMessage>>* PipelineOnSim::messages_ = nullptr;
std::shared_ptr<const data::RigCalibration>* PipelineOnSim::calib_ = nullptr;

double num(const YAML::Node& n) { return n.IsNull() ? std::nan("") : n.as<double>(); }

TEST_F(PipelineOnSim, WritesEveryOutputAndFusionBeatsLidarOnlyInTheFov) {
  const fs::path out = fs::temp_directory_path() / "semfuse_test_pipeline_out";
  fs::remove_all(out);
  const RunSummary s = run(config(2), out);
  write_report(out, s, *tax_, "test");
  ASSERT_GT(s.report.counts.scans, 10u);
  ASSERT_GT(s.report.counts.images, 30u);
  // metrics.json parses and has the documented keys, IoU in percent.
  const YAML::Node m = YAML::Load(yaml::read_text_file(out / "metrics.json"));
  for (const char* row :
       {"lidar_only", "lidar_only_fov", "fused", "fused_fov", "image_overlay_fov"}) {
    const double miou = num(m["cloud"][row]["miou"]);
    EXPECT_GT(miou, 5.0) << row;
    EXPECT_LE(miou, 100.0) << row;
    EXPECT_TRUE(m["cloud"][row]["iou"].IsMap()) << row;
  }
  // The paper's direction: inside the camera FoV, fusion beats LiDAR-only segmentation.
  EXPECT_GT(num(m["cloud"]["fused_fov"]["miou"]), num(m["cloud"]["lidar_only_fov"]["miou"]) + 3.0);
  // The simulated LiDAR net without adapted normalisation is worse (the paper's observation).
  ASSERT_TRUE(m["cloud"]["lidar_only_unadapted"].IsMap());
  EXPECT_LT(num(m["cloud"]["lidar_only_unadapted"]["miou"]), num(m["cloud"]["lidar_only"]["miou"]));
  EXPECT_GT(num(m["map"]["infinite"]["miou"]), 10.0);
  EXPECT_GT(num(m["map"]["window"]["miou"]), 10.0);
  EXPECT_GT(num(m["cloud_voxel"]["fused_fov"]["miou"]), 10.0);  // GT map known up front
  EXPECT_GT(num(m["image"]["raw"]["miou"]), 10.0);
  EXPECT_GT(num(m["image"]["fused"]["miou"]), 10.0);
  // Temporal smoothing reduces label flips on static structure.
  EXPECT_LT(num(m["image"]["label_flip_rate_fused"]), num(m["image"]["label_flip_rate_raw"]));
  for (const char* st :
       {"lidar_segmentation", "image_segmentation", "cloud_fusion", "image_fusion", "map"}) {
    const YAML::Node t = m["timing"]["stages"][st];
    ASSERT_TRUE(t.IsMap()) << st;
    EXPECT_GT(t["latency_ms_median"].as<double>(), 0.0) << st;
    EXPECT_GE(t["latency_ms_p95"].as<double>(), t["latency_ms_median"].as<double>()) << st;
    EXPECT_GT(t["rate_hz"].as<double>(), 0.0) << st;
    EXPECT_GE(t["cpu_percent"].as<double>(), 0.0) << st;
    EXPECT_EQ(t["drops"].as<int>(), 0) << st;  // offline: nothing dropped
  }
  // End to end: every scan became a fused cloud; the cameras informed most of their view
  // (offline nothing is dropped; occluded points in view are the rest).
  EXPECT_EQ(m["timing"]["fused_clouds"].as<std::size_t>(), s.report.counts.scans);
  EXPECT_GT(num(m["timing"]["fused_cloud_rate_hz"]), 0.0);
  EXPECT_GT(num(m["timing"]["scan_to_cloud_latency_ms_median"]), 0.0);
  EXPECT_GE(num(m["timing"]["scan_to_cloud_latency_ms_p99"]),
            num(m["timing"]["scan_to_cloud_latency_ms_median"]));
  // Each scan's map update reaches the outputs after its cloud (the map works beside the sinks).
  EXPECT_EQ(m["timing"]["map_updates"].as<std::size_t>(), s.report.counts.scans);
  EXPECT_GT(num(m["timing"]["scan_to_map_latency_ms_median"]),
            num(m["timing"]["scan_to_cloud_latency_ms_median"]));
  EXPECT_GE(num(m["timing"]["scan_to_map_latency_ms_p99"]),
            num(m["timing"]["scan_to_map_latency_ms_median"]));
  EXPECT_GT(num(m["cloud"]["fov_camera_coverage"]), 0.8);
  EXPECT_LE(num(m["cloud"]["fov_camera_coverage"]), 1.0);
  EXPECT_GT(m["counts"]["fov_points"].as<std::size_t>(), 10000u);
  // Clouds and images parse; the report embeds PNGs that exist.
  const io::PlyData ply = io::read_ply(out / "clouds" / "000000.ply");
  EXPECT_GT(ply.vertex_count, 10000u);
  EXPECT_TRUE(ply.has("label") && ply.has("confidence") && ply.has("red"));
  EXPECT_FALSE(io::read_image(out / "images" / "rgb0" / "000000_overlay.png").empty());
  EXPECT_FALSE(io::read_image(out / "map_topdown.png").empty());
  EXPECT_FALSE(io::read_image(out / "timing.png").empty());
  EXPECT_TRUE(fs::exists(out / "map.semfuse-map"));
  const std::string md = yaml::read_text_file(out / "report.md");
  EXPECT_NE(md.find("![timing](timing.png)"), std::string::npos);
  EXPECT_NE(md.find("![map](map_topdown.png)"), std::string::npos);
  fs::remove_all(out);
}

TEST_F(PipelineOnSim, OfflineModeIsDeterministicAndPipeliningChangesNothing) {
  const RunSummary a = run(config(2));
  const RunSummary b = run(config(2));
  const RunSummary serial = run(config(1));
  EXPECT_EQ(a.label_digest, b.label_digest);
  EXPECT_EQ(a.label_digest, serial.label_digest);
  EXPECT_DOUBLE_EQ(a.report.cloud.fused.miou_percent, serial.report.cloud.fused.miou_percent);
  EXPECT_DOUBLE_EQ(a.report.map.infinite.miou_percent, b.report.map.infinite.miou_percent);
}

TEST_F(PipelineOnSim, ThermalDropoutDegradesWithAWarningAndDoesNotStall) {
  // The thermal camera stops sending after 0.4 s of data.
  const Stamp cut = sim_->trajectory().start() + from_seconds(0.9);
  config::PipelineConfig c = config(2);
  c.runtime.sensor_timeout_s = 0.3;
  const RunSummary s = run(c, {}, replay([&](const data::SourceMessage& m) {
                             return !(m.image && m.image->camera == "thermal" && m.stamp > cut);
                           }));
  EXPECT_GT(s.report.counts.scans, 10u);
  bool warned = false;
  for (const auto& w : s.report.warnings)
    warned = warned || w.find("'thermal'") != std::string::npos;
  EXPECT_TRUE(warned);
  EXPECT_GT(s.report.cloud.fused.evaluated, 0u);
}

TEST_F(PipelineOnSim, ACameraGapIsWarnedWithItsLengthInSerialAndPipelinedRuns) {
  // rgb0 sends nothing from 0.3 s to 1.1 s of the data (which starts 0.5 s into the
  // trajectory). The silence is measured from its last frame before each scan, not from whatever
  // the reader has emitted since (a reader already past the gap used to hide it), and the same in
  // serial and pipelined runs.
  const Stamp t0 = sim_->trajectory().start() + from_seconds(0.5);
  const auto gap = [&](const data::SourceMessage& m) {
    return !(m.image && m.image->camera == "rgb0" && m.stamp > t0 + from_seconds(0.3) &&
             m.stamp < t0 + from_seconds(1.1));
  };
  for (const int threads : {1, 2}) {
    config::PipelineConfig c = config(threads);
    c.runtime.sensor_timeout_s = 0.3;
    const RunSummary s = run(c, {}, replay(gap));
    std::string warning;
    for (const auto& w : s.report.warnings) {
      if (w.find("camera 'rgb0' sent nothing for 0.") != std::string::npos) warning = w;
    }
    EXPECT_NE(warning.find("fusing without it"), std::string::npos) << threads << " threads";
    EXPECT_EQ(s.report.counts.scans, 16u) << threads << " threads";
  }
}

TEST_F(PipelineOnSim, PerClassImageWeightsNameTaxonomyClasses) {
  config::PipelineConfig c = config(1);
  c.cloud_fusion.class_w_img = {{"person", 0.8f}, {"persn", 0.7f}};
  try {
    (void)run(c);
    ADD_FAILURE() << "an unknown class name in class_w_img must be refused";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("'persn' is not a class"), std::string::npos) << e.what();
  }
  c.cloud_fusion.class_w_img = {{"person", 0.8f}, {"pole", 0.4f}};
  const RunSummary s = run(c);
  EXPECT_GT(s.report.cloud.fused.evaluated, 0u);
}

TEST_F(PipelineOnSim, RealtimeModeDropsOldestWhenBehindAndCompletes) {
  config::PipelineConfig c = config(2);
  c.runtime.realtime = true;
  c.runtime.realtime_speed = 50.0;  // far faster than the stages can go
  const RunSummary s = run(c);
  std::uint64_t drops = 0;
  for (const auto& st : s.report.timing.stages) drops += st.drops;
  EXPECT_GT(drops, 0u);
  EXPECT_GT(s.report.cloud.fused.evaluated, 0u);
  // 50 times faster than recorded loses scans, and the run says how many and where, with every
  // lost scan accounted for (a drop of a stage queue or the outputs' queue, or a failure).
  const std::size_t scans = s.report.counts.scans, clouds = s.report.timing.scan_to_cloud.clouds;
  ASSERT_LT(clouds, scans);
  const std::string said =
      fmt::format("{} of {} scans did not reach the outputs", scans - clouds, scans);
  std::string lost;
  for (const auto& w : s.report.warnings) {
    if (w.find(said) != std::string::npos) lost = w;
  }
  EXPECT_FALSE(lost.empty()) << said;
  EXPECT_EQ(lost.find("unaccounted"), std::string::npos) << lost;
}

TEST_F(PipelineOnSim, RealtimeRunWithoutCameraInputSaysSoInWarningsAndMetrics) {
  config::PipelineConfig c = config(2);
  c.runtime.realtime = true;
  c.runtime.realtime_speed = 1.0;  // paced as recorded: a loaded CI machine still keeps most scans
  // No camera sends anything: every cloud is LiDAR-only in the RGB cameras' view.
  const RunSummary s =
      run(c, {}, replay([](const data::SourceMessage& m) { return m.image == nullptr; }));
  // Real time drops scans when the stages fall behind (4 of the 16 came through under TSan):
  // one cloud in the cameras' view is all the warning needs.
  ASSERT_GT(s.report.timing.scan_to_cloud.clouds, 0u);
  ASSERT_TRUE(s.report.counts.coverage_counted);
  EXPECT_GT(s.report.counts.fov_points, 10000u);
  EXPECT_EQ(s.report.counts.fov_points_covered, 0u);
  EXPECT_DOUBLE_EQ(s.report.counts.fov_camera_coverage(), 0.0);
  bool warned = false;
  for (const auto& w : s.report.warnings)
    warned = warned || w.find("a camera informed only 0 %") != std::string::npos;
  EXPECT_TRUE(warned);
  EXPECT_DOUBLE_EQ(num(YAML::Load(s.metrics.dump())["cloud"]["fov_camera_coverage"]), 0.0);
}

/// Fails on every other frame of each camera: those frames complete with their boxes only, as a
/// frame does whose segmentation a real-time run dropped.
class EveryOtherFrameFails : public data::ImageSegmentationModel {
 public:
  explicit EveryOtherFrameFails(std::unique_ptr<data::ImageSegmentationModel> inner)
      : inner_(std::move(inner)) {}
  ProbabilityImage segment(const data::CameraFrame& image,
                           const data::CameraCalibration& camera) override {
    if (calls_[image.camera]++ % 2 == 1) throw std::runtime_error("test: no segmentation");
    return inner_->segment(image, camera);
  }
  [[nodiscard]] std::string name() const override { return inner_->name(); }

 private:
  std::unique_ptr<data::ImageSegmentationModel> inner_;
  std::map<std::string, int> calls_;
};

TEST_F(PipelineOnSim, AScanTakesTheNearestSegmentedFrameNotABoxesOnlyOneNearer) {
  // Every other frame of each camera has boxes but no segmentation. Cloud fusion (boxes not
  // fused) must take the segmented frame within the tolerance: the cameras inform as many in-view
  // points as with every frame segmented, within the few points a 67 ms older or newer view
  // sees differently. Before, the nearer boxes-only frame was taken and the camera gave nothing.
  config::PipelineConfig c = config(1);
  c.cloud_fusion.fuse_detections = false;
  const RunSummary all = run(c);
  auto models = make_perception_models(c, *tax_, 0);
  models.image = std::make_unique<EveryOtherFrameFails>(std::move(models.image));
  Pipeline p(c, *tax_, std::move(models));
  RunOptions ro;
  ro.progress = false;
  auto src = replay();
  const RunSummary half = p.run(*src, {}, ro);
  const double full = all.report.counts.fov_camera_coverage();
  ASSERT_GT(full, 0.8);
  EXPECT_GT(half.report.counts.fov_camera_coverage(), full - 0.03)
      << half.report.counts.fov_points_covered << " of " << half.report.counts.fov_points;
}

TEST_F(PipelineOnSim, GtVoxelMapBuiltBeforeTheRunEqualsTheOneBuiltOnTheWay) {
  // Scans are scored against the GT voxel map while the run goes on (paper Table III), so the map
  // is built from a scan-only pass before the run; it must equal the map built from the scans
  // the full source delivers.
  const data::GtVoxelMap& before = **gt_map_;
  eval::GtVoxelAccumulator acc(sim_->gt_voxel_size_m(), tax_->size());
  for (const auto& m : **messages_) {
    if (m.scan) acc.add(*m.scan, sim_->trajectory(), (*calib_)->T_B_L);
  }
  const data::GtVoxelMap later = acc.result();
  ASSERT_GT(later.voxels.size(), 1000u);
  ASSERT_EQ(before.voxels.size(), later.voxels.size());
  for (std::size_t i = 0; i < later.voxels.size(); ++i) {
    const data::GtVoxel& a = before.voxels[i];
    const data::GtVoxel& b = later.voxels[i];
    ASSERT_TRUE(a.ix == b.ix && a.iy == b.iy && a.iz == b.iz && a.label == b.label) << i;
  }
  // Without the pre-pass the map rows are still scored (map built on the way), the per-scan
  // voxel rows are not.
  auto src = io::make_memory_source(*messages_, *calib_, sim_->trajectory(), "no gt map", true);
  config::PipelineConfig cfg = config(1);
  Pipeline p(cfg, *tax_, make_perception_models(cfg, *tax_, 0));
  RunOptions ro;
  ro.progress = false;
  ro.gt_map_before_run = false;
  const RunSummary r = p.run(*src, {}, ro);
  EXPECT_GT(r.report.map.infinite.evaluated, 0u);
  EXPECT_EQ(r.report.cloud_voxel.fused.evaluated, 0u);
}

/// Records what the runtime delivers.
class RecordingSink final : public Sink {
 public:
  void on_scan(const FusedScan& s) override {
    // Scans in order, each before its map update (the map does not delay the cloud, so it may
    // be a few scans behind).
    if (s.seq != scans || map_updates > s.seq) ++out_of_order;
    ++scans;
    points += s.cloud->size();
    ids.push_back(s.id);
    if (s.points_W == nullptr || s.latency_ms <= 0) ++incomplete;
  }
  void on_frame(const FusedFrame& f) override { frames += f.labels != nullptr ? 1 : 0; }
  void on_map(const MapUpdate& u) override {
    if (u.scan_seq != map_updates || u.scan_seq >= scans) ++out_of_order;
    ++map_updates;
    changed += u.changed != nullptr ? u.changed->size() : 0;
  }
  void on_stats(const StageTable& t) override { stats += t.stages.empty() ? 0 : 1; }
  void on_finish(const RunEnd& e) override {
    finished = true;
    map_voxels = e.map != nullptr ? e.map->size() : 0;
  }
  std::size_t scans = 0, frames = 0, points = 0, map_updates = 0, changed = 0, stats = 0;
  std::size_t out_of_order = 0, incomplete = 0;
  std::size_t map_voxels = 0;
  bool finished = false;
  std::vector<std::string> ids;
};

TEST_F(PipelineOnSim, PushedMessagesReachEverySinkAndMatchTheReplay) {
  const config::PipelineConfig cfg = config(2);
  const RunSummary replayed = run(cfg);
  data::PerceptionModels models = make_perception_models(cfg, *tax_, 0);
  RuntimeOptions opt;
  opt.map_updates = true;
  Runtime rt(cfg, *tax_, models, opt);
  RecordingSink a, b;
  rt.add_sink(a);
  rt.add_sink(b);
  rt.start(*calib_);
  // Poses one at a time, each message after the poses that cover it.
  const auto& poses = sim_->trajectory().poses();
  std::size_t next_pose = 0;
  for (const auto& m : **messages_) {
    const Stamp horizon = m.stamp + from_millis(200);
    while (next_pose < poses.size() && poses[next_pose].stamp <= horizon) {
      rt.push_pose(poses[next_pose].stamp, poses[next_pose].T_W_B);
      ++next_pose;
    }
    rt.push(m);
  }
  const RuntimeTotals t = rt.finish();
  EXPECT_EQ(t.label_digest, replayed.label_digest);
  EXPECT_EQ(t.scans, replayed.report.counts.scans);
  for (const RecordingSink* s : {&a, &b}) {
    EXPECT_EQ(s->scans, t.scans);
    EXPECT_GT(s->frames, 10u);
    EXPECT_EQ(s->map_updates, t.scans);
    EXPECT_EQ(s->out_of_order, 0u) << "each scan's on_scan before its on_map, in scan order";
    EXPECT_EQ(s->incomplete, 0u) << "every scan with world points and a latency";
    EXPECT_GT(s->changed, 1000u);
    EXPECT_GE(s->stats, 1u);
    EXPECT_TRUE(s->finished);
    EXPECT_EQ(s->map_voxels, replayed.report.map.voxels);
  }
  EXPECT_EQ(a.ids, b.ids);
}

/// A sink that mirrors the map from its updates, as the ROS map topic and the viewer do. It
/// takes nothing until `release` (the outputs' queue fills and drops), then everything.
class MirroringSink final : public Sink {
 public:
  MirroringSink(const std::atomic<bool>& release, float voxel_size_m)
      : release_(release), inv_voxel_(1.0 / voxel_size_m) {}
  void on_scan(const FusedScan&) override { wait(); }
  void on_frame(const FusedFrame&) override { wait(); }
  void on_map(const MapUpdate& u) override {
    wait();
    ++updates;
    if (resends > 0) ++after_resend;  // the resend update is the last one
    if (u.resend) {
      ++resends;
      if (u.points_W != nullptr) ++malformed;
    } else if (u.points_W == nullptr) {
      ++malformed;
    }
    if (u.changed == nullptr) return;
    if (!u.resend) {
      // A scan's update re-sends at most as many voxels as its own (at least 4096).
      std::set<std::uint64_t> own;
      for (std::size_t i = 0; i < u.points_W->size(); ++i) {
        if (const auto k = voxel_key_of(u.points_W->point(i), inv_voxel_)) own.insert(*k);
      }
      if (u.changed->size() > 2 * own.size() + 4096) ++over_budget;
    }
    for (const map::VoxelInfo& v : *u.changed) {
      mirror[pack_voxel_key(v.index.x(), v.index.y(), v.index.z())] = v.label;
    }
  }
  void on_finish(const RunEnd& e) override {
    // The map at the end against the mirror: voxels it lacks, voxels with another label.
    if (e.map == nullptr) return;
    map_voxels = e.map->size();
    e.map->for_each(map::Horizon::infinite, [&](const map::VoxelView& v) {
      const auto it = mirror.find(pack_voxel_key(v.index.x(), v.index.y(), v.index.z()));
      if (it == mirror.end()) {
        ++missing;
      } else if (it->second != v.label) {
        ++stale;
      }
    });
  }
  std::map<std::uint64_t, Label> mirror;
  std::size_t updates = 0, map_voxels = 0, missing = 0, stale = 0;
  std::size_t resends = 0, after_resend = 0, malformed = 0, over_budget = 0;

 private:
  void wait() const {
    while (!release_) std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  const std::atomic<bool>& release_;
  double inv_voxel_;
};

TEST_F(PipelineOnSim, RealtimeAMapMirrorMissesNoVoxelWhenTheOutputsDropMapUpdates) {
  // Real time, the outputs' queue drops map updates when the sinks fall behind. A sink that
  // mirrors the map from them (ROS map topic, viewer) lost the voxels of a dropped update that
  // no later scan touched; now later updates (at the end, one last one) re-send those voxels in
  // their current state, and the mirror ends equal to the map.
  config::PipelineConfig cfg = config(2);
  cfg.runtime.realtime = true;
  data::PerceptionModels models = make_perception_models(cfg, *tax_, 0);
  RuntimeOptions opt;
  opt.map_updates = true;
  Runtime rt(cfg, *tax_, models, opt);
  std::atomic<bool> release{false};
  MirroringSink sink(release, cfg.map.voxel_size_m);
  rt.add_sink(sink);
  rt.start(*calib_);
  rt.push_trajectory(sim_->trajectory());
  // Paced as recorded (the stages keep up), while the sink takes nothing: the outputs' queue
  // (9 items) gets a scan and a map update per scan, and frames.
  const auto t0 = std::chrono::steady_clock::now();
  const Stamp s0 = (*messages_)->front().stamp;
  for (const auto& m : **messages_) {
    std::this_thread::sleep_until(t0 + std::chrono::nanoseconds(m.stamp - s0));
    rt.push(m);
  }
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  release = true;
  const RuntimeTotals t = rt.finish();
  bool dropped = false;
  for (const std::string& w : t.warnings) {
    if (w.find("map update(s)") != std::string::npos) dropped = true;
  }
  ASSERT_TRUE(dropped) << "the outputs must have dropped map updates for this test";
  EXPECT_GT(sink.map_voxels, 1000u);
  EXPECT_EQ(sink.missing, 0u) << "of " << sink.map_voxels << " map voxels, after " << sink.updates
                              << " updates";
  EXPECT_EQ(sink.stale, 0u) << "voxels whose mirrored label is not the map's";
  EXPECT_EQ(sink.mirror.size(), sink.map_voxels);
  EXPECT_LE(sink.resends, 1u);
  EXPECT_EQ(sink.after_resend, 0u) << "the resend update comes last";
  EXPECT_EQ(sink.malformed, 0u) << "points_W: a scan's for its update, null for the resend";
  EXPECT_EQ(sink.over_budget, 0u) << "updates re-send at most their own voxel count (or 4096)";
}

/// A sink that falls behind the stages (as PNG outputs of every frame do on a slow machine): it
/// takes nothing while the source is still pushing (until it has pushed everything or pushed
/// nothing for 300 ms), and records how far the source was ahead of what it delivered.
class StalledSink final : public Sink {
 public:
  StalledSink(const std::atomic<std::size_t>& pushed, const std::atomic<bool>& source_done)
      : pushed_(pushed), source_done_(source_done) {}
  void on_scan(const FusedScan&) override { delivered(); }
  void on_frame(const FusedFrame&) override { delivered(); }
  void delivered() {
    using Clock = std::chrono::steady_clock;
    std::size_t seen = pushed_.load();
    auto changed = Clock::now();
    while (!released_ && !source_done_ && Clock::now() - changed < std::chrono::milliseconds(300)) {
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
      if (pushed_.load() != seen) seen = pushed_.load(), changed = Clock::now();
    }
    released_ = true;
    ++count;
    const std::size_t p = pushed_.load();
    max_ahead = std::max(max_ahead, p - std::min(p, count));
  }
  std::size_t count = 0, max_ahead = 0;

 private:
  const std::atomic<std::size_t>& pushed_;
  const std::atomic<bool>& source_done_;
  bool released_ = false;
};

TEST_F(PipelineOnSim, OfflineTheSourceWaitsForASlowSinkInsteadOfQueueingWithoutBound) {
  // Offline nothing is dropped, so results a slow sink has not taken yet wait in memory: without
  // back-pressure the source pushed the whole sequence while the sink took nothing (a 15 s run
  // with image outputs grew to 3.2 GB). The source now waits once the sinks are
  // kOfflineSinkBacklog items behind, and every result still arrives.
  config::PipelineConfig cfg = config(2);
  data::PerceptionModels models = make_perception_models(cfg, *tax_, 0);
  Runtime rt(cfg, *tax_, models);
  std::atomic<std::size_t> pushed{0};
  std::atomic<bool> source_done{false};
  StalledSink sink(pushed, source_done);
  rt.add_sink(sink);
  rt.start(*calib_);
  rt.push_trajectory(sim_->trajectory());
  for (const auto& m : **messages_) {
    rt.push(m);
    ++pushed;
  }
  source_done = true;
  const RuntimeTotals t = rt.finish();
  ASSERT_GT(pushed.load(), 60u);
  EXPECT_EQ(t.failed_messages, 0u);
  EXPECT_GE(sink.count, t.scans) << "every fused scan (and frame) reached the sink";
  // Ahead by the sink backlog plus what the stages hold (queues of 4, frames waiting for their
  // scan); without back-pressure: every message.
  EXPECT_LT(sink.max_ahead, 50u) << "of " << pushed.load() << " messages";
}

TEST_F(PipelineOnSim, PoseHistoryBoundsTheSnapshotsWithoutChangingLabels) {
  // Poses pushed live are kept only pose_history_s behind the newest one; 0.5 s still covers
  // every message (pushed at most 0.2 s after its poses), so labels equal the replay's.
  const config::PipelineConfig cfg = config(1);
  const RunSummary replayed = run(cfg);
  const auto live = [&](double history_s) {
    data::PerceptionModels models = make_perception_models(cfg, *tax_, 0);
    RuntimeOptions opt;
    opt.pose_history_s = history_s;
    Runtime rt(cfg, *tax_, models, opt);
    rt.start(*calib_);
    const auto& poses = sim_->trajectory().poses();
    std::size_t next_pose = 0;
    for (const auto& m : **messages_) {
      while (next_pose < poses.size() && poses[next_pose].stamp <= m.stamp + from_millis(200)) {
        rt.push_pose(poses[next_pose].stamp, poses[next_pose].T_W_B);
        ++next_pose;
      }
      rt.push(m);
    }
    return rt.finish();
  };
  const RuntimeTotals kept = live(0.5);
  EXPECT_EQ(kept.label_digest, replayed.label_digest);
  EXPECT_EQ(kept.failed_messages, 0u);
  // 10 ms of history drops the poses a scan's sweep needs: the trimming is real.
  EXPECT_NE(live(0.01).label_digest, replayed.label_digest);
}

TEST_F(PipelineOnSim, PoseThatGoesBackInTimeIsRefusedAtPush) {
  const config::PipelineConfig cfg = config(1);
  data::PerceptionModels models = make_perception_models(cfg, *tax_, 0);
  Runtime rt(cfg, *tax_, models);
  rt.start(*calib_);
  const auto& poses = sim_->trajectory().poses();
  rt.push_pose(poses[5].stamp, poses[5].T_W_B);
  EXPECT_THROW(rt.push_pose(poses[4].stamp, poses[4].T_W_B), InputError);
  EXPECT_THROW(rt.push_pose(poses[5].stamp, poses[5].T_W_B), InputError);
  rt.push_pose(poses[6].stamp, poses[6].T_W_B);
  (void)rt.finish();
}

TEST_F(PipelineOnSim, PushBeforeStartIsAnError) {
  const config::PipelineConfig cfg = config(1);
  data::PerceptionModels models = make_perception_models(cfg, *tax_, 0);
  Runtime rt(cfg, *tax_, models);
  EXPECT_THROW(rt.push((**messages_).front()), Error);
  EXPECT_THROW((void)rt.finish(), Error);
}

}  // namespace
}  // namespace semfuse::pipeline
