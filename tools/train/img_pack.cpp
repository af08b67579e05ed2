// Packs PNG frames of a simulated sequence into one raw uint8 file for tools/train (Python has no
// PNG decoder here): each file is read with OpenCV (8-bit, as stored), resized to W x H
// (area for images, nearest for label masks) and appended in row-major HxWxC order.
// Build: g++ -O2 -std=c++17 tools/train/img_pack.cpp -o build/img_pack $(pkg-config --cflags --libs
// opencv4) Usage: img_pack OUT.u8 W H area|nearest FILE...
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

int main(int argc, char** argv) {
  if (argc < 6) {
    std::fprintf(stderr, "usage: %s OUT.u8 W H area|nearest FILE...\n", argv[0]);
    return 2;
  }
  const int w = std::atoi(argv[2]), h = std::atoi(argv[3]);
  const int interp = std::strcmp(argv[4], "nearest") == 0 ? cv::INTER_NEAREST : cv::INTER_AREA;
  std::ofstream out(argv[1], std::ios::binary);
  int channels = -1;
  for (int i = 5; i < argc; ++i) {
    cv::Mat m = cv::imread(argv[i], cv::IMREAD_UNCHANGED);
    if (m.empty() || m.depth() != CV_8U) {
      std::fprintf(stderr, "%s: not an 8-bit image\n", argv[i]);
      return 1;
    }
    if (channels < 0) channels = m.channels();
    if (m.channels() != channels) {
      std::fprintf(stderr, "%s: %d channels, expected %d\n", argv[i], m.channels(), channels);
      return 1;
    }
    cv::Mat r;
    cv::resize(m, r, cv::Size(w, h), 0, 0, interp);
    if (!r.isContinuous()) r = r.clone();
    out.write(reinterpret_cast<const char*>(r.data),
              static_cast<std::streamsize>(r.total() * r.elemSize()));
  }
  std::printf("%d %d %d %d\n", argc - 5, h, w, channels);
  return out.good() ? 0 : 1;
}
