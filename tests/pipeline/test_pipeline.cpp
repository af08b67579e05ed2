// The runtime on a KITTI object folder with a damaged file (the simulator-driven end-to-end
// tests are in tests/sim/test_pipeline_on_sim.cpp).

#include <gtest/gtest.h>

#include <filesystem>

#include "semfuse/io/sources.hpp"
#include "semfuse/io/taxonomy_yaml.hpp"
#include "semfuse/pipeline/models.hpp"
#include "semfuse/pipeline/pipeline.hpp"

namespace semfuse::pipeline {
namespace {
namespace fs = std::filesystem;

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
  auto src = io::open_source(dir, "", tax);
  config::PipelineConfig cfg;
  cfg.perception = config::PerceptionKind::kModels;  // no manifests: geometry only, fast
  cfg.modules = config::parse_modules("cloud");
  Pipeline p(cfg, tax, make_network_models(cfg, tax));
  RunOptions ro;
  ro.progress = false;
  const fs::path out = dir / "out";
  const RunSummary s = p.run(*src, out, ro);
  EXPECT_EQ(s.report.counts.scans, 2u);
  EXPECT_EQ(s.report.counts.skipped_inputs, 1u);
  EXPECT_TRUE(fs::exists(out / "clouds" / "000000.ply"));
  EXPECT_TRUE(fs::exists(out / "clouds" / "000002.ply"));
  EXPECT_FALSE(fs::exists(out / "clouds" / "000001.ply"));
  bool named = false;
  for (const auto& w : s.report.warnings) named = named || w.find("damaged") != std::string::npos;
  EXPECT_TRUE(named);
  fs::remove_all(dir);
}

}  // namespace
}  // namespace semfuse::pipeline
