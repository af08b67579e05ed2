// Simulator benchmarks: raw Embree ray rates (camera packets, LiDAR columns, single rays) and the
// cost of whole frames (render + shading + noise), on the default town (seed 7).
//   build/release/bench_sim --benchmark_min_time=0.5
// items_per_second = rays per second (one thread).

#include <benchmark/benchmark.h>

#include <memory>

#include "semfuse/io/taxonomy_yaml.hpp"
#include "semfuse/sim/simulator.hpp"

namespace {

using semfuse::sim::RayPacket16;
using semfuse::sim::Simulator;

// One simulator for all benchmarks (building it takes ~0.3 s); created on first use.
Simulator& simulator() {
  static std::unique_ptr<Simulator> sim;  // benchmark fixture: built once per process
  if (!sim) {
    semfuse::sim::SimConfig cfg;
    cfg.seconds = 10;
    sim = std::make_unique<Simulator>(cfg, semfuse::io::default_taxonomy());
  }
  return *sim;
}

// Camera rays in 4×4 packets through rgb0 at frame 40's pose, no shading.
void BM_CameraRaysPacket16(benchmark::State& state) {
  Simulator& sim = simulator();
  auto view = sim.ray_caster().make_view();
  const auto& cal = sim.calibration().cameras[0];
  const semfuse::Stamp t = sim.image_stamps(0)[40];
  view->set_time(1.0 * static_cast<double>(t - sim.config().start_stamp) * 1e-9);
  const semfuse::Pose T_W_C = sim.trajectory().at(t) * cal.T_B_C;
  const Eigen::Matrix3f R = T_W_C.rotation_matrix().cast<float>();
  const Eigen::Vector3f o = T_W_C.translation().cast<float>();
  const int W = cal.camera.width(), H = cal.camera.height();
  RayPacket16 p;
  std::int64_t rays = 0, hits = 0;
  for (auto _ : state) {
    for (int ty = 0; ty < H; ty += 4) {
      for (int tx = 0; tx < W; tx += 4) {
        for (int l = 0; l < 16; ++l) {
          const float x = (tx + (l & 3) - static_cast<float>(cal.camera.cx())) /
                          static_cast<float>(cal.camera.fx());
          const float y = (ty + (l >> 2) - static_cast<float>(cal.camera.cy())) /
                          static_cast<float>(cal.camera.fy());
          p.set(l, o, R * Eigen::Vector3f(x, y, 1.f), 0.05f, 1e5f);
        }
        view->intersect(p);
        for (int l = 0; l < 16; ++l) hits += p.hit(l);
        rays += 16;
      }
    }
  }
  benchmark::DoNotOptimize(hits);
  state.SetItemsProcessed(rays);
}
BENCHMARK(BM_CameraRaysPacket16)->Unit(benchmark::kMillisecond);

// Same rays one by one (rtcIntersect1), for comparison.
void BM_CameraRaysSingle(benchmark::State& state) {
  Simulator& sim = simulator();
  auto view = sim.ray_caster().make_view();
  const auto& cal = sim.calibration().cameras[0];
  const semfuse::Stamp t = sim.image_stamps(0)[40];
  view->set_time(static_cast<double>(t - sim.config().start_stamp) * 1e-9);
  const semfuse::Pose T_W_C = sim.trajectory().at(t) * cal.T_B_C;
  const Eigen::Matrix3f R = T_W_C.rotation_matrix().cast<float>();
  const Eigen::Vector3f o = T_W_C.translation().cast<float>();
  const int W = cal.camera.width(), H = cal.camera.height();
  std::int64_t rays = 0, hits = 0;
  for (auto _ : state) {
    for (int v = 0; v < H; ++v) {
      for (int u = 0; u < W; ++u) {
        const float x =
            (u - static_cast<float>(cal.camera.cx())) / static_cast<float>(cal.camera.fx());
        const float y =
            (v - static_cast<float>(cal.camera.cy())) / static_cast<float>(cal.camera.fy());
        hits += view->intersect1(o, R * Eigen::Vector3f(x, y, 1.f), 0.05f, 1e5f).hit;
        ++rays;
      }
    }
  }
  benchmark::DoNotOptimize(hits);
  state.SetItemsProcessed(rays);
}
BENCHMARK(BM_CameraRaysSingle)->Unit(benchmark::kMillisecond);

// Whole frames: ray casting + shading + noise (+ depth / AGC / GT boxes).
void BM_RenderImage(benchmark::State& state) {
  Simulator& sim = simulator();
  const auto cam = static_cast<std::size_t>(state.range(0));
  std::size_t i = 0;
  const auto& cal = sim.calibration().cameras[cam];
  for (auto _ : state) {
    benchmark::DoNotOptimize(sim.render_image(cam, 20 + (i++ % 20)));
  }
  state.SetItemsProcessed(state.iterations() * cal.camera.width() * cal.camera.height());
  state.SetLabel(cal.name);
}
BENCHMARK(BM_RenderImage)->Arg(0)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond);

// Whole LiDAR sweeps: 131 k rays (16 beams per packet) + noise + dropouts + labels.
void BM_RenderScan(benchmark::State& state) {
  Simulator& sim = simulator();
  std::size_t i = 0;
  const auto& lm = sim.calibration().lidar;
  for (auto _ : state) benchmark::DoNotOptimize(sim.render_scan(20 + (i++ % 20)));
  state.SetItemsProcessed(state.iterations() * lm.rings() * lm.columns);
}
BENCHMARK(BM_RenderScan)->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
