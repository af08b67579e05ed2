#pragma once
/// The simulator: a generated town, a UAV flight through it and the rig's sensors. Every frame is a
/// pure function of (config, seed, frame index), so frames can be rendered in any order, on any
/// thread, lazily — exactly like io::SequenceReader loads them from disk — and writing a sequence
/// twice gives byte-identical files.
///
/// Usage (in-process, what the pipeline does without a folder):
///   sim::Simulator sim(config, io::default_taxonomy());
///   for (std::size_t i = 0; i < sim.num_scans(); ++i) { data::LidarScan s = sim.render_scan(i);
///   ... } data::CameraFrame img = sim.render_image(sim.calibration().find_camera("rgb0").value(),
///   k);
/// To disk: sim::generate_sequence(sim, sink, options) (the `semfuse sim` command).

#include <array>
#include <atomic>
#include <cstdint>
#include <functional>
#include <memory>
#include <mutex>
#include <vector>

#include "semfuse/core/taxonomy.hpp"
#include "semfuse/core/trajectory.hpp"
#include "semfuse/data/sensor_data.hpp"
#include "semfuse/sim/config.hpp"
#include "semfuse/sim/ray_caster.hpp"
#include "semfuse/sim/scene.hpp"

namespace semfuse::sim {

namespace detail {
class NoiseTable;
}

/// Simulates a sequence. All render calls are const and thread-safe.
class Simulator {
 public:
  /// Validates the config, generates scene and flight, builds the ray-casting BVHs (≈ 0.3 s).
  Simulator(SimConfig config, Taxonomy taxonomy);
  ~Simulator();
  Simulator(const Simulator&) = delete;
  Simulator& operator=(const Simulator&) = delete;

  [[nodiscard]] const SimConfig& config() const { return config_; }
  [[nodiscard]] const Taxonomy& taxonomy() const { return taxonomy_; }
  [[nodiscard]] const Scene& scene() const { return scene_; }
  /// Ground-truth T_W_B(t), 200 Hz, covering every sensor time with 0.5 s to spare.
  [[nodiscard]] const Trajectory& trajectory() const { return trajectory_; }
  /// LiDAR model, T_B_L and every camera (names from the config: rgb0, rgb1, thermal).
  [[nodiscard]] const data::RigCalibration& calibration() const { return calibration_; }
  [[nodiscard]] const RayCaster& ray_caster() const { return *caster_; }

  /// Number of LiDAR sweeps and their start stamps.
  [[nodiscard]] std::size_t num_scans() const { return scan_stamps_.size(); }
  [[nodiscard]] const std::vector<Stamp>& scan_stamps() const { return scan_stamps_; }
  /// Number of cameras (= calibration().cameras.size()) and their frame stamps.
  [[nodiscard]] std::size_t num_cameras() const { return image_stamps_.size(); }
  [[nodiscard]] std::size_t num_images(std::size_t camera) const {
    return image_stamps_.at(camera).size();
  }
  [[nodiscard]] const std::vector<Stamp>& image_stamps(std::size_t camera) const {
    return image_stamps_.at(camera);
  }

  /// Sweep i: returns with per-point time offsets, motion-distorted by the platform motion, with
  /// range noise, dropouts and GT labels. Throws RangeError for i ≥ num_scans().
  [[nodiscard]] data::LidarScan render_scan(std::size_t i) const;
  /// Frame i of a camera: rgb (+ depth) or thermal (AGC 8-bit + raw 16-bit), GT labels and boxes.
  [[nodiscard]] data::CameraFrame render_image(std::size_t camera, std::size_t i) const;

 private:
  struct Worker;        // a ray-casting view plus scratch buffers, used by one call at a time
  struct CameraTables;  // per-pixel ray directions of a camera
  [[nodiscard]] std::unique_ptr<Worker> acquire() const;
  void release(std::unique_ptr<Worker> worker) const;

  SimConfig config_;
  Taxonomy taxonomy_;
  Scene scene_;
  Trajectory trajectory_;
  data::RigCalibration calibration_;
  std::unique_ptr<RayCaster> caster_;
  std::vector<Stamp> scan_stamps_;
  std::vector<std::vector<Stamp>> image_stamps_;
  std::vector<std::unique_ptr<CameraTables>> tables_;
  std::unique_ptr<detail::NoiseTable> noise_;  // texture lattice
  std::array<float, 1024> gamma_lut_{};        // linear [0, 1] → 8-bit, gamma ≈ 2
  std::vector<Eigen::Vector3f> beam_dirs_L_;   // column-major: [column * rings + ring]
  std::vector<int> box_class_of_label_;        // 256 entries: index into box classes or -1
  // Pool of workers (one top-level scene each), handed to concurrent render calls.
  mutable std::mutex pool_mutex_;
  mutable std::vector<std::unique_ptr<Worker>> free_workers_;
};

/// Progress of generate_sequence (called from worker threads, one call at a time).
struct GenerateProgress {
  std::size_t done = 0;  ///< frames finished (scans + images)
  std::size_t total = 0;
  double elapsed_s = 0;
};

/// Receives generated frames; called concurrently from worker threads (different frames).
class SequenceSink {
 public:
  virtual ~SequenceSink() = default;
  virtual void write_scan(const data::LidarScan& scan) = 0;
  virtual void write_image(std::size_t camera, const data::CameraFrame& image) = 0;
};

/// Options of generate_sequence.
struct GenerateOptions {
  int threads = 0;  ///< worker threads (0 = all hardware threads)
  std::function<void(const GenerateProgress&)> on_progress;
};

/// What generate_sequence produced.
struct GenerateResult {
  std::size_t scans = 0, images = 0;
  std::uint64_t lidar_points = 0;
  double seconds = 0;  ///< wall time
};

/// Renders every scan and image of the simulator in parallel and hands them to `sink`; builds the
/// The caller builds the GT voxel map from the scans it receives (eval::GtVoxelAccumulator).
/// Exceptions from the sink (e.g. disk full) stop it and propagate.
[[nodiscard]] GenerateResult generate_sequence(const Simulator& sim, SequenceSink& sink,
                                               const GenerateOptions& options = {});

}  // namespace semfuse::sim
