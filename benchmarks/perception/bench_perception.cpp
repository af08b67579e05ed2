// ms per inference on ONE thread for every model the project ships or uses, at its native input
// (full stage call: preprocessing, network, decoding / back-projection), plus random-weight
// paper-size architectures (scripts/make_timing_models.py) for what this CPU can run at 10 Hz.
//
// Models come from ../shared/data (or $SEMFUSE_MODELS_ROOT); timing models from
// $SEMFUSE_TIMING_MODELS, else build/timing-models in the source tree. Missing ones are skipped
// with a note. Run: build/<preset>/bench_perception --benchmark_min_time=2

#include <benchmark/benchmark.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <memory>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "semfuse/config/model_manifest.hpp"
#include "semfuse/core/error.hpp"
#include "semfuse/io/taxonomy_yaml.hpp"
#include "semfuse/perception/bilinear_resize.hpp"
#include "semfuse/perception/detector.hpp"
#include "semfuse/perception/image_segmenter.hpp"
#include "semfuse/perception/inference_backend.hpp"
#include "semfuse/perception/lidar_segmenter.hpp"

namespace fs = std::filesystem;
using namespace semfuse;

namespace {

fs::path source_dir() { return SEMFUSE_SOURCE_DIR; }

fs::path timing_dir() {
  if (const char* e = std::getenv("SEMFUSE_TIMING_MODELS"); e && *e) return e;
  return source_dir() / "build" / "timing-models";
}

PointCloud read_kitti_bin(const fs::path& p) {
  std::ifstream in(p, std::ios::binary | std::ios::ate);
  const auto bytes = static_cast<std::size_t>(in.tellg());
  in.seekg(0);
  std::vector<float> buf(bytes / 4);
  in.read(reinterpret_cast<char*>(buf.data()), static_cast<std::streamsize>(bytes));
  PointCloud c;
  for (std::size_t i = 0; i + 3 < buf.size(); i += 4) {
    c.push_back(buf[i], buf[i + 1], buf[i + 2], buf[i + 3]);
  }
  return c;
}

void register_detector(const std::string& label, const fs::path& manifest, const fs::path& root,
                       const Taxonomy& tax, const cv::Mat& image) {
  auto m = config::load_model_manifest(manifest, root, tax);
  auto det = std::make_shared<perception::Detector>(m.detector);
  const cv::Mat img = image;
  benchmark::RegisterBenchmark(label.c_str(), [det, img](benchmark::State& state) {
    std::size_t n = 0;
    for (auto _ : state) {
      auto d = det->detect(img);
      n += d.size();
      benchmark::DoNotOptimize(d.data());
    }
    state.counters["detections"] =
        benchmark::Counter(static_cast<double>(n), benchmark::Counter::kAvgIterations);
  })->Unit(benchmark::kMillisecond);
}

void register_forward(const std::string& label, const fs::path& model, std::vector<int> shape) {
  perception::ModelFiles f;
  f.model = model;
  f.manifest = "<bench>";
  auto backend = std::make_shared<perception::InferenceBackend>(f);
  auto blob = std::make_shared<cv::Mat>(static_cast<int>(shape.size()), shape.data(), CV_32F);
  cv::randu(*blob, -1.0, 1.0);
  benchmark::RegisterBenchmark(label.c_str(), [backend, blob](benchmark::State& state) {
    for (auto _ : state) benchmark::DoNotOptimize(backend->forward(*blob).data());
  })->Unit(benchmark::kMillisecond);
}

}  // namespace

