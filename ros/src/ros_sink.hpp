#pragma once
/// The runtime's results as ROS topics (a pipeline::Sink, called on the runtime's sink thread):
/// the semantic cloud, per camera the fused labels, the overlay and the detections, the map as
/// a latched cloud of voxel means at a set rate, and the stage table as diagnostic_msgs.

#include <ros/node_handle.h>
#include <ros/publisher.h>

#include <atomic>
#include <chrono>
#include <cstdint>
#include <unordered_map>
#include <vector>

#include "node_params.hpp"
#include "semfuse/map/semantic_map.hpp"
#include "semfuse/pipeline/sink.hpp"

namespace semfuse::ros1 {

class RosSink final : public pipeline::Sink {
 public:
  /// Advertises the topics under `pnh` (~semantic_cloud, ~map, ~<camera>/{labels,overlay,
  /// detections}) and /diagnostics.
  RosSink(ros::NodeHandle& pnh, const NodeParams& params);

  void on_scan(const pipeline::FusedScan& scan) override;
  void on_frame(const pipeline::FusedFrame& frame) override;
  void on_map(const pipeline::MapUpdate& update) override;
  void on_stats(const pipeline::StageTable& table) override;
  void on_finish(const pipeline::RunEnd& end) override;

  [[nodiscard]] std::size_t clouds_published() const { return clouds_; }

 private:
  struct CameraPublishers {
    ros::Publisher labels, overlay, detections;
  };
  void publish_map(Stamp stamp);
  void publish_detections(const pipeline::FusedFrame& frame, CameraPublishers& pubs);

  const NodeParams& params_;
  ros::Publisher cloud_pub_, map_pub_, diag_pub_;
  std::vector<CameraPublishers> cameras_;  ///< by calibration index (unused cameras: empty)
  /// The map's voxels as last delivered (MapUpdate::changed), by voxel key.
  std::unordered_map<std::uint64_t, map::VoxelInfo> voxels_;
  std::chrono::steady_clock::time_point last_map_{};
  Stamp last_map_stamp_ = 0;
  std::atomic<std::size_t> clouds_{0};
};

}  // namespace semfuse::ros1
