// Semantic map benchmarks: OS0-128 sized scans (128 × 1024 points, 1–50 m) over a
// street with buildings under a roof, sensor moving 1 m/s at 10 Hz, 15 classes with peaked
// random probabilities, voxel 0.25 m. One iteration integrates one scan; items = points.
// Baselines in the same run: the naive reference of tests/map and OctoMap (updateNode per
// point, no ray casting) when found.
#include <benchmark/benchmark.h>
#include <malloc.h>
#include <time.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <memory>
#include <random>
#include <string>
#include <vector>

#include "map/naive_map.hpp"
#include "semfuse/core/lidar_model.hpp"
#include "semfuse/map/semantic_map.hpp"

#ifdef SEMFUSE_HAVE_OCTOMAP
#include <octomap/OcTree.h>
#endif

namespace semfuse::map {
namespace {

constexpr std::size_t kClasses = 15;
constexpr double kSpeedMps = 1.0;
constexpr double kRateHz = 10.0;
constexpr float kVoxel = 0.25f;

/// The scene: ground z = 0, roof z = 25 m, building fronts at |y| = 8 m (12 m long, 4 m gaps
/// every 16 m), courtyard walls at |y| = 20 m behind the gaps; sensor at z = 3 m on y = 0.
class Workload {
 public:
  Workload() {
    const LidarModel lidar = LidarModel::ouster_os0_128();
    rings_ = lidar.rings();
    columns_ = lidar.columns;
    dirs_.resize(static_cast<std::size_t>(rings_ * columns_) * 3);
    for (int c = 0; c < columns_; ++c) {
      const double az = lidar.column_azimuth(c);
      for (int r = 0; r < rings_; ++r) {
        const double el = lidar.beam_elevation_rad[static_cast<std::size_t>(r)];
        float* d = &dirs_[3 * index(r, c)];
        d[0] = static_cast<float>(std::cos(el) * std::cos(az));
        d[1] = static_cast<float>(std::cos(el) * std::sin(az));
        d[2] = static_cast<float>(std::sin(el));
      }
    }
    // Four probability sets; the dominant class follows the surface most beams see.
    std::mt19937 rng(1);
    std::uniform_real_distribution<float> u(0.f, 1.f);
    for (int set = 0; set < 4; ++set) {
      ClassProbabilities p(points(), kClasses);
      for (int c = 0; c < columns_; ++c) {
        for (int r = 0; r < rings_; ++r) {
          const std::size_t i = index(r, c);
          int dominant = dirs_[3 * i + 2] < -0.06f ? 1 : dirs_[3 * i + 2] > 0.4f ? 4 : 0;
          if (u(rng) < 0.1f) dominant = static_cast<int>(u(rng) * kClasses) % int(kClasses);
          const float peak = 0.6f + 0.35f * u(rng);
          float* row = p.row(i);
          float rest = 0.f;
          for (std::size_t k = 0; k < kClasses; ++k) rest += row[k] = u(rng) + 1e-3f;
          rest -= row[dominant];
          for (std::size_t k = 0; k < kClasses; ++k) row[k] *= (1.f - peak) / rest;
          row[dominant] = peak;
        }
      }
      probs_.push_back(std::move(p));
    }
  }

