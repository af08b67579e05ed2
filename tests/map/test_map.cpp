#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <limits>
#include <numeric>
#include <random>
#include <set>
#include <string>

#include "io/input_error_of.hpp"
#include "map/naive_map.hpp"
#include "semfuse/core/error.hpp"
#include "semfuse/io/ply.hpp"
#include "semfuse/io/taxonomy_yaml.hpp"
#include "semfuse/map/detail/map_file_format.hpp"
#include "semfuse/map/observation_weights.hpp"
#include "semfuse/map/semantic_map.hpp"

namespace semfuse::map {
namespace {

using semfuse::io::testing::input_error_of;

void save_file(const semfuse::map::SemanticMap& map, const std::filesystem::path& path,
               std::uint64_t fingerprint) {
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  map.save(out, fingerprint);
}

void load_file(semfuse::map::SemanticMap& map, const std::filesystem::path& path,
               std::uint64_t fingerprint) {
  std::ifstream in(path, std::ios::binary);
  map.load(in, fingerprint, path.string());
}

namespace fs = std::filesystem;
constexpr std::size_t kC = 15;

/// A peaked random probability row (like a CNN softmax): one class gets most of the mass.
void peaked_row(std::mt19937& rng, float* row, std::size_t classes, int dominant = -1,
                float peak = 0.f) {
  std::uniform_real_distribution<float> u(0.f, 1.f);
  const int d =
      dominant >= 0 ? dominant : std::uniform_int_distribution<int>(0, int(classes) - 1)(rng);
  const float pk = peak > 0.f ? peak : 0.5f + 0.45f * u(rng);
  float rest = 0.f;
  for (std::size_t c = 0; c < classes; ++c) rest += row[c] = (int(c) == d) ? 0.f : u(rng) + 1e-3f;
  for (std::size_t c = 0; c < classes; ++c) {
    row[c] = (int(c) == d) ? pk : row[c] / rest * (1.f - pk);
  }
}

struct Scan {
  PointCloud points;
  ClassProbabilities probs;
};

/// Random points in a cube [lo, hi)³ (crossing zero, so negative voxel indices are exercised).
Scan random_scan(std::mt19937& rng, std::size_t n, float lo, float hi) {
  Scan s;
  std::uniform_real_distribution<float> u(lo, hi);
  s.probs.resize(n, kC);
  for (std::size_t i = 0; i < n; ++i) {
    s.points.push_back(u(rng), u(rng), u(rng));
    peaked_row(rng, s.probs.row(i), kC);
  }
  return s;
}

Scan single_point(float x, float y, float z, const std::vector<float>& p) {
  Scan s;
  s.points.push_back(x, y, z);
  s.probs.resize(1, p.size());
  std::copy(p.begin(), p.end(), s.probs.row(0));
  return s;
}

std::vector<float> confident(std::size_t cls, float other) {
  std::vector<float> p(kC, other);
  p[cls] = 1.f - other * (kC - 1);
  return p;
}

fs::path temp_file(const std::string& name) {
  return fs::temp_directory_path() / ("semfuse_map_" + std::to_string(::getpid()) + "_" + name);
}

std::string read_bytes(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

void write_bytes(const fs::path& p, const std::string& s) {
  std::ofstream out(p, std::ios::binary | std::ios::trunc);
  out.write(s.data(), static_cast<std::streamsize>(s.size()));
}

/// Compares every voxel of the fast map with the naive reference.
struct Comparison {
  std::size_t voxels = 0;
  double max_abs = 0.0;
  double mean_abs = 0.0;
};

Comparison compare(const SemanticMap& fast, const naive::NaiveMap& ref, Horizon h) {
  Comparison c;
  std::size_t ref_nonempty = 0;
  double sum = 0.0;
  std::size_t values = 0;
  for (const auto& [k, v] : ref.voxels()) {
    const std::vector<float> pr = ref.probabilities(k, h);
    const VoxelIndex idx = naive::NaiveMap::index(k);
    const Eigen::Vector3f centre = fast.voxel_center(idx);
    const auto got = fast.voxel_at(centre, h);
    EXPECT_EQ(got.has_value(), !pr.empty()) << "voxel " << idx.transpose();
    if (!got || pr.empty()) continue;
    ++ref_nonempty;
    EXPECT_EQ(got->count, v.count);
    for (int a = 0; a < 3; ++a) EXPECT_NEAR(got->mean_W[a], v.mean[a], 1e-4);
    if (h == Horizon::window) {
      EXPECT_EQ(got->window_size, v.window.size());
    }
    for (std::size_t i = 0; i < kC; ++i) {
      const double d = std::abs(double(got->probabilities[i]) - pr[i]);
      c.max_abs = std::max(c.max_abs, d);
      sum += d;
      ++values;
    }
  }
  std::size_t fast_nonempty = 0;
  fast.for_each(h, [&](const VoxelView&) { ++fast_nonempty; });
  EXPECT_EQ(fast_nonempty, ref_nonempty);
  c.voxels = ref_nonempty;
  c.mean_abs = values ? sum / double(values) : 0.0;
  return c;
}

// ---- eq. 6: product form vs log form ---------------------------------------------------------

TEST(SemanticMap, LogFormKeepsAlternatingConfidentObservationsWhereProductFormUnderflows) {
  // Alternating fully confident scans (a float softmax with a logit gap > 104 gives exact 0 for
  // the other classes): "building", "car", "building", ... Exact Bayes with the map's
  // observation floor gives a tie (0.5 / 0.5); the product form in float collapses to all zero
  // after the second scan and never recovers (the paper's failure case).
  const auto a = confident(0, 0.f);
  const auto b = confident(8, 0.f);
  std::vector<float> product(kC, 1.f / kC);
  SemanticMap map(MapConfig{}, kC);
  for (int k = 0; k < 20; ++k) {
    const auto& obs = k % 2 == 0 ? a : b;
    naive::product_update(product, obs);
    const Scan s = single_point(0.1f, 0.1f, 0.1f, obs);
    (void)map.integrate(s.points, s.probs, k, k);
  }
  EXPECT_EQ(std::accumulate(product.begin(), product.end(), 0.f), 0.f)
      << "the product form was expected to underflow";
  const auto v = map.voxel_at({0.1f, 0.1f, 0.1f});
  ASSERT_TRUE(v);
  EXPECT_NEAR(v->probabilities[0], 0.5f, 0.03f);
  EXPECT_NEAR(v->probabilities[8], 0.5f, 0.03f);
  EXPECT_NEAR(std::accumulate(v->probabilities.begin(), v->probabilities.end(), 0.f), 1.f, 1e-5f);
}

// ---- fast path == naive reference ------------------------------------------------------------

TEST(SemanticMap, MatchesNaiveReferenceInfiniteHorizon) {
  std::mt19937 rng(7);
  MapConfig cfg;
  SemanticMap fast(cfg, kC);
  naive::NaiveMap ref(cfg, kC);
  for (int k = 0; k < 30; ++k) {
    const Scan s = random_scan(rng, 3000, -1.7f, 1.9f);
    const IntegrateResult r = fast.integrate(s.points, s.probs, 100 + k, k * 100'000'000LL);
    EXPECT_EQ(r.points_integrated, 3000u);
    ref.integrate(s.points, s.probs, k * 100'000'000LL);
  }
  EXPECT_EQ(fast.size(), ref.voxels().size());
  const Comparison c = compare(fast, ref, Horizon::infinite);
  EXPECT_GT(c.voxels, 1000u);
  // 16-bit fixed point (1/128 nat) against double: bounded rounding drift.
  EXPECT_LT(c.max_abs, 0.02);
  EXPECT_LT(c.mean_abs, 1e-3);
}

void window_case(MapConfig cfg, bool moving, int scans) {
  std::mt19937 rng(11);
  SemanticMap fast(cfg, kC);
  naive::NaiveMap ref(cfg, kC, /*quantize_entries=*/true);
  std::size_t expired = 0;
  for (int k = 0; k < scans; ++k) {
    // Moving: the observed region slides so that voxels leave the horizon.
    const float off = moving ? 0.3f * float(k) : 0.f;
    // Irregular stamps so that second-based windows cut between scans.
    const Stamp t = k * 100'000'000LL + (k % 3) * 30'000'000LL;
    const Scan s = random_scan(rng, 800, -1.f + off, 1.f + off);
    expired += fast.integrate(s.points, s.probs, k, t).voxels_expired;
    ref.integrate(s.points, s.probs, t);
  }
  if (moving && cfg.outside_horizon == OutsideHorizon::free) {
    EXPECT_GT(expired, 0u);
  }
  if (cfg.mode == HorizonMode::window && cfg.outside_horizon == OutsideHorizon::free) {
    EXPECT_EQ(fast.size(), ref.voxels().size());
  }
  const Comparison w = compare(fast, ref, Horizon::window);
  EXPECT_GT(w.voxels, 100u);
  // Same quantised entries: only float vs double differ, plus the rare entry whose −log p · 16
  // sits at a .5 boundary and rounds the other way (one 1/16-nat step: ≤ 0.016 in p).
  EXPECT_LT(w.max_abs, 0.016);
  EXPECT_LT(w.mean_abs, 2e-5);
  if (cfg.mode == HorizonMode::both) {
    const Comparison inf = compare(fast, ref, Horizon::infinite);  // folding adds entries exactly
    EXPECT_LT(inf.max_abs, 0.016);
    EXPECT_LT(inf.mean_abs, 2e-5);
  }
}

TEST(SemanticMap, MatchesNaiveReferenceWindowOnly) {
  window_case({.mode = HorizonMode::window, .window_scans = 4}, true, 25);
}
TEST(SemanticMap, MatchesNaiveReferenceWindowFoldedIntoInfinite) {
  window_case({.mode = HorizonMode::both, .window_scans = 3}, true, 25);
}
TEST(SemanticMap, MatchesNaiveReferenceWindowReportEmpty) {
  window_case({.mode = HorizonMode::both,
               .window_scans = 3,
               .outside_horizon = OutsideHorizon::report_empty},
              true, 20);
}
TEST(SemanticMap, MatchesNaiveReferenceWindowSeconds) {
  window_case({.mode = HorizonMode::window, .window_scans = 10, .window_seconds = 0.35}, true, 25);
  window_case({.mode = HorizonMode::both, .window_scans = 10, .window_seconds = 0.35}, false, 15);
}

// ---- behaviour ---------------------------------------------------------------------------------

TEST(SemanticMap, OrderOfPointsWithinAScanDoesNotMatter) {
  std::mt19937 rng(3);
  const Scan s = random_scan(rng, 5000, -1.f, 1.f);
  std::vector<std::size_t> perm(s.points.size());
  std::iota(perm.begin(), perm.end(), 0);
  std::shuffle(perm.begin(), perm.end(), rng);
  Scan t;
  t.probs.resize(perm.size(), kC);
  for (std::size_t i = 0; i < perm.size(); ++i) {
    t.points.push_back(s.points.x[perm[i]], s.points.y[perm[i]], s.points.z[perm[i]]);
    std::copy_n(s.probs.row(perm[i]), kC, t.probs.row(i));
  }
  SemanticMap a(MapConfig{}, kC), b(MapConfig{}, kC);
  for (int k = 0; k < 3; ++k) {
    (void)a.integrate(s.points, s.probs, k, k);
    (void)b.integrate(t.points, t.probs, k, k);
  }
  ASSERT_EQ(a.size(), b.size());
  a.for_each(Horizon::infinite, [&](const VoxelView& v) {
    const auto w = b.voxel_at(a.voxel_center(v.index));
    ASSERT_TRUE(w);
    EXPECT_EQ(w->count, v.count);
    EXPECT_EQ(w->label, v.label);
    for (int i = 0; i < 3; ++i) EXPECT_NEAR(w->mean_W[i], v.mean_W[i], 1e-5f);
    // Float sums in another order may round one 1/128-nat step differently.
    for (std::size_t c = 0; c < kC; ++c) EXPECT_NEAR(w->probabilities[c], v.probabilities[c], 3e-3);
  });
}

TEST(SemanticMap, MergesPointsOfOneScanAndKeepsTheMeanPosition) {
  SemanticMap map(MapConfig{}, kC);
  Scan s;
  s.probs.resize(3, kC);
  const float xs[3] = {-0.24f, -0.2f, -0.01f};  // all in voxel x = -1 (floor)
  for (int i = 0; i < 3; ++i) {
    s.points.push_back(xs[i], 1.01f, 2.2f);
    const auto p = confident(i == 2 ? 4 : 3, 0.01f);
    std::copy(p.begin(), p.end(), s.probs.row(i));
  }
  const IntegrateResult r = map.integrate(s.points, s.probs, 1, 0);
  EXPECT_EQ(r.voxels_touched, 1u);
  EXPECT_EQ(r.voxels_created, 1u);
  const auto v = map.voxel_at({-0.1f, 1.1f, 2.1f});
  ASSERT_TRUE(v);
  EXPECT_EQ(v->index, VoxelIndex(-1, 4, 8));
  EXPECT_EQ(v->count, 3u);
  EXPECT_NEAR(v->mean_W.x(), (-0.24f - 0.2f - 0.01f) / 3.f, 1e-5f);
  EXPECT_NEAR(v->mean_W.y(), 1.01f, 1e-5f);
  EXPECT_NEAR(v->mean_W.z(), 2.2f, 1e-5f);
  // One observation = mean of the rows: class 3 has (0.86 + 0.86 + 0.01) / 3.
  EXPECT_EQ(v->label, 3);
  EXPECT_NEAR(v->probabilities[3], (0.86f * 2 + 0.01f) / 3.f, 5e-3f);
  // A second scan moves the running mean by its share of points.
  const Scan t = single_point(-0.05f, 1.05f, 2.05f, confident(3, 0.01f));
  (void)map.integrate(t.points, t.probs, 2, 1);
  const auto w = map.voxel_at({-0.1f, 1.1f, 2.1f});
  EXPECT_EQ(w->count, 4u);
  EXPECT_NEAR(w->mean_W.x(), (-0.24f - 0.2f - 0.01f - 0.05f) / 4.f, 1e-5f);
  EXPECT_EQ(map.count_at({-0.1f, 1.1f, 2.1f}), 4u);
  EXPECT_EQ(map.count_at({5.f, 5.f, 5.f}), 0u);
  EXPECT_EQ(map.count_at({std::nanf(""), 0.f, 0.f}), 0u);
  EXPECT_FALSE(map.voxel_at({1e9f, 0.f, 0.f}));
  EXPECT_THROW((void)map.voxel_index({1e9f, 0.f, 0.f}), RangeError);
  EXPECT_EQ(map.label_at({-0.1f, 1.1f, 2.1f}, Horizon::infinite), Label{3});
  EXPECT_FALSE(map.label_at({5.f, 5.f, 5.f}, Horizon::infinite));
  EXPECT_GT(*map.entropy_at({-0.1f, 1.1f, 2.1f}, Horizon::infinite), 0.f);
}

TEST(SemanticMap, WindowEvictsOldestScanAndFoldsItIntoInfinite) {
  MapConfig cfg{.mode = HorizonMode::both, .window_scans = 3};
  SemanticMap map(cfg, kC);
  const int classes[5] = {1, 2, 2, 5, 5};
  std::size_t evicted = 0;
  for (int k = 0; k < 5; ++k) {
    const Scan s = single_point(0.3f, 0.3f, 0.3f, confident(classes[k], 0.02f));
    evicted += map.integrate(s.points, s.probs, k, k).window_scans_evicted;
  }
  EXPECT_EQ(evicted, 2u);  // scans 0 and 1 left the window
  const auto w = map.voxel_at({0.3f, 0.3f, 0.3f}, Horizon::window);
  ASSERT_TRUE(w);
  EXPECT_EQ(w->window_size, 3u);
  EXPECT_EQ(w->label, 5);  // window {2, 5, 5}
  EXPECT_GT(w->probabilities[2], 0.01f);
  EXPECT_LT(w->probabilities[1], 1e-3f);  // scan 0 (class 1) is gone from the window
  const auto inf = map.voxel_at({0.3f, 0.3f, 0.3f}, Horizon::infinite);
  EXPECT_NEAR(inf->probabilities[2], inf->probabilities[5], 0.05f);  // 2 × class 2, 2 × class 5
  EXPECT_GT(inf->probabilities[1], 1e-4f);  // the folded scan 0 still counts
  // Window-only maps drop evicted scans and have no infinite horizon.
  SemanticMap only({.mode = HorizonMode::window, .window_scans = 3}, kC);
  EXPECT_FALSE(only.has_horizon(Horizon::infinite));
  EXPECT_THROW((void)only.voxel_at({0, 0, 0}, Horizon::infinite), Error);
  SemanticMap inf_only(MapConfig{}, kC);
  EXPECT_THROW((void)inf_only.extract(Horizon::window), Error);
}

TEST(SemanticMap, WindowOnlyMemoryStaysBoundedOnALongRun) {
  std::mt19937 rng(5);
  SemanticMap map({.mode = HorizonMode::window, .window_scans = 5}, kC);
  std::size_t max_size = 0;
  for (int k = 0; k < 200; ++k) {
    const float off = 1.0f * float(k);  // 1 m per scan through new space
    const Scan s = random_scan(rng, 500, off, off + 1.f);
    (void)map.integrate(s.points, s.probs, k, k);
    max_size = std::max(max_size, map.size());
  }
  EXPECT_LE(max_size, 5u * 64u + 64u);  // ≤ 5 scans × 4³ voxels (each scan fills 1 m³)
  EXPECT_FALSE(map.voxel_at({0.5f, 0.5f, 0.5f}, Horizon::window));
  EXPECT_TRUE(map.voxel_at({199.5f, 199.5f, 199.5f}, Horizon::window));
  const std::size_t voxel_bytes = map.memory().voxel_bytes;
  for (int k = 200; k < 400; ++k) {
    const float off = 1.0f * float(k);
    const Scan s = random_scan(rng, 500, off, off + 1.f);
    (void)map.integrate(s.points, s.probs, k, k);
  }
  EXPECT_EQ(map.memory().voxel_bytes, voxel_bytes);  // regions are recycled
}

TEST(SemanticMap, VoxelsAtGivesWhatVoxelAtGivesForTheVoxelsOfAScan) {
  // The map update path: keys of the voxels a scan touched, then their states in one call.
  std::mt19937 rng(5);
  SemanticMap map({.mode = HorizonMode::both, .window_scans = 3}, kC);
  Scan last;
  for (int k = 0; k < 6; ++k) {
    last = random_scan(rng, 4000, -3.f, 3.f);
    (void)map.integrate(last.points, last.probs, k, k);
  }
  std::vector<std::uint64_t> keys{pack_voxel_key(1000, 1000, 1000)};  // no such voxel
  last.points.x.push_back(std::nanf(""));                             // a point without a voxel
  last.points.y.push_back(0.f);
  last.points.z.push_back(0.f);
  map.add_voxel_keys(last.points, keys);
  ASSERT_TRUE(std::is_sorted(keys.begin(), keys.end()));
  ASSERT_EQ(std::adjacent_find(keys.begin(), keys.end()), keys.end()) << "each key once";
  std::set<std::uint64_t> expect{pack_voxel_key(1000, 1000, 1000)};
  for (std::size_t i = 0; i + 1 < last.points.size(); ++i) {
    const VoxelIndex v = map.voxel_index(last.points.point(i));
    expect.insert(pack_voxel_key(v.x(), v.y(), v.z()));
  }
  EXPECT_EQ(std::set<std::uint64_t>(keys.begin(), keys.end()), expect);
  for (const Horizon h : {Horizon::infinite, Horizon::window}) {
    std::vector<VoxelInfo> got;
    map.voxels_at(keys, h, got);
    std::vector<VoxelInfo> one_by_one;  // in key order, absent / empty ones left out
    for (const std::uint64_t k : keys) {
      if (auto v = map.voxel_at(map.voxel_center(unpack_voxel_key(k)), h)) {
        one_by_one.push_back(std::move(*v));
      }
    }
    ASSERT_GT(one_by_one.size(), 1000u);
    ASSERT_LT(one_by_one.size(), keys.size()) << "the absent voxel is left out";
    ASSERT_EQ(got.size(), one_by_one.size());
    for (std::size_t i = 0; i < got.size(); ++i) {
      const VoxelInfo& g = got[i];
      const VoxelInfo& one = one_by_one[i];
      EXPECT_EQ(g.index, one.index);
      EXPECT_EQ(g.count, one.count);
      EXPECT_EQ(g.window_size, one.window_size);
      EXPECT_EQ(g.label, one.label);
      EXPECT_EQ(g.entropy, one.entropy);
      EXPECT_EQ(g.probabilities, one.probabilities);
      EXPECT_EQ(g.mean_W, one.mean_W);
    }
  }
  SemanticMap window_only({.mode = HorizonMode::window, .window_scans = 3}, kC);
  std::vector<VoxelInfo> none;
  EXPECT_THROW(window_only.voxels_at(keys, Horizon::infinite, none), Error);
}

TEST(SemanticMap, ReportEmptyKeepsVoxelsButWindowQueriesSeeNothing) {
  SemanticMap map({.mode = HorizonMode::window,
                   .window_scans = 2,
                   .outside_horizon = OutsideHorizon::report_empty},
                  kC);
  const Scan a = single_point(0.1f, 0.1f, 0.1f, confident(3, 0.01f));
  const Scan b = single_point(9.1f, 0.1f, 0.1f, confident(4, 0.01f));
  (void)map.integrate(a.points, a.probs, 0, 0);
  for (int k = 1; k < 4; ++k) (void)map.integrate(b.points, b.probs, k, k);
  EXPECT_EQ(map.size(), 2u);
  EXPECT_FALSE(map.voxel_at({0.1f, 0.1f, 0.1f}, Horizon::window));
  EXPECT_EQ(map.count_at({0.1f, 0.1f, 0.1f}), 1u);
  EXPECT_EQ(map.extract(Horizon::window).size(), 1u);
  // Seen again: its deque (the paper's last n observing scans) is reported again.
  (void)map.integrate(a.points, a.probs, 4, 4);
  EXPECT_EQ(map.voxel_at({0.1f, 0.1f, 0.1f}, Horizon::window)->window_size, 2u);
}

TEST(SemanticMap, WindowInSecondsDropsOldScans) {
  SemanticMap map({.mode = HorizonMode::window, .window_scans = 50, .window_seconds = 1.0}, kC);
  for (int k = 0; k < 30; ++k) {
    const Scan s = single_point(0.1f, 0.1f, 0.1f, confident(k < 20 ? 2 : 7, 0.01f));
    (void)map.integrate(s.points, s.probs, k, k * 100'000'000LL);  // 10 Hz
  }
  const auto v = map.voxel_at({0.1f, 0.1f, 0.1f}, Horizon::window);
  ASSERT_TRUE(v);
  EXPECT_EQ(v->label, 7);          // the 20 class-2 scans are older than 1 s
  EXPECT_EQ(v->window_size, 11u);  // stamps 1.9 s … 2.9 s
}

TEST(SemanticMap, ClampingLetsTheMapFollowChange) {
  const auto run = [](bool clamp) {
    MapConfig cfg;
    cfg.clamp = clamp;
    cfg.clamp_min_probability = 1e-3f;
    SemanticMap map(cfg, kC);
    for (int k = 0; k < 60; ++k) {
      const Scan s = single_point(0.1f, 0.1f, 0.1f, confident(k < 50 ? 1 : 6, 0.005f));
      (void)map.integrate(s.points, s.probs, k, k);
    }
    return *map.label_at({0.1f, 0.1f, 0.1f}, Horizon::infinite);
  };
  EXPECT_EQ(run(false), 1);  // 50 scans of class 1 outweigh 10 of class 6
  EXPECT_EQ(run(true), 6);   // clamped at 1e-3, a few contrary scans flip it
}

TEST(SemanticMap, FixedPointPrecisionIsBoundedOnLongRuns) {
  // 400 peaked random observations of one voxel (random dominant class, so no class runs off to
  // the −512 nat floor): 16-bit base vs double, and 8-bit window entries vs unquantised.
  std::mt19937 rng(19);
  SemanticMap inf(MapConfig{}, kC);
  SemanticMap win({.mode = HorizonMode::window, .window_scans = 10}, kC);
  std::vector<double> L(kC, -std::log(double(kC)));
  std::deque<std::vector<double>> window;
  double max_inf = 0.0, max_win = 0.0;
  for (int k = 0; k < 400; ++k) {
    Scan s;
    s.points.push_back(0.1f, 0.1f, 0.1f);
    s.probs.resize(1, kC);
    peaked_row(rng, s.probs.row(0), kC, std::uniform_int_distribution<int>(0, 2)(rng));
    (void)inf.integrate(s.points, s.probs, k, k);
    (void)win.integrate(s.points, s.probs, k, k);
    std::vector<double> l(kC);
    for (std::size_t c = 0; c < kC; ++c)
      l[c] = std::max(std::log(double(s.probs(0, c))), -255.0 / 16);
    naive::log_update(L, l);
    window.push_back(l);
    if (window.size() > 10) window.pop_front();
    std::vector<double> W(kC, 0.0);
    for (const auto& e : window) {
      for (std::size_t c = 0; c < kC; ++c) W[c] += e[c];
    }
    const auto pi = naive::to_probabilities(L);
    const auto pw = naive::to_probabilities(W);
    const auto vi = inf.voxel_at({0.1f, 0.1f, 0.1f});
    const auto vw = win.voxel_at({0.1f, 0.1f, 0.1f}, Horizon::window);
    for (std::size_t c = 0; c < kC; ++c) {
      max_inf = std::max(max_inf, std::abs(double(vi->probabilities[c]) - pi[c]));
      max_win = std::max(max_win, std::abs(double(vw->probabilities[c]) - pw[c]));
    }
  }
  EXPECT_LT(max_inf, 0.03);
  EXPECT_LT(max_win, 0.06);
  RecordProperty("max_abs_error_infinite", std::to_string(max_inf));
  RecordProperty("max_abs_error_window", std::to_string(max_win));
}

TEST(SemanticMap, ThreadedIntegrationGivesTheSameMap) {
  std::mt19937 rng(23);
  SemanticMap one({.mode = HorizonMode::both, .window_scans = 4}, kC);
  SemanticMap two({.mode = HorizonMode::both, .window_scans = 4, .num_threads = 2}, kC);
  for (int k = 0; k < 12; ++k) {
    const Scan s = random_scan(rng, 20000, -6.f + k, 6.f + k);
    (void)one.integrate(s.points, s.probs, k, k);
    (void)two.integrate(s.points, s.probs, k, k);
  }
  const fs::path a = temp_file("t1.map"), b = temp_file("t2.map");
  save_file(one, a, 1);
  save_file(two, b, 1);
  EXPECT_EQ(read_bytes(a), read_bytes(b));
  fs::remove(a);
  fs::remove(b);
}

// ---- bad input ---------------------------------------------------------------------------------

TEST(SemanticMap, BadPointsAreSkippedAndCounted) {
  SemanticMap map(MapConfig{}, kC);
  Scan s;
  s.probs.resize(6, kC);
  const auto good = confident(2, 0.01f);
  for (int i = 0; i < 6; ++i) std::copy(good.begin(), good.end(), s.probs.row(i));
  s.points.push_back(0.1f, 0.1f, 0.1f);
  s.points.push_back(std::nanf(""), 0.1f, 0.1f);
  s.points.push_back(0.1f, INFINITY, 0.1f);
  s.points.push_back(0.2f, 0.1f, 0.1f);
  s.probs(3, 0) = std::nanf("");
  s.points.push_back(0.2f, 0.1f, 0.1f);
  s.probs(4, 2) = 0.5f;  // row sums to ~0.64
  s.points.push_back(1e9f, 0.f, 0.f);
  const IntegrateResult r = map.integrate(s.points, s.probs, 0, 0);
  EXPECT_EQ(r.points_integrated, 1u);
  EXPECT_EQ(r.skipped_non_finite_point, 2u);
  EXPECT_EQ(r.skipped_bad_probabilities, 2u);
  EXPECT_EQ(r.skipped_out_of_range, 1u);
  EXPECT_EQ(map.size(), 1u);
  const auto v = map.voxel_at({0.1f, 0.1f, 0.1f});
  ASSERT_TRUE(v);
  EXPECT_EQ(v->count, 1u);
  for (float p : v->probabilities) EXPECT_TRUE(std::isfinite(p));
}

TEST(SemanticMap, MismatchedInputThrowsAndLeavesTheMapUntouched) {
  SemanticMap map(MapConfig{}, kC);
  const Scan s = single_point(0.1f, 0.1f, 0.1f, confident(2, 0.01f));
  (void)map.integrate(s.points, s.probs, 0, 0);
  Scan wrong_rows = s;
  wrong_rows.probs.resize(2, kC);
  EXPECT_THROW((void)map.integrate(wrong_rows.points, wrong_rows.probs, 1, 1), InputError);
  Scan wrong_classes = single_point(0.1f, 0.1f, 0.1f, std::vector<float>(4, 0.25f));
  EXPECT_THROW((void)map.integrate(wrong_classes.points, wrong_classes.probs, 1, 1), InputError);
  EXPECT_EQ(map.scans_integrated(), 1u);
  EXPECT_EQ(map.count_at({0.1f, 0.1f, 0.1f}), 1u);

  SemanticMap strict({.bad_input = BadInput::error}, kC);
  Scan bad = s;
  bad.points.push_back(std::nanf(""), 0.f, 0.f);
  bad.probs.resize(2, kC);
  std::copy_n(s.probs.row(0), kC, bad.probs.row(0));
  std::copy_n(s.probs.row(0), kC, bad.probs.row(1));
  try {
    (void)strict.integrate(bad.points, bad.probs, 9, 0);
    ADD_FAILURE() << "expected InputError";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("point 1"), std::string::npos) << e.what();
  }
  EXPECT_EQ(strict.size(), 0u);
  EXPECT_EQ(strict.scans_integrated(), 0u);
}

TEST(SemanticMap, RejectsBadConfig) {
  EXPECT_THROW(SemanticMap({.voxel_size_m = 0.f}, kC), InputError);
  EXPECT_THROW(SemanticMap({.mode = HorizonMode::window, .window_scans = 0}, kC), InputError);
  EXPECT_THROW(SemanticMap({.mode = HorizonMode::both, .window_scans = 300}, kC), InputError);
  EXPECT_THROW(SemanticMap({.window_seconds = -1.0}, kC), InputError);
  EXPECT_THROW(SemanticMap({.window_seconds = 1e300}, kC), InputError);  // overflowed queries
  EXPECT_THROW(SemanticMap({.window_seconds = kMaxWindowSeconds * 2}, kC), InputError);
  EXPECT_NO_THROW(SemanticMap({.window_seconds = kMaxWindowSeconds}, kC));
  EXPECT_THROW(SemanticMap({.clamp = true, .clamp_min_probability = 0.5f}, kC), InputError);
  EXPECT_THROW(SemanticMap({.num_threads = 0}, kC), InputError);
  EXPECT_THROW(SemanticMap(MapConfig{}, 0), InputError);
  EXPECT_THROW(SemanticMap(MapConfig{}, 300), InputError);
}

// ---- files -------------------------------------------------------------------------------------

SemanticMap sample_map(HorizonMode mode) {
  std::mt19937 rng(31);
  SemanticMap map({.mode = mode, .window_scans = 3}, kC);
  for (int k = 0; k < 6; ++k) {
    const Scan s = random_scan(rng, 2000, -2.f + 0.5f * k, 2.f + 0.5f * k);
    (void)map.integrate(s.points, s.probs, 1000 + k, k * 100'000'000LL);
  }
  return map;
}

TEST(SemanticMap, SaveLoadRoundTripIsBitExact) {
  for (HorizonMode mode : {HorizonMode::infinite, HorizonMode::window, HorizonMode::both}) {
    const SemanticMap map = sample_map(mode);
    const fs::path a = temp_file("a.map"), b = temp_file("b.map");
    save_file(map, a, 42);
    SemanticMap loaded(MapConfig{}, 3);  // different config: the file's replaces it
    load_file(loaded, a, 42);
    EXPECT_EQ(loaded.config().mode, mode);
    EXPECT_EQ(loaded.num_classes(), kC);
    EXPECT_EQ(loaded.size(), map.size());
    EXPECT_EQ(loaded.scans_integrated(), map.scans_integrated());
    save_file(loaded, b, 42);
    EXPECT_EQ(read_bytes(a), read_bytes(b));
    const Horizon h = mode == HorizonMode::window ? Horizon::window : Horizon::infinite;
    const SemanticCloud ca = map.extract(h), cb = loaded.extract(h);
    EXPECT_EQ(ca.points.x, cb.points.x);
    EXPECT_EQ(ca.probabilities.storage(), cb.probabilities.storage());
    fs::remove(a);
    fs::remove(b);
  }
}

TEST(SemanticMap, LoadingABadFileFailsClearlyAndLeavesTheMapUntouched) {
  const SemanticMap source = sample_map(HorizonMode::both);
  const fs::path good = temp_file("good.map"), bad = temp_file("bad.map");
  save_file(source, good, 42);
  const std::string bytes = read_bytes(good);

  SemanticMap target = sample_map(HorizonMode::infinite);
  const std::size_t size_before = target.size();
  const SemanticCloud before = target.extract(Horizon::infinite);
  const auto expect_fail = [&](const std::string& contents, std::uint64_t fp,
                               const std::string& phrase) {
    write_bytes(bad, contents);
    try {
      load_file(target, bad, fp);
      ADD_FAILURE() << "expected InputError containing '" << phrase << "'";
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find(phrase), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find(bad.string()), std::string::npos) << e.what();
    }
    EXPECT_EQ(target.size(), size_before);
    EXPECT_EQ(target.config().mode, HorizonMode::infinite);
    EXPECT_EQ(target.extract(Horizon::infinite).probabilities.storage(),
              before.probabilities.storage());
  };
  expect_fail(bytes.substr(0, bytes.size() / 2), 42, "truncated");
  expect_fail(bytes.substr(0, 20), 42, "truncated");
  std::string flipped = bytes;
  flipped[bytes.size() / 2] ^= 0x10;
  expect_fail(flipped, 42, "corrupt");
  std::string version = bytes;
  version[8] = 2;
  expect_fail(version, 42, "version 2");
  expect_fail(bytes, 43, "another taxonomy");
  expect_fail("PLY junk", 42, "not a semfuse map");
  try {
    load_file(target, temp_file("missing.map"), 42);
    ADD_FAILURE();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("cannot open"), std::string::npos);
  }
  EXPECT_EQ(target.size(), size_before);
  fs::remove(good);
  fs::remove(bad);
}

