// End-to-end tests of the runtime on a short simulated sequence (frames rendered once into
// memory and replayed), and on a KITTI object folder with a damaged file.

#include <gtest/gtest.h>
#include <yaml-cpp/yaml.h>

#include <filesystem>
#include <fstream>

#include "semfuse/io/image_io.hpp"
#include "semfuse/io/ply.hpp"
#include "semfuse/io/taxonomy_yaml.hpp"
#include "semfuse/io/yaml_util.hpp"
#include "semfuse/pipeline/pipeline.hpp"
#include "semfuse/pipeline/source.hpp"
#include "semfuse/sim/simulator.hpp"

namespace semfuse::pipeline {
namespace {
namespace fs = std::filesystem;

class PipelineOnSim : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    tax_ = new Taxonomy(io::default_taxonomy());
    sim::SimConfig sc;
    sc.seed = 7;
    sc.seconds = 1.6;
    sim_ = new sim::Simulator(sc, *tax_);
    SimulatorSourceOptions so;
    so.render_threads = 2;
    auto src = make_simulator_source(*sim_, so);
    messages_ = new std::shared_ptr<const std::vector<SourceMessage>>(read_all(*src));
    calib_ = new std::shared_ptr<const SequenceCalibration>(src->calibration());
    (void)src->next();  // exhausted: the GT voxel map is complete now
    gt_map_ = new std::shared_ptr<const GtVoxelMap>(std::make_shared<GtVoxelMap>(*src->gt_map()));
  }
  static void TearDownTestSuite() {
    delete messages_;
    delete calib_;
    delete gt_map_;
    delete sim_;
    delete tax_;
  }

  static std::unique_ptr<Source> replay(
      const std::function<bool(const SourceMessage&)>& keep = nullptr) {
    auto msgs = *messages_;
    if (keep) {
      auto filtered = std::make_shared<std::vector<SourceMessage>>();
      for (const auto& m : **messages_) {
        if (keep(m)) filtered->push_back(m);
      }
      msgs = filtered;
    }
    return make_memory_source(msgs, *calib_, sim_->trajectory(), "test scene", true, *gt_map_);
  }

  static RunSummary run(io::PipelineConfig cfg, const fs::path& out = {},
                        std::unique_ptr<Source> src = nullptr) {
    if (!src) src = replay();
    auto models = make_perception_models(cfg, *tax_, 0);
    Pipeline p(cfg, *tax_, std::move(models));
    p.set_progress(false);
    return p.run(*src, out);
  }

  static io::PipelineConfig config(int threads) {
    io::PipelineConfig c;
    c.runtime.threads = threads;
    c.output.images_every = 10;
    c.output.clouds_every = 5;
    return c;
  }

  static Taxonomy* tax_;
  static sim::Simulator* sim_;
  static std::shared_ptr<const std::vector<SourceMessage>>* messages_;
  static std::shared_ptr<const SequenceCalibration>* calib_;
  static std::shared_ptr<const GtVoxelMap>* gt_map_;
};
std::shared_ptr<const GtVoxelMap>* PipelineOnSim::gt_map_ = nullptr;
Taxonomy* PipelineOnSim::tax_ = nullptr;
sim::Simulator* PipelineOnSim::sim_ = nullptr;
std::shared_ptr<const std::vector<SourceMessage>>* PipelineOnSim::messages_ = nullptr;
std::shared_ptr<const SequenceCalibration>* PipelineOnSim::calib_ = nullptr;

double num(const YAML::Node& n) { return n.IsNull() ? std::nan("") : n.as<double>(); }

TEST_F(PipelineOnSim, WritesEveryOutputAndFusionBeatsLidarOnlyInTheFov) {
  const fs::path out = fs::temp_directory_path() / "semfuse_test_pipeline_out";
  fs::remove_all(out);
  const RunSummary s = run(config(2), out);
  write_report(out, s, *tax_, "test");
  ASSERT_GT(s.scans, 10u);
  ASSERT_GT(s.images, 30u);
  // metrics.json parses and has the documented keys, IoU in percent.
  const YAML::Node m = YAML::Load(io::read_text_file(out / "metrics.json"));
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
  // Clouds and images parse; the report embeds PNGs that exist.
  const io::PlyData ply = io::read_ply(out / "clouds" / "000000.ply");
  EXPECT_GT(ply.vertex_count, 10000u);
  EXPECT_TRUE(ply.has("label") && ply.has("confidence") && ply.has("red"));
  EXPECT_FALSE(io::read_image(out / "images" / "rgb0" / "000000_overlay.png").empty());
  EXPECT_FALSE(io::read_image(out / "map_topdown.png").empty());
  EXPECT_FALSE(io::read_image(out / "timing.png").empty());
  EXPECT_TRUE(fs::exists(out / "map.semfuse-map"));
  const std::string md = io::read_text_file(out / "report.md");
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
  EXPECT_DOUBLE_EQ(a.cloud_rows[2].result.miou_percent, serial.cloud_rows[2].result.miou_percent);
  EXPECT_DOUBLE_EQ(a.map_rows[0].result.miou_percent, b.map_rows[0].result.miou_percent);
}