  [[nodiscard]] std::size_t points() const {
    return static_cast<std::size_t>(rings_) * static_cast<std::size_t>(columns_);
  }
  [[nodiscard]] const ClassProbabilities& probabilities(std::size_t k) const {
    return probs_[k % probs_.size()];
  }
  /// Scan k in the world frame (sensor at x = k · 0.1 m), into `out` (reused).
  void scan(std::size_t k, PointCloud& out) const {
    const float sx = static_cast<float>(static_cast<double>(k) * kSpeedMps / kRateHz);
    const float sz = 3.f;
    out.x.resize(points());
    out.y.resize(points());
    out.z.resize(points());
    for (std::size_t i = 0; i < points(); ++i) {
      const float dx = dirs_[3 * i], dy = dirs_[3 * i + 1], dz = dirs_[3 * i + 2];
      float t = 50.f;
      if (dz < -1e-6f) t = std::min(t, -sz / dz);
      if (dz > 1e-6f) t = std::min(t, (25.f - sz) / dz);
      if (std::fabs(dy) > 1e-6f) {
        const float tw = 8.f / std::fabs(dy);
        const float xw = sx + tw * dx;
        const float m = xw - 16.f * std::floor(xw / 16.f);
        t = std::min(t, m < 12.f ? tw : 20.f / std::fabs(dy));
      }
      t = std::max(t, 1.f);
      out.x[i] = sx + t * dx;
      out.y[i] = t * dy;
      out.z[i] = sz + t * dz;
    }
  }

 private:
  [[nodiscard]] std::size_t index(int r, int c) const {
    return static_cast<std::size_t>(c) * static_cast<std::size_t>(rings_) +
           static_cast<std::size_t>(r);
  }
  int rings_ = 0;
  int columns_ = 0;
  std::vector<float> dirs_;
  std::vector<ClassProbabilities> probs_;
};

const Workload* g_workload = nullptr;  // built once in main()

double process_cpu_ms() {
  timespec t{};
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &t);
  return static_cast<double>(t.tv_sec) * 1e3 + static_cast<double>(t.tv_nsec) * 1e-6;
}

std::size_t allocated_bytes() {
  const struct mallinfo2 mi = mallinfo2();
  return mi.uordblks + mi.hblkhd;
}

/// Per-scan timings of one benchmark run.
class ScanTimes {
 public:
  void add(double ms) { ms_.push_back(ms); }
  void report(benchmark::State& state, const std::string& suffix = "") {
    if (ms_.empty()) return;
    std::vector<double> s = ms_;
    std::sort(s.begin(), s.end());
    double sum = 0.0;
    for (double v : s) sum += v;
    state.counters["ms_per_scan" + suffix] = sum / static_cast<double>(s.size());
    state.counters["median_scan_ms" + suffix] = s[s.size() / 2];
    state.counters["p99_scan_ms" + suffix] = s[std::min(s.size() - 1, (s.size() * 99) / 100)];
    state.counters["worst_scan" + suffix + "_ms"] = s.back();
  }