/// Bytes with a valid size field and checksum after `edit` changed them (what a buggy writer or
/// a hostile file gives: the header checks pass and the field checks must catch it).
std::string resealed(std::string bytes, const std::function<void(std::string&)>& edit) {
  edit(bytes);
  const std::uint64_t total = bytes.size();
  std::memcpy(bytes.data() + detail::kMapSizeOffset, &total, 8);
  const std::uint64_t sum = detail::map_file_checksum(bytes.data(), bytes.size() - 8);
  std::memcpy(bytes.data() + bytes.size() - 8, &sum, 8);
  return bytes;
}

TEST(SemanticMap, LoadingValidatesFieldRangesBehindAValidChecksum) {
  SemanticMap source({.mode = HorizonMode::window, .window_scans = 3, .window_seconds = 0.25}, kC);
  std::mt19937 rng(5);
  for (int k = 0; k < 4; ++k) {
    const Scan s = random_scan(rng, 500, -2.f, 2.f);
    (void)source.integrate(s.points, s.probs, k, k * 100'000'000LL);
  }
  const fs::path good = temp_file("fields.map"), bad = temp_file("fields_bad.map");
  save_file(source, good, 42);
  const std::string bytes = read_bytes(good);
  double ws = 0;
  std::memcpy(&ws, bytes.data() + detail::kMapWindowSecondsOffset, 8);
  ASSERT_EQ(ws, 0.25);  // the offset in map_file_format.hpp is the writer's
  SemanticMap target(MapConfig{}, kC);
  load_file(target, good, 42);
  EXPECT_EQ(target.size(), source.size());
  const auto expect_fail = [&](const std::string& contents, const std::string& phrase) {
    write_bytes(bad, contents);
    try {
      load_file(target, bad, 42);
      ADD_FAILURE() << "expected InputError containing '" << phrase << "'";
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find(phrase), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find(bad.string()), std::string::npos) << e.what();
    }
    EXPECT_EQ(target.size(), source.size());
  };
  for (const double w : {1e300, -1.0, kMaxWindowSeconds * 10}) {
    expect_fail(resealed(bytes,
                         [w](std::string& b) {
                           std::memcpy(b.data() + detail::kMapWindowSecondsOffset, &w, 8);
                         }),
                "window_seconds");
  }
  // Latest stamp (right after the config) far in the past: stamp − window would overflow.
  const std::size_t latest_offset = detail::kMapWindowSecondsOffset + 8 + 4 + 4;
  expect_fail(resealed(bytes,
                       [&](std::string& b) {
                         const std::int64_t t = std::numeric_limits<std::int64_t>::min();
                         std::memcpy(b.data() + latest_offset, &t, 8);
                       }),
              "latest stamp");
  fs::remove(good);
  fs::remove(bad);
}

