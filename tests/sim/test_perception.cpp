// Simulated perception: valid probabilities, the paper's observations (persons missed by the
// LiDAR net, upper-FoV buildings → vegetation without adapted normalisation, partial people in
// images, size-dependent detector scores, thermal independent of light), determinism.

#include <gtest/gtest.h>

#include "semfuse/core/error.hpp"
#include "semfuse/io/taxonomy_yaml.hpp"
#include "semfuse/sim/perception.hpp"
#include "semfuse/sim/random.hpp"

namespace semfuse::sim {
namespace {

const Taxonomy& tax() {
  static const Taxonomy t = io::default_taxonomy();  // test fixture data
  return t;
}

/// A synthetic scan: `n` points per class on a grid of rings/columns, half above +20°.
struct FakeScan {
  PointCloud cloud;
  std::vector<Label> labels;
};
FakeScan fake_scan(Label label, std::size_t n, bool upper) {
  FakeScan s;
  s.cloud.stamp = 123'000'000;
  for (std::size_t i = 0; i < n; ++i) {
    const float az = 0.006f * static_cast<float>(i);
    const float el = upper ? 0.35f : -0.35f;
    s.cloud.push_back(10 * std::cos(el) * std::cos(az), 10 * std::cos(el) * std::sin(az),
                      10 * std::sin(el), 0.3f, 0, static_cast<std::uint16_t>(upper ? 10 : 100),
                      static_cast<std::uint16_t>(i % 1024));
    s.labels.push_back(label);
  }
  return s;
}

double share(const ClassProbabilities& p, Label l) {
  const std::vector<Label> a = p.argmax();
  return static_cast<double>(std::count(a.begin(), a.end(), l)) / static_cast<double>(a.size());
}

TEST(SimulatedLidarSegmenter, ValidRowsAndPersonsMostlyMissed) {
  const SimulatedLidarSegmenter seg({}, tax());
  const Label person = tax().index_of("person"), road = tax().index_of("road");
  const FakeScan p = fake_scan(person, 4000, false), r = fake_scan(road, 4000, false);
  const ClassProbabilities pp = seg.segment(p.cloud, p.labels);
  const ClassProbabilities pr = seg.segment(r.cloud, r.labels);
  EXPECT_TRUE(check_probabilities(pp.data(), pp.rows(), pp.classes()).ok());
  EXPECT_LT(share(pp, person), 0.2);
  EXPECT_GT(share(pp, tax().index_of("vegetation")) + share(pp, tax().index_of("building")), 0.6);
  EXPECT_GT(share(pr, road), 0.8);
  // Deterministic per stamp, different for another stamp.
  EXPECT_EQ(seg.segment(r.cloud, r.labels).storage(), pr.storage());
  FakeScan r2 = r;
  r2.cloud.stamp += 100'000'000;
  EXPECT_NE(seg.segment(r2.cloud, r2.labels).storage(), pr.storage());
}

TEST(SimulatedLidarSegmenter, UpperFieldOfViewNeedsAdaptedNormalisation) {
  const Label building = tax().index_of("building"), veg = tax().index_of("vegetation");
  SimulatedLidarSegmenterConfig cfg;
  cfg.adapted_normalisation = false;
  const SimulatedLidarSegmenter unadapted(cfg, tax());
  cfg.adapted_normalisation = true;
  const SimulatedLidarSegmenter adapted(cfg, tax());
  const FakeScan up = fake_scan(building, 4000, true), down = fake_scan(building, 4000, false);
  EXPECT_GT(share(unadapted.segment(up.cloud, up.labels), veg), 0.5);
  EXPECT_GT(share(adapted.segment(up.cloud, up.labels), building), 0.75);
  EXPECT_GT(share(unadapted.segment(down.cloud, down.labels), building), 0.8);
}

TEST(SimulatedImageSegmenter, LargeStructuresGoodPeoplePartialLowerResolution) {
  const Label building = tax().index_of("building"), person = tax().index_of("person");
  cv::Mat gt(480, 848, CV_8UC1, cv::Scalar(building));
  gt(cv::Rect(300, 100, 200, 300)).setTo(person);
  SimulatedImageSegmenterConfig cfg;
  const SimulatedImageSegmenter full(cfg, tax());
  const ProbabilityImage p = full.segment(gt, 42);
  ASSERT_EQ(p.width(), 848);
  EXPECT_TRUE(check_probabilities(p.data(), p.pixels(), p.classes()).ok());
  const std::vector<Label> a = p.argmax();
  std::size_t b_ok = 0, b_n = 0, p_ok = 0, p_n = 0;
  for (int v = 0; v < 480; ++v) {
    for (int u = 0; u < 848; ++u) {
      const Label t = gt.at<std::uint8_t>(v, u), got = a[static_cast<std::size_t>(v) * 848 + u];
      (t == person ? p_n : b_n)++;
      (t == person ? p_ok : b_ok) += got == t;
    }
  }
  EXPECT_GT(static_cast<double>(b_ok) / b_n, 0.88);
  const double person_recall = static_cast<double>(p_ok) / p_n;
  EXPECT_GT(person_recall, 0.2);  // partially …
  EXPECT_LT(person_recall, 0.7);  // … not fully
  cfg.output_width = 424;
  cfg.output_height = 240;
  const ProbabilityImage small = SimulatedImageSegmenter(cfg, tax()).segment(gt, 42);
  EXPECT_EQ(small.width(), 424);
  EXPECT_EQ(small.height(), 240);
}

TEST(SimulatedDetector, ScoresAndRecallFallWithSizeThermalIgnoresDarkness) {
  const Label person = tax().index_of("person");
  auto boxes = [&](float size) {
    std::vector<data::GtBox> g;
    for (std::uint32_t k = 0; k < 40; ++k) {
      data::GtBox b;
      b.box = {10.f + (k % 8) * 100.f, 10.f + (k / 8) * 90.f, 10.f + (k % 8) * 100.f + size * 0.5f,
               10.f + (k / 8) * 90.f + size};
      b.label = person;
      b.instance_id = k + 1;
      b.visible_pixels = static_cast<std::uint32_t>(b.box.area() * 0.6f);
      g.push_back(b);
    }
    return g;
  };
  struct Stats {
    double recall = 0, score = 0;
  };
  auto run = [&](const SimulatedDetector& det, float size) {
    Stats s;
    int n = 0, found = 0;
    for (Stamp t = 0; t < 50; ++t) {
      const DetectionList d = det.detect(boxes(size), 848, 480, t * 33'000'000, "rgb0");
      for (const Detection& x : d.detections) {
        if (x.label != person || x.score < 0.6f * 0.0f) continue;
        // Count matched detections only (false positives are random boxes).
        for (const data::GtBox& g : boxes(size)) {
          if (iou(g.box, x.box) > 0.5f) {
            ++found;
            s.score += x.score;
            break;
          }
        }
      }
      n += 40;
    }
    s.recall = static_cast<double>(found) / n;
    s.score /= std::max(found, 1);
    return s;
  };
  SimulatedDetectorConfig rgb;
  const SimulatedDetector day(rgb, tax());
  const Stats big = run(day, 120.f), small = run(day, 14.f);
  EXPECT_GT(big.recall, 0.75);
  EXPECT_LT(small.recall, big.recall - 0.2);
  EXPECT_GT(big.score, small.score + 0.1);
  rgb.lighting = 0.1f;
  const Stats night_rgb = run(SimulatedDetector(rgb, tax()), 120.f);
  SimulatedDetectorConfig th = default_thermal_detector_config();
  th.lighting = 0.1f;
  const Stats night_thermal = run(SimulatedDetector(th, tax()), 120.f);
  EXPECT_LT(night_rgb.recall, 0.3);
  EXPECT_GT(night_thermal.recall, 0.8);
}

TEST(SimulatedDetector, UnknownClassIsAnInputError) {
  SimulatedDetectorConfig c;
  c.classes = {{"unicorn", 0.5f, 0.5f}};
  EXPECT_THROW(SimulatedDetector(c, tax()), InputError);
}

}  // namespace
}  // namespace semfuse::sim
