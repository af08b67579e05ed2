#pragma once
/// semfuse_node: subscribes to the LiDAR, the cameras and the trajectory (tf or Odometry),
/// converts each message into data::* (conversions.hpp), orders them (message_buffer.hpp) and
/// pushes them into one pipeline::Runtime; a RosSink publishes what the runtime delivers. It
/// schedules and fuses nothing itself. A time jump back finishes the runtime and starts a fresh
/// one (the map and every temporal filter start over). See docs/ros.md.

#include <nav_msgs/Odometry.h>
#include <ros/ros.h>
#include <sensor_msgs/CameraInfo.h>
#include <sensor_msgs/Image.h>
#include <sensor_msgs/PointCloud2.h>
#include <tf2_msgs/TFMessage.h>
#include <tf2_ros/buffer.h>
#include <tf2_ros/transform_listener.h>

#include <condition_variable>
#include <memory>
#include <mutex>
#include <optional>
#include <set>
#include <thread>
#include <vector>

#include "frame_assembler.hpp"
#include "message_buffer.hpp"
#include "node_params.hpp"
#include "ros_sink.hpp"
#include "semfuse/data/models.hpp"
#include "semfuse/pipeline/runtime.hpp"

namespace semfuse::ros1 {

class SemfuseNode {
 public:
  /// Reads the parameters, loads the models, subscribes; InputError for a bad configuration.
  SemfuseNode(ros::NodeHandle nh, ros::NodeHandle pnh);
  ~SemfuseNode();
  SemfuseNode(const SemfuseNode&) = delete;
  SemfuseNode& operator=(const SemfuseNode&) = delete;

  /// Pushes what the poses cover, finishes the runtime (its sinks publish the last results and
  /// the final map) and stops the worker.
  void finish();

 private:
  struct Camera {
    std::size_t index = 0;  ///< in the calibration
    std::string name;
    CameraTopics topics;
    std::unique_ptr<FrameAssembler> assembler;
    std::vector<ros::Subscriber> subscribers;
    bool info_checked = false;
  };
  /// A pose waiting to be pushed: from Odometry directly, from tf once it can be looked up.
  struct PendingPose {
    Stamp stamp = 0;
    std::optional<Pose> T_W_B;
  };

  void subscribe(ros::NodeHandle& nh);
  void subscribe_camera(ros::NodeHandle& nh, Camera& cam);
  void start_runtime();

  // Callbacks (spinner thread): convert and queue.
  void on_cloud(const sensor_msgs::PointCloud2::ConstPtr& msg);
  void on_image(Camera& cam, FramePart part, const sensor_msgs::Image::ConstPtr& msg);
  void on_camera_info(Camera& cam, const sensor_msgs::CameraInfo::ConstPtr& msg);
  void on_tf(const tf2_msgs::TFMessage::ConstPtr& msg);
  void on_odometry(const nav_msgs::Odometry::ConstPtr& msg);
  void queue(const std::string& stream, data::SourceMessage message, Stamp needs_poses_until);
  void queue_pose(Stamp stamp, std::optional<Pose> T_W_B);

  // Worker thread: poses and ordered messages into the runtime.
  void work();
  void drain(bool flush);
  std::vector<StampedPose> ready_poses_locked();
  void report_dropped(const Released& r);
  void report_stale_locked();
  void reset_locked(Stamp from, Stamp to);
  void restart_runtime(std::vector<data::SourceMessage> tail);

  NodeParams params_;
  data::PerceptionModels models_;
  std::unique_ptr<RosSink> sink_;
  std::unique_ptr<pipeline::Runtime> runtime_;

  tf2_ros::Buffer tf_buffer_;
  std::unique_ptr<tf2_ros::TransformListener> tf_listener_;
  ros::Subscriber cloud_sub_, tf_sub_, odom_sub_;
  std::vector<std::unique_ptr<Camera>> cameras_;

  std::mutex mutex_;  ///< guards everything below
  std::condition_variable wake_;
  MessageBuffer buffer_;
  std::vector<PendingPose> pending_poses_;  ///< stamp order
  std::optional<Stamp> last_pose_;          ///< newest pose pushed (or queued, for odometry)
  Stamp poses_until_ = 0;                   ///< the runtime has poses up to here
  std::size_t scans_ = 0;
  /// A time jump was seen: the worker pushes `epoch_tail_` (the old run's last messages),
  /// finishes the runtime and starts a fresh one before anything newer.
  bool reset_pending_ = false;
  std::vector<data::SourceMessage> epoch_tail_;
  bool stop_ = false, finished_ = false;
  std::thread worker_;
};

}  // namespace semfuse::ros1
