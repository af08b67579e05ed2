#pragma once
/// semfuse_node's parameters: the pipeline config (the same YAML file, parser and validation as
/// `semfuse run --config`) plus what only a ROS front-end has: topics, frames, publication
/// rates. Read once at start-up into plain structs (ROS parameters stop at this file).

#include <ros/node_handle.h>

#include <map>
#include <memory>
#include <string>
#include <vector>

#include "message_buffer.hpp"
#include "semfuse/config/pipeline_config.hpp"
#include "semfuse/core/taxonomy.hpp"
#include "semfuse/data/sensor_data.hpp"

namespace semfuse::ros1 {

/// Topics of one camera (defaults: topics.hpp under the camera's namespace).
struct CameraTopics {
  std::string image, info, depth, labels_gt;
};

/// Everything the node is told.
struct NodeParams {
  config::PipelineConfig pipeline;  ///< from ~config (empty: the built-in defaults)
  Taxonomy taxonomy;
  std::shared_ptr<const data::RigCalibration> calibration;  ///< from ~calibration
  std::string lidar_topic;
  std::map<std::string, CameraTopics> cameras;  ///< the cameras in use, by name
  std::string odom_topic;  ///< nav_msgs/Odometry; empty: the trajectory comes from tf
  std::string world_frame, base_frame;
  double intensity_scale = 1.0;
  bool publish_probabilities = false;  ///< prob_<class> fields in the semantic cloud
  double map_rate_hz = 1.0;            ///< map cloud publications per second (0: at the end)
  double diagnostics_rate_hz = 1.0;
  MessageBufferConfig buffer;
};

/// Reads the private parameters of `pnh`; InputError names the parameter or the file at fault.
[[nodiscard]] NodeParams load_node_params(const ros::NodeHandle& pnh);

/// One line per setting that matters when something is not received (logged at start-up).
[[nodiscard]] std::vector<std::string> describe(const NodeParams& params);

}  // namespace semfuse::ros1