 private:
  std::vector<double> ms_;
};

/// Integrates synthetic planar patches far below the street until the map holds `voxels`.
void prefill(SemanticMap& map, std::size_t voxels) {
  const Workload& w = *g_workload;
  PointCloud pts;
  const std::size_t batch = w.points();
  const auto side = static_cast<std::size_t>(std::ceil(std::sqrt(static_cast<double>(voxels))));
  std::size_t next = 0;
  std::uint64_t id = 1u << 30;
  while (map.size() < voxels) {
    pts.x.resize(batch);
    pts.y.resize(batch);
    pts.z.resize(batch);
    for (std::size_t i = 0; i < batch; ++i, ++next) {
      pts.x[i] = (static_cast<float>(next % side) + 0.5f) * kVoxel;
      pts.y[i] = (static_cast<float>(next / side % side) + 0.5f) * kVoxel - 300.f;
      pts.z[i] = -40.f - static_cast<float>(next / (side * side)) * 2.f;
    }
    (void)map.integrate(pts, w.probabilities(next), id, 0);
    ++id;
  }
}

void run_semfuse(benchmark::State& state, MapConfig cfg, std::size_t prefill_voxels) {
  const Workload& w = *g_workload;
  const std::size_t base = allocated_bytes();
  auto map = std::make_unique<SemanticMap>(cfg, kClasses);
  if (prefill_voxels > 0) prefill(*map, prefill_voxels);
  PointCloud pts;
  // Per-scan times: CPU time of the process (with one thread: the work, not the preemptions
  // of a shared machine) and wall time; with several threads the counters use wall time.
  ScanTimes cpu, wall;
  std::size_t k = 0;
  std::size_t integrated = 0;
  for (auto _ : state) {
    state.PauseTiming();
    w.scan(k, pts);
    state.ResumeTiming();
    const double c0 = process_cpu_ms();
    const auto t0 = std::chrono::steady_clock::now();
    const IntegrateResult r =
        map->integrate(pts, w.probabilities(k), k, static_cast<Stamp>(k) * 100'000'000LL);
    const auto t1 = std::chrono::steady_clock::now();
    const double c1 = process_cpu_ms();
    benchmark::DoNotOptimize(r);
    cpu.add(c1 - c0);
    wall.add(std::chrono::duration<double, std::milli>(t1 - t0).count());
    integrated += r.points_integrated;
    ++k;
  }
  state.SetItemsProcessed(static_cast<std::int64_t>(integrated));
  if (cfg.num_threads == 1) {
    cpu.report(state);
    wall.report(state, "_wall");
  } else {
    wall.report(state);
  }
  const MapMemory mem = map->memory();
  const double voxels = static_cast<double>(std::max<std::size_t>(1, map->size()));
  // Allocator statistics (everything the map allocated) minus its per-scan working buffers,
  // which do not grow with the map; the map's own accounting as a cross-check.
  const double allocated = static_cast<double>(allocated_bytes() - base);
  state.counters["bytes_per_voxel"] = (allocated - static_cast<double>(mem.scratch_bytes)) / voxels;
  state.counters["model_bytes_per_voxel"] = static_cast<double>(mem.persistent()) / voxels;
  state.counters["scratch_MB"] = static_cast<double>(mem.scratch_bytes) / 1e6;
  state.counters["records_B_per_voxel"] = static_cast<double>(mem.voxel_bytes) / voxels;
  state.counters["free_B_per_voxel"] = static_cast<double>(mem.voxel_free_bytes) / voxels;
  state.counters["index_B_per_voxel"] = static_cast<double>(mem.index_bytes) / voxels;
  state.counters["horizon_B_per_voxel"] = static_cast<double>(mem.horizon_bytes) / voxels;
  state.counters["voxels"] = voxels;
}

void BM_semfuse_infinite(benchmark::State& state) {
  run_semfuse(state, {.mode = HorizonMode::infinite, .num_threads = int(state.range(0))}, 0);
}
void BM_semfuse_window_n10(benchmark::State& state) {
  run_semfuse(state,
              {.mode = HorizonMode::window, .window_scans = 10, .num_threads = int(state.range(0))},
              0);
}
void BM_semfuse_window_both_n10(benchmark::State& state) {
  run_semfuse(state, {.mode = HorizonMode::both, .window_scans = 10}, 0);
}
void BM_semfuse_infinite_5M(benchmark::State& state) {
  run_semfuse(state, {.mode = HorizonMode::infinite}, 5'000'000);
}

/// A map update after each scan (mode both, n = 10, the pipeline's default): the touched voxels'
/// state after integration, for sinks that mirror the map (viewer, ROS). Arg 0: voxel_at per
/// voxel from its centre (the runtime before voxels_at), 1: voxels_at. Only the update is timed
/// (the keys of the scan's voxels and their states).
void BM_semfuse_map_update_both_n10(benchmark::State& state) {
  const Workload& w = *g_workload;
  SemanticMap map({.mode = HorizonMode::both, .window_scans = 10}, kClasses);
  PointCloud pts;
  std::size_t k = 0;
  for (; k < 20; ++k) {  // a street behind the sensor, windows full
    w.scan(k, pts);
    (void)map.integrate(pts, w.probabilities(k), k, static_cast<Stamp>(k) * 100'000'000LL);
  }
  ScanTimes cpu;
  std::size_t voxels = 0;
  for (auto _ : state) {
    state.PauseTiming();
    w.scan(k, pts);
    (void)map.integrate(pts, w.probabilities(k), k, static_cast<Stamp>(k) * 100'000'000LL);
    ++k;
    state.ResumeTiming();
    const double c0 = process_cpu_ms();
    std::vector<std::uint64_t> keys;
    map.add_voxel_keys(pts, keys);
    std::vector<VoxelInfo> out;
    if (state.range(0) == 0) {
      for (const std::uint64_t key : keys) {
        const auto v = map.voxel_at(map.voxel_center(unpack_voxel_key(key)), Horizon::infinite);
        if (v) out.push_back(*v);
      }
    } else {
      map.voxels_at(keys, Horizon::infinite, out);
    }
    cpu.add(process_cpu_ms() - c0);
    voxels += out.size();
    benchmark::DoNotOptimize(out.data());
  }
  cpu.report(state);
  state.SetItemsProcessed(static_cast<std::int64_t>(voxels));
  state.counters["voxels_per_update"] =
      static_cast<double>(voxels) /
      static_cast<double>(std::max<std::int64_t>(1, state.iterations()));
}

void run_naive(benchmark::State& state, MapConfig cfg) {
  const Workload& w = *g_workload;
  naive::NaiveMap map(cfg, kClasses, cfg.mode != HorizonMode::infinite);
  PointCloud pts;
  std::size_t k = 0;
  for (auto _ : state) {
    state.PauseTiming();
    w.scan(k, pts);
    state.ResumeTiming();
    map.integrate(pts, w.probabilities(k), static_cast<Stamp>(k) * 100'000'000LL);
    ++k;
  }
  state.SetItemsProcessed(static_cast<std::int64_t>(k * w.points()));
  state.counters["voxels"] = static_cast<double>(map.voxels().size());
}
void BM_naive_infinite(benchmark::State& state) { run_naive(state, {}); }
void BM_naive_window_n10(benchmark::State& state) {
  run_naive(state, {.mode = HorizonMode::window, .window_scans = 10});
}

#ifdef SEMFUSE_HAVE_OCTOMAP
void BM_octomap_infinite(benchmark::State& state) {
  const Workload& w = *g_workload;
  octomap::OcTree tree(kVoxel);
  PointCloud pts;
  std::size_t k = 0;
  for (auto _ : state) {
    state.PauseTiming();
    w.scan(k, pts);
    state.ResumeTiming();
    for (std::size_t i = 0; i < pts.size(); ++i)
      tree.updateNode(pts.x[i], pts.y[i], pts.z[i], true);
    ++k;
  }
  state.SetItemsProcessed(static_cast<std::int64_t>(k * w.points()));
  state.counters["voxels"] = static_cast<double>(tree.getNumLeafNodes());
}
BENCHMARK(BM_octomap_infinite)->Unit(benchmark::kMillisecond);
#endif

BENCHMARK(BM_semfuse_infinite)->Arg(1)->ArgName("threads")->Unit(benchmark::kMillisecond);
BENCHMARK(BM_semfuse_infinite)
    ->Arg(2)
    ->ArgName("threads")
    ->UseRealTime()
    ->Unit(benchmark::kMillisecond);
BENCHMARK(BM_semfuse_window_n10)->Arg(1)->ArgName("threads")->Unit(benchmark::kMillisecond);
BENCHMARK(BM_semfuse_window_n10)
    ->Arg(2)
    ->ArgName("threads")
    ->UseRealTime()
    ->Unit(benchmark::kMillisecond);
BENCHMARK(BM_semfuse_window_both_n10)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_semfuse_infinite_5M)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_semfuse_map_update_both_n10)
    ->Arg(0)
    ->Arg(1)
    ->ArgName("batched")
    ->Unit(benchmark::kMillisecond);
BENCHMARK(BM_naive_infinite)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_naive_window_n10)->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace semfuse::map

int main(int argc, char** argv) {
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  const semfuse::map::Workload workload;
  semfuse::map::g_workload = &workload;
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