TEST(SemanticMap, MapWithEmptyExpiryListsRoundTrips) {
  // A scan whose points are all outside the key range observes no block: its expiry list is
  // empty, and save / load passed its null data() to memcpy (undefined; UBSan reports it).
  SemanticMap map({.mode = HorizonMode::both, .window_scans = 4}, kC);
  std::mt19937 rng(9);
  const Scan s = random_scan(rng, 200, -1.f, 1.f);
  (void)map.integrate(s.points, s.probs, 0, 0);
  PointCloud far;
  far.push_back(1e9f, 0.f, 0.f);
  ClassProbabilities p(1, kC);
  for (std::size_t k = 0; k < kC; ++k) p(0, k) = 1.f / kC;
  const IntegrateResult r = map.integrate(far, p, 1, 100'000'000);
  ASSERT_EQ(r.points_integrated, 0u);
  const fs::path a = temp_file("empty_expiry.map"), b = temp_file("empty_expiry2.map");
  save_file(map, a, 7);
  SemanticMap loaded(MapConfig{}, kC);
  load_file(loaded, a, 7);
  EXPECT_EQ(loaded.size(), map.size());
  EXPECT_EQ(loaded.scans_integrated(), 2u);
  save_file(loaded, b, 7);
  EXPECT_EQ(read_bytes(a), read_bytes(b));
  fs::remove(a);
  fs::remove(b);
}

