// Fuzz target: a sequence folder's sequence.yaml, opened through io::SequenceReader with a fixed
// calibration (one LiDAR, one camera) and stamp lists.
#include "fuzz_support.hpp"
#include "semfuse/io/sequence.hpp"

namespace {

constexpr const char* kCalibrationYaml =
    "lidar:\n  model: fuzz\n  columns: 64\n  rate_hz: 10\n  min_range_m: 0.5\n"
    "  max_range_m: 50\n  beam_elevation_rad: [0.1, 0.0, -0.1]\n"
    "  T_B_S: {translation: [0, 0, 0], quaternion_xyzw: [0, 0, 0, 1]}\n"
    "cameras:\n  - name: rgb0\n    kind: rgb\n    width: 64\n    height: 48\n    fx: 50\n"
    "    fy: 50\n    cx: 32\n    cy: 24\n"
    "    T_B_S: {translation: [0, 0, 0], quaternion_xyzw: [0, 0, 0, 1]}\n";

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using semfuse::fuzz::write_input;
  write_input("seq/calibration.yaml", kCalibrationYaml);
  write_input("seq/lidar/stamps.csv", "index,stamp_ns\n0,100\n1,200\n");
  write_input("seq/rgb0/stamps.csv", "index,stamp_ns\n0,50\n");
  write_input("seq/poses_gt.csv",
              "stamp_ns,tx,ty,tz,qx,qy,qz,qw\n0,0,0,0,0,0,0,1\n300,1,0,0,0,0,0,1\n");
  write_input("seq/sequence.yaml", semfuse::fuzz::as_bytes(data, size));
  semfuse::fuzz::expect_only_input_errors([&] {
    const semfuse::io::SequenceReader r(semfuse::fuzz::scratch_dir() / "seq");
    (void)r.info().class_names.size();
  });
  return 0;
}
