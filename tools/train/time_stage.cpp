// Times the whole perception::LidarSegmenter stage (projection, normalisation, network, softmax,
// back-projection, taxonomy mapping) of a manifest on KITTI-format scans, one OpenCV thread,
// and optionally writes the per-point taxonomy labels (uint8) for checking against Python.
// Build (after the release build): tools/train/build_tools.sh
// Usage: time_stage MANIFEST MODELS_ROOT REPEATS SCAN.bin [SCAN.bin ...] [--labels-out DIR]
#include <time.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "semfuse/io/kitti.hpp"
#include "semfuse/io/model_manifest.hpp"
#include "semfuse/io/taxonomy_yaml.hpp"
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
  const io::ModelManifest m = io::load_model_manifest(argv[1], argv[2], tax);
  perception::LidarSegmenter seg(m.lidar_segmenter);
  std::vector<double> wall, cpu;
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
            .write(reinterpret_cast<const char*>(lab.data()), static_cast<std::streamsize>(lab.size()));
      }
    }
  }
  std::sort(wall.begin(), wall.end());
  std::sort(cpu.begin(), cpu.end());
  std::printf("%s: %zu calls, stage wall ms median %.2f p90 %.2f | thread-CPU ms median %.2f p90 %.2f\n",
              m.name.c_str(), wall.size(), wall[wall.size() / 2], wall[wall.size() * 9 / 10],
              cpu[cpu.size() / 2], cpu[cpu.size() * 9 / 10]);
  return 0;
}
