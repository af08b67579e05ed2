// Image fusion (paper eq. 4–5) on one 848×480 frame with 15 classes, depth, 10 RGB + 5 thermal
// boxes and the depth warp on. One iteration fuses one frame.
//   semfuse/<storage>/threads:N   the fast path (ImageFusion), temporal state in uint8/uint16/float
//   semfuse/u8_labels_only/...    the same without writing the float probability image
//   naive/threads:1               the per-pixel reference of tests/fusion/naive_image_fusion.cpp
//   limit/<type>                  one α-blend pass over two 848×480×15 images into a third, no
//                                 warp: the memory-bandwidth floor of one blend pass
#include <benchmark/benchmark.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <random>
#include <string>
#include <vector>

#include "fusion/naive_image_fusion.hpp"
#include "fusion/naive_image_scene.hpp"
#include "semfuse/fusion/image_fusion.hpp"

namespace semfuse::fusion {
namespace {

constexpr int kWidth = 848, kHeight = 480;
constexpr std::size_t kClasses = 15;
constexpr Stamp kFrame = 100'000'000;  // 10 Hz
constexpr int kViews = 4;              // distinct frames, replayed back and forth

/// Four frames of a slow forward flight through a street, with everything the fusion consumes.
struct BenchScene {
  PinholeCamera cam{kWidth,
                    kHeight,
                    425.0,
                    424.0,
                    421.5,
                    241.2,
                    Distortion{-0.055, 0.065, 0.0007, -0.0004, -0.02}};
  PinholeCamera thermal_cam{640, 512, 520.0, 520.0, 319.5, 255.5, Distortion{-0.1, 0.03, 0, 0, 0}};
  Pose T_B_C = Pose::from_rpy(0.0, 0.0, 0.0, {0.0, 0.0, 0.0});
  Pose T_B_T = Pose::from_rpy(0.0, 0.02, 0.0, {0.06, 0.02, 0.0});
  Trajectory trajectory;
  struct View {
    ProbabilityImage probs;
    cv::Mat depth;
    std::vector<Detection> rgb, thermal;
  };
  std::vector<View> views;

  static Pose pose(int view) {
    return Pose::from_rpy(0.0, 0.004 * view, 0.002 * view, {0.02 * view, 0.0, 0.15 * view});
  }
  /// Views 0,1,2,3,2,1,0,1,...: consecutive frames are always one step of motion apart.
  static int view_of(std::int64_t frame) {
    const std::int64_t p = frame % (2 * (kViews - 1));
    return static_cast<int>(p < kViews ? p : 2 * (kViews - 1) - p);
  }

  BenchScene() {
    testing::PlaneScene scene;
    scene.wall_z_m = 14.0;
    scene.wall_top_y_m = -6.0;  // sky above the façade: no depth there
    scene.stripe_m = 2.0;
    std::mt19937 rng(42);
    for (int i = 0; i < 10; ++i) {  // 6 people and 4 cars spread over the street
      const bool person = i < 6;
      const double x = -5.0 + 1.1 * i, z = 5.0 + 0.8 * i;
      const double w = person ? 0.5 : 1.8, h = person ? 1.75 : 1.5, d = person ? 0.4 : 4.0;
      scene.objects.push_back(
          {{x, 1.5 - h, z}, {x + w, 1.5, z + d}, static_cast<Label>(person ? 6 : 8)});
    }
    for (int v = 0; v < kViews; ++v) {
      const Pose T_W_C = pose(v) * T_B_C;
      testing::SceneView sv = testing::render(scene, cam, T_W_C);
      View view;
      view.probs =
          testing::noisy_probabilities(sv.labels, kWidth, kHeight, kClasses, 2.f, 1.f, rng);
      view.depth = sv.depth;
      view.rgb = testing::project_objects(scene, cam, T_W_C, 0.8f);
      view.rgb.resize(std::min<std::size_t>(view.rgb.size(), 10));
      view.thermal = testing::project_objects(scene, thermal_cam, pose(v) * T_B_T, 0.9f);
      view.thermal.resize(std::min<std::size_t>(view.thermal.size(), 5));
      views.push_back(std::move(view));
    }
    for (std::int64_t f = 0; f < (1 << 16); ++f) trajectory.push_back(f * kFrame, pose(view_of(f)));
  }