TEST_F(PipelineOnSim, ThermalDropoutDegradesWithAWarningAndDoesNotStall) {
  // The thermal camera stops sending after 0.4 s of data.
  const Stamp cut = sim_->trajectory().start() + from_seconds(0.9);
  io::PipelineConfig c = config(2);
  c.runtime.sensor_timeout_s = 0.3;
  const RunSummary s = run(c, {}, replay([&](const SourceMessage& m) {
                             return !(m.image && m.image->camera == "thermal" && m.stamp > cut);
                           }));
  EXPECT_GT(s.scans, 10u);
  bool warned = false;
  for (const auto& w : s.warnings) warned = warned || w.find("'thermal'") != std::string::npos;
  EXPECT_TRUE(warned);
  EXPECT_GT(s.cloud_rows[2].result.evaluated, 0u);
}

TEST_F(PipelineOnSim, RealtimeModeDropsOldestWhenBehindAndCompletes) {
  io::PipelineConfig c = config(2);
  c.runtime.realtime = true;
  c.runtime.realtime_speed = 50.0;  // far faster than the stages can go
  const RunSummary s = run(c);
  std::uint64_t drops = 0;
  for (const auto& st : s.stages) drops += st.drops;
  EXPECT_GT(drops, 0u);
  EXPECT_GT(s.cloud_rows[2].result.evaluated, 0u);
}

TEST_F(PipelineOnSim, GtVoxelMapIsKnownBeforeTheFirstScanAndEqualsTheOneBuiltOnTheWay) {
  // Scans are scored against the GT voxel map while the run goes on (paper Table III), so the
  // simulator source must know the map up front; it must be the same map as the one built from
  // the delivered scans.
  SimulatorSourceOptions so;
  so.render_threads = 2;
  auto up_front = make_simulator_source(*sim_, so);
  const GtVoxelMap* before = up_front->gt_map();
  ASSERT_NE(before, nullptr);
  const GtVoxelMap& built = **gt_map_;  // precompute on, read to the end in SetUpTestSuite
  so.precompute_gt_map = false;
  auto on_the_way = make_simulator_source(*sim_, so);
  EXPECT_EQ(on_the_way->gt_map(), nullptr);
  while (on_the_way->next()) {
  }
  ASSERT_NE(on_the_way->gt_map(), nullptr);
  const GtVoxelMap& later = *on_the_way->gt_map();
  ASSERT_GT(later.voxels.size(), 1000u);
  ASSERT_EQ(before->voxels.size(), later.voxels.size());
  ASSERT_EQ(built.voxels.size(), later.voxels.size());
  for (std::size_t i = 0; i < later.voxels.size(); ++i) {
    const GtVoxel& a = before->voxels[i];
    const GtVoxel& b = later.voxels[i];
    ASSERT_TRUE(a.ix == b.ix && a.iy == b.iy && a.iz == b.iz && a.label == b.label) << i;
  }
}

TEST(PipelineKitti, DamagedFileIsReportedAndSkippedWithoutLosingTheRest) {
  const fs::path data = fs::path(SEMFUSE_TEST_DATA_DIR) / "kitti_object_samples";
  if (!fs::exists(data)) GTEST_SKIP() << "test data " << data.string() << " is absent";
  const fs::path dir = fs::temp_directory_path() / "semfuse_test_kitti_damaged";
  fs::remove_all(dir);
  for (const char* sub : {"velodyne", "image_2", "calib"}) {
    fs::create_directories(dir / sub);
    for (const auto& e : fs::directory_iterator(data / sub)) {
      fs::copy_file(e.path(), dir / sub / e.path().filename());
      fs::permissions(dir / sub / e.path().filename(), fs::perms::owner_write,
                      fs::perm_options::add);
    }
  }
  fs::resize_file(dir / "velodyne" / "000001.bin", 1000);  // not a multiple of 16 bytes
  const Taxonomy tax = io::default_taxonomy();
  auto src = open_source(dir, "", tax);
  io::PipelineConfig cfg;
  cfg.perception = io::PerceptionKind::kModels;  // no manifests: geometry only, fast
  cfg.modules = io::parse_modules("cloud");
  Pipeline p(cfg, tax, make_perception_models(cfg, tax, 0));
  p.set_progress(false);
  const fs::path out = dir / "out";
  const RunSummary s = p.run(*src, out);
  EXPECT_EQ(s.scans, 2u);
  EXPECT_EQ(s.skipped_inputs, 1u);
  EXPECT_TRUE(fs::exists(out / "clouds" / "000000.ply"));
  EXPECT_TRUE(fs::exists(out / "clouds" / "000002.ply"));
  EXPECT_FALSE(fs::exists(out / "clouds" / "000001.ply"));
  bool named = false;
  for (const auto& w : s.warnings) named = named || w.find("damaged") != std::string::npos;
  EXPECT_TRUE(named);
  fs::remove_all(dir);
}

}  // namespace
}  // namespace semfuse::pipeline
