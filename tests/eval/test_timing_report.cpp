#include <gtest/gtest.h>
#include <yaml-cpp/yaml.h>

#include <cmath>

#include "semfuse/eval/report.hpp"
#include "semfuse/eval/timing.hpp"
#include "semfuse/io/json_writer.hpp"
#include "semfuse/io/taxonomy_yaml.hpp"

namespace semfuse::eval {
namespace {

TEST(Timing, QuantilesInterpolateLinearly) {
  EXPECT_DOUBLE_EQ(quantile({3, 1, 2, 4, 5}, 0.5), 3.0);
  EXPECT_DOUBLE_EQ(quantile({1, 2, 3, 4}, 0.5), 2.5);
  EXPECT_NEAR(quantile({0, 10}, 0.95), 9.5, 1e-12);
  EXPECT_DOUBLE_EQ(quantile({}, 0.5), 0.0);
}

TEST(Timing, SummaryGivesRateAndCpuLoad) {
  std::vector<double> lat(20, 10.0);
  lat.back() = 100.0;
  const StageTiming t = summarize_stage("x", lat, lat.size(), 3, 0, 0.5, 2.0);
  EXPECT_EQ(t.processed, 20u);
  EXPECT_EQ(t.drops, 3u);
  EXPECT_DOUBLE_EQ(t.latency_ms_median, 10.0);
  EXPECT_GT(t.latency_ms_p95, 10.0);
  EXPECT_DOUBLE_EQ(t.rate_hz, 10.0);
  EXPECT_DOUBLE_EQ(t.cpu_percent, 25.0);
  EXPECT_DOUBLE_EQ(t.cpu_ms_per_item, 25.0);
}

TEST(Timing, EndToEndRateCountsIntervalsBetweenFirstAndLastCloud) {
  std::vector<double> lat(101, 40.0);
  lat[0] = lat[1] = 400.0;  // two slow clouds move p99, not the median
  const EndToEndTiming t = summarize_end_to_end(lat, lat.size(), 2.0, 12.0);
  EXPECT_EQ(t.clouds, 101u);
  EXPECT_DOUBLE_EQ(t.rate_hz, 10.0);  // 100 intervals in 10 s
  EXPECT_DOUBLE_EQ(t.latency_ms_median, 40.0);
  EXPECT_GT(t.latency_ms_p99, 40.0);
  EXPECT_DOUBLE_EQ(summarize_end_to_end({5.0}, 1, 1.0, 1.0).rate_hz, 0.0);
  EXPECT_EQ(summarize_end_to_end({}, 0, 0.0, 0.0).clouds, 0u);
}

TEST(Report, JsonRoundTripsThroughAParser) {
  io::Json j;
  j["a"]["b"] = 1.5;
  j["a"]["s"] = "quote \" and \\ and \n";
  j["n"] = std::nan("");
  j["list"].push_back(1);
  j["list"].push_back("two");
  const YAML::Node parsed = YAML::Load(j.dump());
  EXPECT_DOUBLE_EQ(parsed["a"]["b"].as<double>(), 1.5);
  EXPECT_EQ(parsed["a"]["s"].as<std::string>(), "quote \" and \\ and \n");
  EXPECT_TRUE(parsed["n"].IsNull());
  EXPECT_EQ(parsed["list"][1].as<std::string>(), "two");
  // One-line form parses to the same.
  EXPECT_DOUBLE_EQ(YAML::Load(j.dump(-1))["a"]["b"].as<double>(), 1.5);
}

TEST(Report, IouJsonLeavesOutUnevaluatedClasses) {
  const Taxonomy tax = io::default_taxonomy();
  IouResult r;
  r.iou_percent.assign(tax.size(), std::nan(""));
  r.iou_percent[tax.index_of("car")] = 80.0;
  r.miou_percent = 80.0;
  const io::Json j = iou_to_json(r, tax);
  const YAML::Node p = YAML::Load(j.dump());
  EXPECT_DOUBLE_EQ(p["miou"].as<double>(), 80.0);
  EXPECT_EQ(p["iou"].size(), 1u);
  EXPECT_DOUBLE_EQ(p["iou"]["car"].as<double>(), 80.0);
  const std::string md = iou_table_markdown({{"fused", r}}, tax);
  EXPECT_NE(md.find("| car |"), std::string::npos);
  EXPECT_NE(md.find("80.0"), std::string::npos);
}

TEST(Report, TopDownRenderColoursByLabel) {
  const Taxonomy tax = io::default_taxonomy();
  SemanticCloud c;
  c.points.push_back(0, 0, 0);
  c.points.push_back(10, 0, 5);
  c.labels = {tax.index_of("road"), tax.index_of("car")};
  const cv::Mat img = render_top_down(c, tax, {1.0, 100});
  ASSERT_EQ(img.cols, 11);
  ASSERT_EQ(img.rows, 1);
  const cv::Vec3b car = img.at<cv::Vec3b>(0, 10);
  EXPECT_EQ(car[0], tax[tax.index_of("car")].color.b);  // highest point: full brightness
  EXPECT_EQ(img.at<cv::Vec3b>(0, 5), cv::Vec3b(255, 255, 255));
}

}  // namespace
}  // namespace semfuse::eval
