// Fuzz target: a sequence folder's calibration.yaml, opened through io::SequenceReader with a
// fixed, valid sequence.yaml and stamp lists (every camera the calibration names gets a stamp
// list, so that the reader goes on past the calibration).
#include <string>

#include "fuzz_support.hpp"
#include "semfuse/io/sequence.hpp"

namespace {

constexpr const char* kSequenceYaml =
    "format: semfuse-sequence\nversion: 1\nname: fuzz\nlidar: {scans: 1}\ncameras: []\n"
    "gt: {poses: false, voxel_map: false}\n";

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using semfuse::fuzz::write_input;
  write_input("seq/sequence.yaml", kSequenceYaml);
  write_input("seq/lidar/stamps.csv", "index,stamp_ns\n0,100\n");
  for (const char* cam : {"rgb0", "rgb1", "thermal", "cam"}) {
    write_input(std::string("seq/") + cam + "/stamps.csv", "index,stamp_ns\n0,50\n1,150\n");
  }
  write_input("seq/calibration.yaml", semfuse::fuzz::as_bytes(data, size));
  semfuse::fuzz::expect_only_input_errors([&] {
    const semfuse::io::SequenceReader r(semfuse::fuzz::scratch_dir() / "seq");
    for (std::size_t c = 0; c < r.num_cameras(); ++c) {
      Eigen::Vector2d uv;
      (void)r.calibration().cameras[c].camera.project(Eigen::Vector3d(0.5, -0.2, 4.0), &uv);
    }
  });
  return 0;
}
