// Times the whole perception stage of a manifest, one OpenCV thread: LidarSegmenter (projection,
// normalisation, network, softmax, back-projection, taxonomy mapping) on KITTI-format scans and
// optionally writes the per-point taxonomy labels (uint8) for checking against Python;
// ImageSegmenter / Detector (preprocessing, network, softmax + resize / decode + NMS) on images.
// Build (after the release build): tools/train/build_tools.sh
// Usage: time_stage MANIFEST MODELS_ROOT REPEATS SCAN.bin|IMAGE.png ... [--labels-out DIR]
#include <time.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <memory>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include <opencv2/imgcodecs.hpp>
#include "semfuse/config/model_manifest.hpp"
#include "semfuse/io/kitti.hpp"
#include "semfuse/io/taxonomy_yaml.hpp"

#include "semfuse/perception/detector.hpp"
#include "semfuse/perception/image_segmenter.hpp"
#include "semfuse/perception/lidar_segmenter.hpp"

using namespace semfuse;

static double thread_cpu_ms() {
  timespec ts;
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return ts.tv_sec * 1e3 + ts.tv_nsec * 1e-6;
}

int main(int argc, char** argv) {
  if (argc < 5) {
    std::fprintf(stderr, "usage: %s MANIFEST MODELS_ROOT REPEATS SCAN.bin... [--labels-out DIR]\n",
                 argv[0]);
    return 2;
  }
  std::vector<std::string> scans;
  std::string labels_out;
  for (int i = 4; i < argc; ++i) {
    if (std::strcmp(argv[i], "--labels-out") == 0 && i + 1 < argc) {
      labels_out = argv[++i];
    } else {
      scans.push_back(argv[i]);
    }
  }
  const int repeats = std::atoi(argv[3]);
  cv::setNumThreads(1);
  const Taxonomy tax = io::default_taxonomy();
  const config::ModelManifest m = config::load_model_manifest(argv[1], argv[2], tax);
  std::vector<double> wall, cpu;
  const auto report = [&] {
    std::sort(wall.begin(), wall.end());
    std::sort(cpu.begin(), cpu.end());
    std::printf(
        "%s: %zu calls, stage wall ms median %.2f p90 %.2f | thread-CPU ms median %.2f p90 %.2f\n",
        m.name.c_str(), wall.size(), wall[wall.size() / 2], wall[wall.size() * 9 / 10],
        cpu[cpu.size() / 2], cpu[cpu.size() * 9 / 10]);
  };
  if (m.task != config::ModelTask::kLidarSegmentation) {
    std::unique_ptr<perception::ImageSegmenter> iseg;
    std::unique_ptr<perception::Detector> det;
    if (m.task == config::ModelTask::kImageSegmentation)
      iseg = std::make_unique<perception::ImageSegmenter>(m.image_segmenter);
    else
      det = std::make_unique<perception::Detector>(m.detector);
    for (const std::string& f : scans) {
      const cv::Mat img = cv::imread(f, cv::IMREAD_UNCHANGED);
      for (int r = 0; r < repeats; ++r) {
        const auto t0 = std::chrono::steady_clock::now();
        const double c0 = thread_cpu_ms();
        if (iseg)
          (void)iseg->segment(img);
        else
          (void)det->detect(img);
        cpu.push_back(thread_cpu_ms() - c0);
        wall.push_back(
            std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0)
                .count());
      }
    }
    report();
    return 0;
  }
  perception::LidarSegmenter seg(m.lidar_segmenter);
  for (std::size_t s = 0; s < scans.size(); ++s) {
    const PointCloud pc = io::read_kitti_velodyne(scans[s]);
    for (int r = 0; r < repeats; ++r) {
      const auto t0 = std::chrono::steady_clock::now();
      const double c0 = thread_cpu_ms();
      ClassProbabilities p = seg.segment(pc);
      cpu.push_back(thread_cpu_ms() - c0);
      wall.push_back(
          std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
      if (r == 0 && !labels_out.empty()) {
        std::vector<unsigned char> lab(p.rows());
        for (std::size_t i = 0; i < p.rows(); ++i) {
          const float* row = p.row(i);
          lab[i] = static_cast<unsigned char>(std::max_element(row, row + p.classes()) - row);
        }
        std::string name = scans[s].substr(scans[s].find_last_of('/') + 1);
        std::ofstream(labels_out + "/" + name + ".labels", std::ios::binary)
            .write(reinterpret_cast<const char*>(lab.data()),
                   static_cast<std::streamsize>(lab.size()));
      }
    }
  }
  report();
  return 0;
}