  [[nodiscard]] ImageFusionInput input(std::int64_t frame) const {
    const View& v = views[static_cast<std::size_t>(view_of(frame))];
    ImageFusionInput in;
    in.stamp = frame * kFrame;
    in.rgb_camera = cam;
    in.T_B_Crgb = T_B_C;
    in.rgb_probabilities = &v.probs;
    in.depth = &v.depth;
    in.rgb_detections = &v.rgb;
    in.thermal =
        ImageFusionInput::Thermal{thermal_cam, T_B_T, frame * kFrame - 15'000'000, &v.thermal};
    in.trajectory = &trajectory;
    return in;
  }
};

std::vector<float> uav15_alphas() {
  return {0.3f, 0.3f, 0.3f, 0.3f, 0.35f, 0.3f, 0.8f, 0.8f,
          0.7f, 0.7f, 0.4f, 0.4f, 0.4f,  0.5f, 0.5f};
}

void report(benchmark::State& state, const ImageFusionCounters& c, std::size_t rgb_boxes,
            std::size_t thermal_boxes) {
  const double n = static_cast<double>(c.pixels);
  state.counters["history_frac"] = static_cast<double>(c.pixels_with_history) / n;
  state.counters["warped_frac"] = static_cast<double>(c.pixels_warped) / n;
  state.counters["rgb_box_px"] = static_cast<double>(c.rgb_detection_pixels);
  state.counters["thermal_px"] = static_cast<double>(c.thermal_pixels_transferred);
  state.counters["rgb_boxes"] = static_cast<double>(rgb_boxes);
  state.counters["thermal_boxes"] = static_cast<double>(thermal_boxes);
}

void bench_semfuse(benchmark::State& state, const BenchScene& scene, ImageStateStorage storage,
                   bool output_probabilities) {
  ImageFusionConfig cfg;
  cfg.smoothing_alpha = uav15_alphas();
  cfg.storage = storage;
  cfg.output_probabilities = output_probabilities;
  cfg.threads = static_cast<int>(state.range(0));
  ImageFusion fusion(cfg, kClasses);
  ImageFusionResult result;
  std::int64_t frame = 0;
  fusion.fuse(scene.input(frame++), &result);  // first frame: buffers, ray table
  for (auto _ : state) {
    if (frame >= static_cast<std::int64_t>(scene.trajectory.size())) {
      state.PauseTiming();
      fusion.reset();
      frame = 0;
      state.ResumeTiming();
    }
    fusion.fuse(scene.input(frame++), &result);
    benchmark::DoNotOptimize(result.labels.data());
    benchmark::ClobberMemory();
  }
  const ImageFusionInput last = scene.input(frame - 1);
  report(state, result.counters, last.rgb_detections->size(), last.thermal->detections->size());
}

void bench_naive(benchmark::State& state, const BenchScene& scene) {
  ImageFusionConfig cfg;
  cfg.smoothing_alpha = uav15_alphas();
  testing::NaiveImageFusion fusion(cfg, kClasses);
  std::int64_t frame = 0;
  testing::NaiveImageFusionResult result = fusion.fuse(scene.input(frame++));
  for (auto _ : state) {
    result = fusion.fuse(scene.input(frame++));
    benchmark::DoNotOptimize(result.labels.data());
  }
  const ImageFusionInput last = scene.input(frame - 1);
  report(state, result.counters, last.rgb_detections->size(), last.thermal->detections->size());
}

/// The floor: out = α∘a + (1−α)∘b over 848×480×15 values, no warp, no detections, no labels.
template <typename T>
void bench_limit(benchmark::State& state) {
  const std::size_t n = static_cast<std::size_t>(kWidth) * kHeight * 16;  // padded to 16 classes
  std::vector<T> a(n, T(1)), b(n, T(2)), out(n);
  const std::vector<float> alpha = [] {
    std::vector<float> v = uav15_alphas();
    v.push_back(0.f);
    return v;
  }();
  for (auto _ : state) {
    for (std::size_t i = 0; i < n; i += 16) {
      for (std::size_t k = 0; k < 16; ++k) {
        const float x = alpha[k] * static_cast<float>(a[i + k]) +
                        (1.f - alpha[k]) * static_cast<float>(b[i + k]);
        out[i + k] = static_cast<T>(x);
      }
    }
    benchmark::DoNotOptimize(out.data());
    benchmark::ClobberMemory();
  }
  state.SetBytesProcessed(static_cast<std::int64_t>(state.iterations()) * 3 *
                          static_cast<std::int64_t>(n * sizeof(T)));
}

}  // namespace
}  // namespace semfuse::fusion

int main(int argc, char** argv) {
  using semfuse::fusion::ImageStateStorage;
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  const semfuse::fusion::BenchScene scene;
  const auto fast = [&](const char* name, ImageStateStorage storage, bool probs, bool two) {
    auto* b = benchmark::RegisterBenchmark(name, [&scene, storage, probs](benchmark::State& s) {
      semfuse::fusion::bench_semfuse(s, scene, storage, probs);
    });
    b->Arg(1);
    if (two) b->Arg(2);
    b->ArgName("threads")->UseRealTime()->Unit(benchmark::kMillisecond);
    // With --benchmark_repetitions, the fastest repetition is the least disturbed by other load.
    b->ComputeStatistics(
        "min", [](const std::vector<double>& v) { return *std::min_element(v.begin(), v.end()); });
  };
  fast("image_fusion/semfuse/u8", ImageStateStorage::kUint8, true, true);
  fast("image_fusion/semfuse/u16", ImageStateStorage::kUint16, true, true);
  fast("image_fusion/semfuse/f32", ImageStateStorage::kFloat32, true, false);
  fast("image_fusion/semfuse/u8_labels_only", ImageStateStorage::kUint8, false, true);
  benchmark::RegisterBenchmark(
      "image_fusion/naive",
      [&scene](benchmark::State& s) { semfuse::fusion::bench_naive(s, scene); })
      ->Arg(1)
      ->ArgName("threads")
      ->UseRealTime()
      ->Unit(benchmark::kMillisecond);
  benchmark::RegisterBenchmark("image_fusion/limit/f32", semfuse::fusion::bench_limit<float>)
      ->Unit(benchmark::kMillisecond);
  benchmark::RegisterBenchmark("image_fusion/limit/u16",
                               semfuse::fusion::bench_limit<std::uint16_t>)
      ->Unit(benchmark::kMillisecond);
  benchmark::RegisterBenchmark("image_fusion/limit/u8", semfuse::fusion::bench_limit<std::uint8_t>)
      ->Unit(benchmark::kMillisecond);
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
