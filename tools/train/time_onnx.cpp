// Times the forward pass of an ONNX model in OpenCV DNN (the back-end semfuse uses) on one thread.
// Build: g++ -O2 -std=c++17 tools/train/time_onnx.cpp -o build/time_onnx $(pkg-config --cflags
// --libs opencv4) Usage: time_onnx MODEL.onnx N C H W [repeats=30]  -> prints output shape and
// median / p90 ms.
#include <time.h>
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <opencv2/core.hpp>
#include <opencv2/dnn.hpp>
#include <vector>

static double thread_cpu_ms() {
  timespec ts;
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return ts.tv_sec * 1e3 + ts.tv_nsec * 1e-6;
}

int main(int argc, char** argv) {
  if (argc < 6) {
    std::fprintf(stderr, "usage: %s MODEL.onnx N C H W [repeats]\n", argv[0]);
    return 2;
  }
  cv::setNumThreads(1);
  cv::dnn::Net net = cv::dnn::readNet(argv[1]);
  net.setPreferableBackend(cv::dnn::DNN_BACKEND_OPENCV);
  net.setPreferableTarget(cv::dnn::DNN_TARGET_CPU);
  const int sizes[4] = {std::atoi(argv[2]), std::atoi(argv[3]), std::atoi(argv[4]),
                        std::atoi(argv[5])};
  const int repeats = argc > 6 ? std::atoi(argv[6]) : 30;
  cv::Mat blob(4, sizes, CV_32F);
  cv::randn(blob, 0.f, 1.f);
  std::vector<double> ms, cpu;
  cv::Mat out;
  for (int i = 0; i < repeats + 3; ++i) {
    const auto t0 = std::chrono::steady_clock::now();
    const double c0 = thread_cpu_ms();
    net.setInput(blob);
    out = net.forward();
    const double t =
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    const double c = thread_cpu_ms() - c0;
    if (i >= 3) {
      ms.push_back(t);
      cpu.push_back(c);
    }  // 3 warm-up calls
  }
  if (std::getenv("PROFILE")) {  // per-layer median over extra calls
    const double freq = cv::getTickFrequency() / 1000.0;
    std::vector<cv::String> names = net.getLayerNames();
    std::vector<std::vector<double>> per(names.size());
    for (int i = 0; i < repeats; ++i) {
      net.setInput(blob);
      out = net.forward();
      std::vector<double> t;
      net.getPerfProfile(t);
      for (size_t l = 0; l < t.size() && l < names.size(); ++l) per[l].push_back(t[l] / freq);
    }
    double total = 0;
    for (size_t l = 0; l < names.size(); ++l) {
      if (per[l].empty()) continue;
      std::sort(per[l].begin(), per[l].end());
      const double med = per[l][per[l].size() / 2];
      total += med;
      if (med > 0.2) std::printf("  %-44s %7.2f ms\n", names[l].c_str(), med);
    }
    std::printf("  sum of layer medians %.2f ms\n", total);
  }
  std::sort(ms.begin(), ms.end());
  std::sort(cpu.begin(), cpu.end());
  std::printf("output");
  for (int d = 0; d < out.dims; ++d) std::printf(" %d", out.size[d]);
  std::printf("\nforward ms: median %.2f  p10 %.2f  p90 %.2f  (%d calls, 1 thread)\n",
              ms[ms.size() / 2], ms[ms.size() / 10], ms[ms.size() * 9 / 10], repeats);
  std::printf("forward thread-CPU ms: median %.2f  p10 %.2f  p90 %.2f\n", cpu[cpu.size() / 2],
              cpu[cpu.size() / 10], cpu[cpu.size() * 9 / 10]);
  return 0;
}