TEST(SemanticMap, ExtractedCloudRoundTripsThroughPly) {
  const Taxonomy taxonomy = io::default_taxonomy();
  ASSERT_EQ(taxonomy.size(), kC);
  const SemanticMap map = sample_map(HorizonMode::infinite);
  const SemanticCloud cloud = map.extract(Horizon::infinite);
  ASSERT_EQ(cloud.size(), map.size());
  ASSERT_EQ(cloud.labels.size(), cloud.size());
  const fs::path p = temp_file("map.ply");
  io::write_semantic_ply(p, cloud, taxonomy, {.with_probabilities = true});
  const io::PlyData ply = io::read_ply(p);
  ASSERT_EQ(ply.vertex_count, cloud.size());
  for (std::size_t i = 0; i < cloud.size(); i += 97) {
    EXPECT_EQ(float(ply.column("x")[i]), cloud.points.x[i]);
    EXPECT_EQ(float(ply.column("z")[i]), cloud.points.z[i]);
    EXPECT_EQ(ply.column("label")[i], cloud.labels[i]);
    EXPECT_EQ(ply.column("red")[i], taxonomy[cloud.labels[i]].color.r);
    EXPECT_FLOAT_EQ(float(ply.column("confidence")[i]), cloud.probabilities(i, cloud.labels[i]));
    EXPECT_FLOAT_EQ(float(ply.column("prob_" + taxonomy[3].name)[i]), cloud.probabilities(i, 3));
    // Each point is a voxel mean, inside its voxel.
    const VoxelIndex v = map.voxel_index(cloud.points.point(i));
    EXPECT_EQ(map.count_at(map.voxel_center(v)), map.voxel_at(cloud.points.point(i))->count);
  }
  fs::remove(p);
}

