// The run monitor (soak tests): one row per interval with that interval's latency quantiles,
// drops and rate, and a CSV that is complete after every row.

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <sstream>

#include "semfuse/pipeline/monitor.hpp"

namespace semfuse::pipeline {
namespace {

StageTable table(double wall_s, std::uint64_t drops) {
  StageTable t;
  t.wall_s = wall_s;
  eval::StageTiming a, b;
  a.drops = drops;
  b.drops = 1;
  t.stages = {a, b};
  return t;
}

void deliver(RunMonitor& m, double latency_ms, Stamp stamp) {
  data::LidarScan scan;
  scan.cloud.stamp = stamp;
  FusedScan fs;
  fs.scan = &scan;
  fs.latency_ms = latency_ms;
  m.on_scan(fs);
}

std::string read(const std::filesystem::path& p) {
  std::ifstream in(p);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

TEST(RunMonitor, OneRowPerIntervalWithThatIntervalsFigures) {
  const auto csv = std::filesystem::temp_directory_path() / "semfuse_test_monitor.csv";
  std::filesystem::remove(csv);
  RunMonitor m({csv, 1.0, false});
  for (int i = 1; i <= 100; ++i) deliver(m, i, i * 100'000'000LL);  // 1..100 ms
  m.on_stats(table(0.5, 0));                                        // not an interval yet
  EXPECT_TRUE(m.rows().empty());
  m.on_stats(table(1.0, 4));
  ASSERT_EQ(m.rows().size(), 1u);
  const MonitorRow& r = m.rows()[0];
  EXPECT_EQ(r.scans, 100u);
  EXPECT_DOUBLE_EQ(r.scan_rate_hz, 100.0);
  EXPECT_NEAR(r.latency_p50_ms, 50.5, 1e-9);
  EXPECT_NEAR(r.latency_p99_ms, 99.01, 1e-9);
  EXPECT_DOUBLE_EQ(r.latency_max_ms, 100.0);
  EXPECT_EQ(r.drops, 5u);
  EXPECT_NEAR(r.data_s, 9.9, 1e-9);
  EXPECT_GT(r.rss_mib, 0.0);  // this process's VmRSS
  // The second interval only sees its own scans and drops.
  deliver(m, 7, 20'000'000'000LL);
  m.on_stats(table(2.5, 10));
  ASSERT_EQ(m.rows().size(), 2u);
  EXPECT_EQ(m.rows()[1].scans, 1u);
  EXPECT_DOUBLE_EQ(m.rows()[1].latency_p99_ms, 7.0);
  EXPECT_EQ(m.rows()[1].drops, 6u);
  EXPECT_EQ(m.rows()[1].drops_total, 11u);
  EXPECT_NEAR(m.rows()[1].scan_rate_hz, 1.0 / 1.5, 1e-9);
  // The CSV on disk holds every row so far, header first.
  const std::string text = read(csv);
  EXPECT_EQ(text, m.csv());
  EXPECT_EQ(std::count(text.begin(), text.end(), '\n'), 3);
  EXPECT_EQ(text.rfind("wall_s,data_s,scans,", 0), 0u);
  // The end adds the last, shorter interval when it delivered anything.
  deliver(m, 3, 21'000'000'000LL);
  RunEnd end;
  end.stats = table(2.7, 10);
  m.on_finish(end);
  EXPECT_EQ(m.rows().size(), 3u);
  std::filesystem::remove(csv);
}

TEST(RunMonitor, ResidentSetIsThisProcesssMemory) {
  const auto before = resident_set_bytes();
  ASSERT_TRUE(before.has_value());
  std::vector<char> block(64 << 20, 1);  // touched: resident
  const auto after = resident_set_bytes();
  EXPECT_GE(*after, *before + (60u << 20)) << static_cast<int>(block[12345]);
}

}  // namespace
}  // namespace semfuse::pipeline
