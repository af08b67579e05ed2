#pragma once
/// The viewer's sink: takes fused frames, map updates, scans and stage tables from the runtime's
/// sink thread and hands them to a worker thread that renders and encodes them into a
/// ViewerState. The sink thread only copies what it needs into bounded slots (the latest frame
/// of each camera, the latest scan, the latest stage table; changed voxels merged by key), so a
/// slow viewer, or a slow or closed browser, never slows or stalls the pipeline: what the worker
/// could not take in time is replaced and counted (ViewerCounters).

#include <condition_variable>
#include <cstdint>
#include <mutex>
#include <optional>
#include <thread>
#include <unordered_map>
#include <vector>

#include "semfuse/pipeline/sink.hpp"
#include "semfuse/viewer/viewer_state.hpp"

namespace semfuse::viewer {

/// How the sink encodes what it shows.
struct ViewerSinkOptions {
  int jpeg_quality = 80;                ///< overlays are sent as JPEG (0–100)
  std::size_t max_scan_points = 30000;  ///< the current scan is subsampled to at most this
};

/// The conversion of the map's voxel record to what the viewer draws.
[[nodiscard]] VoxelSample to_sample(const map::VoxelInfo& voxel);
/// Every non-empty voxel of a map (the infinite horizon when kept, else the window).
[[nodiscard]] std::vector<VoxelSample> map_samples(const map::SemanticMap& map);

class ViewerSink final : public pipeline::Sink {
 public:
  /// `state` is borrowed and must outlive the sink.
  explicit ViewerSink(ViewerState& state, ViewerSinkOptions options = {});
  ~ViewerSink() override;
  ViewerSink(const ViewerSink&) = delete;
  ViewerSink& operator=(const ViewerSink&) = delete;

  void on_scan(const pipeline::FusedScan& scan) override;
  void on_frame(const pipeline::FusedFrame& frame) override;
  void on_map(const pipeline::MapUpdate& update) override;
  void on_stats(const pipeline::StageTable& table) override;
  void on_finish(const pipeline::RunEnd& end) override;

  /// Blocks until the worker has put everything received so far into the state.
  void flush();
  [[nodiscard]] ViewerCounters counters() const;

 private:
  /// A frame as the sink copies it (the image buffer is shared, not copied).
  struct FrameJob {
    std::size_t camera = 0;
    std::string camera_name, id;
    cv::Mat image;
    std::vector<Label> labels;
    int width = 0, height = 0;
    std::optional<std::vector<Detection>> detections;
  };
  /// What the worker takes in one go.
  struct Batch {
    std::vector<std::optional<FrameJob>> frames;
    std::optional<ScanSample> scan;
    std::vector<VoxelSample> voxels;
    std::optional<std::vector<VoxelSample>> final_map;
    std::vector<Eigen::Vector3f> positions;
    std::optional<pipeline::StageTable> stats;
    bool finished = false;
  };
  void run_worker();
  void apply(Batch& batch);
  [[nodiscard]] bool pending_locked() const;

  ViewerState& state_;
  const ViewerSinkOptions options_;

  mutable std::mutex mutex_;
  std::condition_variable wake_, idle_;
  Batch pending_;
  std::unordered_map<std::uint64_t, VoxelSample> pending_voxels_;  ///< by voxel key
  ViewerCounters counters_;
  bool busy_ = false, stop_ = false;
  std::thread worker_;
};

}  // namespace semfuse::viewer