// ---- tempered Bayes: observation weights ------------------------------------------------------

TEST(SemanticMap, WeightedObservationIsTheLogOfTheMeanRowTimesTheMeanWeight) {
  // Two points in one voxel, weights 0.2 and 0.6: the observation is 0.4 · log(mean row), so
  // from the uniform prior the voxel holds mean_row^0.4, renormalised.
  SemanticMap map(MapConfig{}, kC);
  const auto a = confident(3, 0.01f);
  const auto b = confident(5, 0.02f);
  Scan s = single_point(0.1f, 0.1f, 0.1f, a);
  s.points.push_back(0.2f, 0.1f, 0.1f);
  s.probs.resize(2, kC);
  std::copy(a.begin(), a.end(), s.probs.row(0));
  std::copy(b.begin(), b.end(), s.probs.row(1));
  const std::vector<float> w = {0.2f, 0.6f};
  const IntegrateResult r = map.integrate(s.points, s.probs, w, 0, 0);
  EXPECT_EQ(r.points_integrated, 2u);
  std::vector<double> expect(kC);
  double sum = 0.0;
  for (std::size_t c = 0; c < kC; ++c) sum += expect[c] = std::pow(0.5 * (a[c] + b[c]), 0.4);
  const auto v = map.voxel_at({0.1f, 0.1f, 0.1f});
  ASSERT_TRUE(v);
  EXPECT_EQ(v->count, 2u);
  for (std::size_t c = 0; c < kC; ++c) EXPECT_NEAR(v->probabilities[c], expect[c] / sum, 4e-3);
}