int main(int argc, char** argv) {
  // OpenCV's thread pool is process-wide: the benchmark front-end fixes it at 1 thread.
  cv::setNumThreads(1);
  const Taxonomy tax = io::default_taxonomy();
  const fs::path root = io::resolve_models_root();
  const fs::path models = source_dir() / "models";
  const fs::path kitti = root / "kitti_object_samples";
  if (fs::exists(kitti)) {
    const cv::Mat rgb = cv::imread((kitti / "image_2/000001.png").string());
    const cv::Mat thermal = cv::imread((root / "rgbt_roadscene_pairs/ir/FLIR_06570.jpg").string(),
                                       cv::IMREAD_UNCHANGED);
    for (const auto& [name, img, what] : std::vector<std::tuple<std::string, cv::Mat, std::string>>{
             {"yolo-fastest-1.1", rgb, "kitti"},
             {"yolo-fastest-1.1-xl", rgb, "kitti"},
             {"yolo-fastestv2", rgb, "kitti"},
             {"nanodet-m-320", rgb, "kitti"},
             {"nanodet-m-416", rgb, "kitti"},
             {"yolo-fastest-1.1-xl-thermal", thermal, "thermal"},
             {"yolo-fastest-1.1-body", thermal, "thermal"}}) {
      register_detector("detect/" + name + "/" + what + "_" + std::to_string(img.cols) + "x" +
                            std::to_string(img.rows),
                        models / (name + ".yaml"), root, tax, img);
    }
    // The native 320x320 input of the Darknet models (as in the paper's Table I comparison).
    {
      auto m = config::load_model_manifest(models / "yolo-fastest-1.1.yaml", root, tax);
      m.detector.adapt_input_to_aspect = false;
      m.detector.tile_wide_images = false;  // one 320×320 pass on the stretched frame
      m.detector.input.width = m.detector.input.height = 320;
      auto det = std::make_shared<perception::Detector>(m.detector);
      benchmark::RegisterBenchmark("detect/yolo-fastest-1.1/native_320x320",
                                   [det, rgb](benchmark::State& state) {
                                     for (auto _ : state)
                                       benchmark::DoNotOptimize(det->detect(rgb));
                                   })
          ->Unit(benchmark::kMillisecond);
    }
    {
      auto m = config::load_model_manifest(models / "enet-cityscapes.yaml", root, tax);
      auto seg = std::make_shared<perception::ImageSegmenter>(m.image_segmenter);
      benchmark::RegisterBenchmark("segment/enet-cityscapes/1024x512_kitti",
                                   [seg, rgb](benchmark::State& state) {
                                     for (auto _ : state)
                                       benchmark::DoNotOptimize(seg->segment(rgb));
                                   })
          ->Unit(benchmark::kMillisecond);
    }
    for (const char* name : {"espnet-p2q3-512x256", "espnet-p2q8-512x256"}) {
      auto m = config::load_model_manifest(models / (std::string(name) + ".yaml"), root, tax);
      auto seg = std::make_shared<perception::ImageSegmenter>(m.image_segmenter);
      benchmark::RegisterBenchmark(("segment/" + std::string(name) + "/kitti").c_str(),
                                   [seg, rgb](benchmark::State& state) {
                                     for (auto _ : state)
                                       benchmark::DoNotOptimize(seg->segment(rgb));
                                   })
          ->Unit(benchmark::kMillisecond);
    }
    // 3D-MiniNet-tiny, whole stage on a real HDL-64 scan (projection, 11-channel input, network,
    // kNN, mapping): the full turn and the camera-FoV export (generated by the build).
    auto scan = std::make_shared<PointCloud>(read_kitti_bin(kitti / "velodyne/000002.bin"));
    for (const char* name : {"mininet3d-tiny", "mininet3d-tiny-fov"}) {
      try {
        auto m = config::load_model_manifest(models / (std::string(name) + ".yaml"), root, tax);
        auto seg = std::make_shared<perception::LidarSegmenter>(m.lidar_segmenter);
        benchmark::RegisterBenchmark(("lidar/" + std::string(name) + "/kitti_scan").c_str(),
                                     [seg, scan](benchmark::State& state) {
                                       for (auto _ : state)
                                         benchmark::DoNotOptimize(seg->segment(*scan));
                                     })
            ->Unit(benchmark::kMillisecond);
      } catch (const InputError& e) {
        std::fprintf(stderr, "note: %s not benchmarked: %s\n", name, e.what());
      }
    }
  } else {
    std::fprintf(stderr, "note: %s not found, shipped-model benchmarks skipped\n",
                 kitti.string().c_str());
  }

  const fs::path t = timing_dir();
  if (fs::exists(t / "salsanext_64x512.onnx")) {
    register_forward("timing_random/salsanext/64x512_forward", t / "salsanext_64x512.onnx",
                     {1, 5, 64, 512});
    if (fs::exists(kitti)) {  // whole stage on a real HDL-64 scan: projection + net + kNN
      auto m = config::load_model_manifest(models / "salsanext-timing-random.yaml", t.parent_path(),
                                           tax);
      m.lidar_segmenter.projection =
          perception::projection_for_lidar(LidarModel::velodyne_hdl64(), 64, 512);
      auto seg = std::make_shared<perception::LidarSegmenter>(m.lidar_segmenter);
      auto scan = std::make_shared<PointCloud>(read_kitti_bin(kitti / "velodyne/000000.bin"));
      benchmark::RegisterBenchmark("timing_random/salsanext/64x512_stage_kitti_scan",
                                   [seg, scan](benchmark::State& state) {
                                     for (auto _ : state)
                                       benchmark::DoNotOptimize(seg->segment(*scan));
                                   })
          ->Unit(benchmark::kMillisecond);
    }
  }
  for (const auto& [file, label, shape] :
       std::vector<std::tuple<std::string, std::string, std::vector<int>>>{
           {"deeplabv3_mbv3_481x849.onnx", "deeplabv3_mbv3/481x849", {1, 3, 481, 849}},
           {"lraspp_mbv3_481x849.onnx", "lraspp_mbv3/481x849", {1, 3, 481, 849}},
           {"ssdlite_mbv3_480x848.onnx", "ssdlite_mbv3_head/480x848", {1, 3, 480, 848}}}) {
    if (fs::exists(t / file))
      register_forward("timing_random/" + label + "_forward", t / file, shape);
  }
  if (!fs::exists(t)) {
    std::fprintf(stderr,
                 "note: no timing models in %s (run /usr/bin/python3 scripts/make_timing_models.py "
                 "build/timing-models)\n",
                 t.string().c_str());
  }
  // The segmenter's probability resize (15 classes, network output 224x128 -> 424x240): semfuse's
  // own against cv::resize, into a destination reused between calls as the stage's is.
  {
    cv::Mat src(128, 224, CV_32FC(15));
    cv::randu(src, 0.0, 1.0);
    benchmark::RegisterBenchmark("resize/probabilities_15c_224x128_to_424x240/semfuse",
                                 [src](benchmark::State& state) {
                                   cv::Mat dst(240, 424, src.type());
                                   perception::BilinearResizeScratch rows;
                                   for (auto _ : state) {
                                     perception::resize_bilinear(src, dst, &rows);
                                     benchmark::DoNotOptimize(dst.data);
                                   }
                                 })
        ->Unit(benchmark::kMillisecond);
    benchmark::RegisterBenchmark("resize/probabilities_15c_224x128_to_424x240/cv_resize",
                                 [src](benchmark::State& state) {
                                   cv::Mat dst(240, 424, src.type());
                                   for (auto _ : state) {
                                     cv::resize(src, dst, dst.size(), 0, 0, cv::INTER_LINEAR);
                                     benchmark::DoNotOptimize(dst.data);
                                   }
                                 })
        ->Unit(benchmark::kMillisecond);
  }
  benchmark::Initialize(&argc, argv);
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
