// Cloud fusion of one OS0-128 scan (128×1024 points, time offsets over 100 ms) with three
// cameras: two 848×480 RGB cameras with 15-class probability images and 10 boxes each, one
// 640×512 thermal camera with 10 boxes only. Motion compensation, occlusion and foreground
// clustering on. One iteration = one full scan with all three cameras.
//
//   cloud_fusion/semfuse/threads:N        fast path, probability images at 848×480
//   cloud_fusion/semfuse_netres/threads:N probability images at the network output (424×240)
//   cloud_fusion/semfuse_compact/threads:N 8-bit CompactProbabilityImages at 848×480
//   cloud_fusion/semfuse_inplace/threads:N scan and LiDAR rows moved in (fuse_in_place)
//   cloud_fusion/semfuse_inplace_compact/threads:N both
//   cloud_fusion/naive                    per-point double-precision reference (tests/fusion)

#include <benchmark/benchmark.h>
#include <fmt/format.h>

#include "fusion/naive_cloud_fusion.hpp"
#include "fusion/naive_cloud_scene.hpp"
#include "semfuse/fusion/cloud_fusion.hpp"

namespace {

using semfuse::fusion::CloudFusion;
using semfuse::fusion::CloudFusionConfig;
using semfuse::fusion::CloudFusionResult;
using semfuse::fusion::testing::CloudScene;

void set_counters(benchmark::State& state, const CloudScene& scene, const CloudFusionResult& r) {
  state.counters["points"] = static_cast<double>(scene.points_L.size());
  state.counters["seen_fraction"] =
      static_cast<double>(r.stats.seen_by_camera) / static_cast<double>(scene.points_L.size());
  std::size_t occluded = 0, detection_points = 0;
  for (const auto& c : r.stats.cameras) {
    occluded += c.occluded;
    detection_points += c.detection_points;
  }
  state.counters["occluded"] = static_cast<double>(occluded);
  state.counters["detection_points"] = static_cast<double>(detection_points);
}

void fast(benchmark::State& state, const CloudScene& scene, int threads, bool in_place) {
  CloudFusionConfig config;
  config.threads = threads;
  CloudFusion fusion(config, scene.lidar.classes());
  CloudFusionResult result;
  semfuse::fusion::CloudFusionTimings sum;
  semfuse::PointCloud points;
  semfuse::ClassProbabilities lidar;
  for (auto _ : state) {
    if (in_place) {
      // The scan and its LiDAR rows are handed over (a pipeline moves them on); copying the
      // inputs back is not part of the fusion.
      state.PauseTiming();
      points = scene.points_L;
      lidar = scene.lidar;
      state.ResumeTiming();
      fusion.fuse_in_place(std::move(points), std::move(lidar), scene.T_W_B, scene.T_B_L,
                           scene.cameras, &result);
    } else {
      fusion.fuse_into(scene.points_L, &scene.lidar, scene.T_W_B, scene.T_B_L, scene.cameras,
                       &result);
    }
    sum.prepare_ms += result.stats.timings.prepare_ms;
    sum.cameras_ms += result.stats.timings.cameras_ms;
    sum.combine_ms += result.stats.timings.combine_ms;
    sum.copy_ms += result.stats.timings.copy_ms;
    benchmark::DoNotOptimize(result.cloud.labels.data());
    benchmark::ClobberMemory();
  }
  set_counters(state, scene, result);
  const auto per_scan = [&](double ms) {
    return benchmark::Counter(ms, benchmark::Counter::kAvgIterations);
  };
  state.counters["prepare_ms"] = per_scan(sum.prepare_ms);
  state.counters["cameras_ms"] = per_scan(sum.cameras_ms);
  state.counters["combine_ms"] = per_scan(sum.combine_ms);
  state.counters["copy_ms"] = per_scan(sum.copy_ms);
}

void naive(benchmark::State& state, const CloudScene& scene) {
  CloudFusionResult result;
  for (auto _ : state) {
    result = semfuse::fusion::testing::naive_cloud_fusion(
        CloudFusionConfig{}, scene.lidar.classes(), scene.points_L, &scene.lidar, scene.T_W_B,
        scene.T_B_L, scene.cameras);
    benchmark::DoNotOptimize(result.cloud.labels.data());
  }
  set_counters(state, scene, result);
}

}  // namespace

int main(int argc, char** argv) {
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  const auto full = semfuse::fusion::testing::make_cloud_scene({});
  semfuse::fusion::testing::CloudSceneOptions netres_options;
  netres_options.probability_downscale = 2;
  const auto netres = semfuse::fusion::testing::make_cloud_scene(netres_options);
  semfuse::fusion::testing::CloudSceneOptions compact_options;
  compact_options.compact_images = true;
  const auto compact = semfuse::fusion::testing::make_cloud_scene(compact_options);
  for (const int threads : {1, 2}) {
    benchmark::RegisterBenchmark(
        fmt::format("cloud_fusion/semfuse/threads:{}", threads).c_str(),
        [&, threads](benchmark::State& s) { fast(s, *full, threads, false); })
        ->Unit(benchmark::kMillisecond)
        ->UseRealTime();
  }
  for (const int threads : {1, 2}) {
    benchmark::RegisterBenchmark(
        fmt::format("cloud_fusion/semfuse_netres/threads:{}", threads).c_str(),
        [&, threads](benchmark::State& s) { fast(s, *netres, threads, false); })
        ->Unit(benchmark::kMillisecond)
        ->UseRealTime();
  }
  for (const int threads : {1, 2}) {
    benchmark::RegisterBenchmark(
        fmt::format("cloud_fusion/semfuse_compact/threads:{}", threads).c_str(),
        [&, threads](benchmark::State& s) { fast(s, *compact, threads, false); })
        ->Unit(benchmark::kMillisecond)
        ->UseRealTime();
  }
  for (const int threads : {1, 2}) {
    benchmark::RegisterBenchmark(
        fmt::format("cloud_fusion/semfuse_inplace/threads:{}", threads).c_str(),
        [&, threads](benchmark::State& s) { fast(s, *full, threads, true); })
        ->Unit(benchmark::kMillisecond)
        ->UseRealTime();
  }
  for (const int threads : {1, 2}) {
    benchmark::RegisterBenchmark(
        fmt::format("cloud_fusion/semfuse_inplace_compact/threads:{}", threads).c_str(),
        [&, threads](benchmark::State& s) { fast(s, *compact, threads, true); })
        ->Unit(benchmark::kMillisecond)
        ->UseRealTime();
  }
  benchmark::RegisterBenchmark("cloud_fusion/naive", [&](benchmark::State& s) { naive(s, *full); })
      ->Unit(benchmark::kMillisecond)
      ->UseRealTime();
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