TEST(SemanticMap, WeightsOfOneGiveExactlyTheUnweightedMap) {
  std::mt19937 rng(5);
  SemanticMap plain({.mode = HorizonMode::both, .window_scans = 3}, kC);
  SemanticMap weighted({.mode = HorizonMode::both, .window_scans = 3}, kC);
  for (int k = 0; k < 6; ++k) {
    const Scan s = random_scan(rng, 700, -0.5f, 0.5f);  // ~11 points a voxel
    const std::vector<float> ones(s.points.size(), 1.f);
    (void)plain.integrate(s.points, s.probs, k, k);
    (void)weighted.integrate(s.points, s.probs, ones, k, k);
  }
  for (const Horizon h : {Horizon::infinite, Horizon::window}) {
    const SemanticCloud a = plain.extract(h), b = weighted.extract(h);
    ASSERT_EQ(a.size(), b.size());
    EXPECT_EQ(a.probabilities.storage(), b.probabilities.storage());
  }
}

TEST(SemanticMap, ANearConfidentObservationOutweighsManyDownWeightedOnes) {
  // Five far scans say class 1, one near scan says class 4: plain Bayes keeps class 1, with the
  // far scans at weight 0.1 the near one decides.
  const auto far = confident(1, 0.02f);
  const auto near = confident(4, 0.02f);
  SemanticMap plain(MapConfig{}, kC), tempered(MapConfig{}, kC);
  const std::vector<float> w_far = {0.1f}, w_near = {1.f};
  for (int k = 0; k < 5; ++k) {
    const Scan s = single_point(0.1f, 0.1f, 0.1f, far);
    (void)plain.integrate(s.points, s.probs, k, k);
    (void)tempered.integrate(s.points, s.probs, w_far, k, k);
  }
  const Scan s = single_point(0.1f, 0.1f, 0.1f, near);
  (void)plain.integrate(s.points, s.probs, 5, 5);
  (void)tempered.integrate(s.points, s.probs, w_near, 5, 5);
  EXPECT_EQ(plain.label_at({0.1f, 0.1f, 0.1f}, Horizon::infinite), Label{1});
  EXPECT_EQ(tempered.label_at({0.1f, 0.1f, 0.1f}, Horizon::infinite), Label{4});
}

TEST(SemanticMap, AZeroWeightKeepsTheVoxelButMovesNothing) {
  SemanticMap map(MapConfig{}, kC);
  const Scan s = single_point(0.1f, 0.1f, 0.1f, confident(2, 0.01f));
  const std::vector<float> zero = {0.f};
  (void)map.integrate(s.points, s.probs, zero, 0, 0);
  const auto v = map.voxel_at({0.1f, 0.1f, 0.1f});
  ASSERT_TRUE(v);
  EXPECT_EQ(v->count, 1u);
  for (float p : v->probabilities) EXPECT_NEAR(p, 1.f / kC, 1e-4);
}

TEST(SemanticMap, BadWeightsAreSkippedCountedOrNamed) {
  SemanticMap map(MapConfig{}, kC);
  Scan s;
  const auto good = confident(2, 0.01f);
  s.probs.resize(4, kC);
  for (int i = 0; i < 4; ++i) {
    s.points.push_back(0.1f + 0.3f * float(i), 0.1f, 0.1f);
    std::copy(good.begin(), good.end(), s.probs.row(i));
  }
  const std::vector<float> w = {0.5f, std::nanf(""), -0.1f, 1.5f};
  const IntegrateResult r = map.integrate(s.points, s.probs, w, 0, 0);
  EXPECT_EQ(r.points_integrated, 1u);
  EXPECT_EQ(r.skipped_bad_weight, 3u);
  EXPECT_EQ(r.points_skipped(), 3u);
  EXPECT_EQ(map.size(), 1u);

  const std::vector<float> short_w = {1.f};
  const std::string e_len =
      input_error_of([&] { (void)map.integrate(s.points, s.probs, short_w, 1, 1); });
  EXPECT_NE(e_len.find("1 observation weights for 4 points"), std::string::npos) << e_len;
  EXPECT_EQ(map.scans_integrated(), 1u);

  SemanticMap strict({.bad_input = BadInput::error}, kC);
  const std::string e_strict =
      input_error_of([&] { (void)strict.integrate(s.points, s.probs, w, 0, 0); });
  EXPECT_NE(e_strict.find("point 1 has an observation weight"), std::string::npos) << e_strict;
  EXPECT_EQ(strict.size(), 0u);
}

TEST(ObservationWeights, FallOffWithRangeAndWithoutACamera) {
  PointCloud p;
  p.push_back(3.f, 4.f, 0.f);    // 5 m
  p.push_back(0.f, 20.f, 0.f);   // 20 m
  p.push_back(0.f, 0.f, -20.f);  // 20 m, LiDAR only
  p.push_back(200.f, 0.f, 0.f);  // 200 m: the floor
  p.push_back(std::nanf(""), 0.f, 0.f);
  const std::vector<std::uint16_t> src = {kSourceLidar, kSourceLidar | camera_source_bit(0),
                                          kSourceLidar, camera_source_bit(2), kSourceLidar};
  ObservationWeighting cfg{.enabled = true,
                           .full_range_m = 10.f,
                           .range_exponent = 2.f,
                           .without_camera = 0.5f,
                           .min_weight = 0.01f};
  std::vector<float> w;
  observation_weights(p, src, cfg, w);
  ASSERT_EQ(w.size(), 5u);
  EXPECT_FLOAT_EQ(w[0], 0.5f);         // near, but no camera
  EXPECT_FLOAT_EQ(w[1], 0.25f);        // (10 / 20)^2, a camera confirmed it
  EXPECT_FLOAT_EQ(w[2], 0.125f);       // both factors
  EXPECT_FLOAT_EQ(w[3], 0.01f);        // (10 / 200)^2 = 0.0025, bounded below
  EXPECT_FLOAT_EQ(w[4], 1.f);          // the map skips the point itself
  observation_weights(p, {}, cfg, w);  // sources unknown: no camera factor
  EXPECT_FLOAT_EQ(w[0], 1.f);
  EXPECT_FLOAT_EQ(w[2], 0.25f);
  cfg.range_exponent = 1.f;
  observation_weights(p, {}, cfg, w);
  EXPECT_FLOAT_EQ(w[1], 0.5f);  // 10 / 20
  EXPECT_FLOAT_EQ(w[3], 0.05f);

  const std::vector<std::uint16_t> short_src = {kSourceLidar};
  EXPECT_THROW(observation_weights(p, short_src, cfg, w), InputError);
  for (auto bad :
       {ObservationWeighting{.full_range_m = 0.f}, ObservationWeighting{.range_exponent = -1.f},
        ObservationWeighting{.without_camera = 0.f}, ObservationWeighting{.min_weight = 2.f}}) {
    EXPECT_THROW(validate_weighting(bad), InputError);
  }
  const std::string e = input_error_of([] { validate_weighting({.without_camera = 1.5f}); });
  EXPECT_NE(e.find("map.observation_weight.without_camera"), std::string::npos) << e;
}

}  // namespace
}  // namespace semfuse::map
