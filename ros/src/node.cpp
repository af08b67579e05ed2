#include "node.hpp"

#include <fmt/format.h>
#include <sensor_msgs/image_encodings.h>

#include <chrono>

#include "conversions.hpp"
#include "perception_setup.hpp"
#include "semfuse/core/error.hpp"

namespace semfuse::ros1 {

namespace {

namespace enc = sensor_msgs::image_encodings;

constexpr double kThrottleS = 5.0;   ///< one warning / error of a kind per this many seconds
constexpr std::size_t kQueue = 100;  ///< subscriber queues: a bag played fast must not drop

std::string seconds(Stamp t) { return fmt::format("{:.3f} s", to_seconds(t)); }

pipeline::RuntimeOptions runtime_options(const NodeParams& p) {
  pipeline::RuntimeOptions o;
  o.map_updates = p.pipeline.modules.map;  // the sink keeps the map's voxels for ~map
  o.stats_interval_s = 1.0 / p.diagnostics_rate_hz;
  return o;
}

}  // namespace

SemfuseNode::SemfuseNode(ros::NodeHandle nh, ros::NodeHandle pnh)
    : params_(load_node_params(pnh)), tf_buffer_(ros::Duration(30.0)), buffer_(params_.buffer) {
  for (const std::string& line : describe(params_)) ROS_INFO("semfuse: %s", line.c_str());
  if (params_.pipeline.perception == config::PerceptionKind::kSimulated &&
      (params_.pipeline.modules.rgb_detection || params_.pipeline.modules.thermal_detection)) {
    // The simulated detectors draw from GT boxes, which no bag carries.
    ROS_WARN("semfuse: simulated perception: RGB / thermal detection off (no GT boxes on topics)");
    params_.pipeline.modules.rgb_detection = params_.pipeline.modules.thermal_detection = false;
  }
  models_ = app::make_perception_models(params_.pipeline, params_.taxonomy, 0);
  ROS_INFO("semfuse: perception: %s", models_.description.c_str());
  sink_ = std::make_unique<RosSink>(pnh, params_);
  start_runtime();
  buffer_.add_stream("lidar");
  for (const auto& cam : params_.calibration->cameras) {
    if (params_.cameras.count(cam.name) > 0) buffer_.add_stream(cam.name);
  }
  subscribe(nh);
  worker_ = std::thread([this] { work(); });
}

SemfuseNode::~SemfuseNode() {
  try {
    finish();
  } catch (const std::exception& e) {
    ROS_ERROR("semfuse: while finishing: %s", e.what());
  }
}

void SemfuseNode::start_runtime() {
  runtime_ = std::make_unique<pipeline::Runtime>(params_.pipeline, params_.taxonomy, models_,
                                                 runtime_options(params_));
  runtime_->add_sink(*sink_);
  runtime_->start(params_.calibration);
}

void SemfuseNode::subscribe(ros::NodeHandle& nh) {
  cloud_sub_ = nh.subscribe(params_.lidar_topic, kQueue, &SemfuseNode::on_cloud, this);
  if (params_.odom_topic.empty()) {
    tf_listener_ = std::make_unique<tf2_ros::TransformListener>(tf_buffer_, nh);
    tf_sub_ = nh.subscribe("/tf", 1000, &SemfuseNode::on_tf, this);
  } else {
    odom_sub_ = nh.subscribe(params_.odom_topic, 1000, &SemfuseNode::on_odometry, this);
  }
  const auto& rig = *params_.calibration;
  for (std::size_t k = 0; k < rig.cameras.size(); ++k) {
    const auto it = params_.cameras.find(rig.cameras[k].name);
    if (it == params_.cameras.end()) continue;
    auto cam = std::make_unique<Camera>();
    cam->index = k;
    cam->name = it->first;
    cam->topics = it->second;
    cam->assembler = std::make_unique<FrameAssembler>(cam->name, !cam->topics.depth.empty(),
                                                      !cam->topics.labels_gt.empty());
    subscribe_camera(nh, *cam);
    cameras_.push_back(std::move(cam));
  }
}

void SemfuseNode::subscribe_camera(ros::NodeHandle& nh, Camera& cam) {
  const auto part = [&](const std::string& topic, FramePart p) {
    if (topic.empty()) return;
    const boost::function<void(const sensor_msgs::Image::ConstPtr&)> cb =
        [this, &cam, p](const sensor_msgs::Image::ConstPtr& m) { on_image(cam, p, m); };
    cam.subscribers.push_back(nh.subscribe<sensor_msgs::Image>(topic, kQueue, cb));
  };
  part(cam.topics.image, FramePart::kImage);
  part(cam.topics.depth, FramePart::kDepth);
  part(cam.topics.labels_gt, FramePart::kLabels);
  const boost::function<void(const sensor_msgs::CameraInfo::ConstPtr&)> info =
      [this, &cam](const sensor_msgs::CameraInfo::ConstPtr& m) { on_camera_info(cam, m); };
  cam.subscribers.push_back(nh.subscribe<sensor_msgs::CameraInfo>(cam.topics.info, 10, info));
}

// ------------------------------------------------------------------------------- callbacks

void SemfuseNode::on_cloud(const sensor_msgs::PointCloud2::ConstPtr& msg) {
  CloudReadOptions o;
  o.topic = cloud_sub_.getTopic();
  o.intensity_scale = params_.intensity_scale;
  o.require_time = params_.pipeline.cloud_fusion.motion_compensation;
  try {
    auto scan = std::make_shared<data::LidarScan>(scan_from_msg(*msg, o));
    data::SourceMessage m;
    m.stamp = scan->cloud.stamp;
    m.scan = scan;
    // Deskewing needs the poses over the sweep, fusion those of images up to the tolerance.
    const Stamp needs = m.stamp + params_.calibration->lidar.sweep_duration_ns() +
                        from_seconds(params_.pipeline.runtime.image_tolerance_s);
    std::lock_guard lock(mutex_);
    scan->index = scans_++;
    queue("lidar", std::move(m), needs);
  } catch (const Error& e) {
    ROS_ERROR_THROTTLE(kThrottleS, "semfuse: scan skipped: %s", e.what());
  }
}

void SemfuseNode::on_image(Camera& cam, FramePart part, const sensor_msgs::Image::ConstPtr& msg) {
  const bool thermal = params_.calibration->cameras[cam.index].kind == SensorKind::kThermal;
  const std::string encoding = part == FramePart::kDepth    ? enc::MONO16
                               : part == FramePart::kLabels ? enc::MONO8
                               : thermal                    ? enc::MONO8
                                                            : enc::BGR8;
  try {
    cv::Mat image = image_from_msg(*msg, encoding, msg->header.frame_id + " (" + cam.name + ")");
    const Stamp t = from_ros_time(msg->header.stamp);
    std::lock_guard lock(mutex_);
    for (AssembledFrame& f : cam.assembler->add(part, t, std::move(image))) {
      for (const FramePart missing : f.missing) {
        ROS_WARN_THROTTLE(kThrottleS,
                          "semfuse: camera %s: no %s for the frame at %s; using it "
                          "without",
                          cam.name.c_str(), part_name(missing), seconds(f.frame->stamp).c_str());
      }
      data::SourceMessage m;
      m.stamp = f.frame->stamp;
      m.image = std::move(f.frame);
      queue(cam.name, std::move(m),
            m.stamp + from_seconds(params_.pipeline.runtime.image_tolerance_s));
    }
  } catch (const Error& e) {
    ROS_ERROR_THROTTLE(kThrottleS, "semfuse: camera %s: %s skipped: %s", cam.name.c_str(),
                       part_name(part), e.what());
  }
}

void SemfuseNode::on_camera_info(Camera& cam, const sensor_msgs::CameraInfo::ConstPtr& msg) {
  if (cam.info_checked) return;
  cam.info_checked = true;
  const std::string diff = camera_info_mismatch(*msg, params_.calibration->cameras[cam.index]);
  if (!diff.empty()) {
    ROS_WARN(
        "semfuse: camera %s: CameraInfo on %s disagrees with ~calibration (%s); the "
        "calibration is used",
        cam.name.c_str(), cam.topics.info.c_str(), diff.c_str());
  }
}

void SemfuseNode::on_tf(const tf2_msgs::TFMessage::ConstPtr& msg) {
  for (const auto& t : msg->transforms) queue_pose(from_ros_time(t.header.stamp), std::nullopt);
}

void SemfuseNode::on_odometry(const nav_msgs::Odometry::ConstPtr& msg) {
  try {
    queue_pose(from_ros_time(msg->header.stamp), from_pose_msg(msg->pose.pose));
  } catch (const std::exception& e) {
    ROS_ERROR_THROTTLE(kThrottleS, "semfuse: Odometry on %s at %s skipped: %s",
                       params_.odom_topic.c_str(),
                       seconds(from_ros_time(msg->header.stamp)).c_str(), e.what());
  }
}

void SemfuseNode::queue(const std::string& stream, data::SourceMessage message, Stamp needs) {
  const Stamp t = message.stamp;
  // A copy (shared pointers): after a time jump the message starts the new run.
  switch (buffer_.add(stream, message, needs)) {
    case AddResult::kQueued:
      break;
    case AddResult::kLate:
      ROS_WARN_THROTTLE(kThrottleS,
                        "semfuse: %s message at %s came after newer ones were processed: dropped",
                        stream.c_str(), seconds(t).c_str());
      break;
    case AddResult::kTimeJump:
      reset_locked(buffer_.newest(), t);
      (void)buffer_.add(stream, std::move(message), needs);
      break;
  }
  wake_.notify_one();
}

void SemfuseNode::queue_pose(Stamp stamp, std::optional<Pose> T_W_B) {
  std::lock_guard lock(mutex_);
  if (last_pose_ && stamp < *last_pose_ - from_seconds(params_.buffer.jump_back_s)) {
    reset_locked(*last_pose_, stamp);
  }
  if (last_pose_ && stamp <= *last_pose_) return;  // tf repeats stamps; poses must increase
  last_pose_ = stamp;
  pending_poses_.push_back({stamp, T_W_B});
  wake_.notify_one();
}

}  // namespace semfuse::ros1

namespace semfuse::ros1 {

// ------------------------------------------------------------------------------- worker

void SemfuseNode::work() {
  while (true) {
    {
      std::unique_lock lock(mutex_);
      // Also wakes up on its own: streams go stale and messages time out without new input.
      wake_.wait_for(lock, std::chrono::milliseconds(50));
      if (stop_) return;
    }
    try {
      drain(false);
    } catch (const std::exception& e) {
      ROS_ERROR_THROTTLE(kThrottleS, "semfuse: %s", e.what());
    }
  }
}

void SemfuseNode::drain(bool flush) {
  std::vector<StampedPose> poses;
  Released released;
  std::vector<data::SourceMessage> tail;
  bool restart = false;
  {
    std::lock_guard lock(mutex_);
    if (reset_pending_) {
      restart = true;
      reset_pending_ = false;
      tail = std::move(epoch_tail_);
      epoch_tail_.clear();
    }
  }
  if (restart) restart_runtime(std::move(tail));
  {
    std::lock_guard lock(mutex_);
    poses = ready_poses_locked();
    released = flush ? buffer_.flush(poses_until_) : buffer_.release(poses_until_);
    report_stale_locked();
  }
  report_dropped(released);
  for (const StampedPose& p : poses) runtime_->push_pose(p.stamp, p.T_W_B);
  for (const data::SourceMessage& m : released.messages) runtime_->push(m);
}

std::vector<StampedPose> SemfuseNode::ready_poses_locked() {
  std::vector<StampedPose> out;
  std::size_t used = 0;
  const Stamp newest = pending_poses_.empty() ? 0 : pending_poses_.back().stamp;
  for (; used < pending_poses_.size(); ++used) {
    const PendingPose& p = pending_poses_[used];
    if (p.T_W_B) {
      out.push_back({p.stamp, *p.T_W_B});
      continue;
    }
    const ros::Time t = to_ros_time(p.stamp);
    if (tf_buffer_.canTransform(params_.world_frame, params_.base_frame, t)) {
      const auto T = tf_buffer_.lookupTransform(params_.world_frame, params_.base_frame, t);
      out.push_back({p.stamp, from_transform(T.transform)});
      continue;
    }
    // A stamp tf will not resolve any more (other frames' transforms): skip it; a newer one
    // that tf may still resolve (the listener has not stored it yet): wait.
    if (newest - p.stamp < from_seconds(0.5)) break;
  }
  pending_poses_.erase(pending_poses_.begin(), pending_poses_.begin() + used);
  if (!out.empty()) poses_until_ = out.back().stamp;
  return out;
}

void SemfuseNode::report_dropped(const Released& r) {
  if (r.dropped_without_pose == 0) return;
  if (params_.odom_topic.empty()) {
    std::string why;
    tf_buffer_.canTransform(params_.world_frame, params_.base_frame, to_ros_time(r.first_uncovered),
                            &why);
    ROS_ERROR_THROTTLE(kThrottleS,
                       "semfuse: no transform %s -> %s at %s (%s); tf knows the frames: %s. "
                       "%zu message(s) waited %.1f s for it and were dropped",
                       params_.world_frame.c_str(), params_.base_frame.c_str(),
                       seconds(r.first_uncovered).c_str(), why.empty() ? "no data" : why.c_str(),
                       tf_buffer_.allFramesAsString().c_str(), r.dropped_without_pose,
                       params_.buffer.max_wait_s);
  } else {
    ROS_ERROR_THROTTLE(kThrottleS,
                       "semfuse: no Odometry on %s up to %s (poses until %s); %zu message(s) "
                       "dropped",
                       params_.odom_topic.c_str(), seconds(r.first_uncovered).c_str(),
                       seconds(poses_until_).c_str(), r.dropped_without_pose);
  }
}

void SemfuseNode::report_stale_locked() {
  for (const std::string& s : buffer_.stale_streams()) {
    const bool lidar = s == "lidar";
    ROS_WARN_THROTTLE(kThrottleS, "semfuse: no %s data for %.1f s (%s): %s", s.c_str(),
                      params_.buffer.stale_after_s,
                      lidar ? params_.lidar_topic.c_str() : params_.cameras.at(s).image.c_str(),
                      lidar ? "no semantic clouds until it is back" : "fusing without this camera");
  }
}

void SemfuseNode::reset_locked(Stamp from, Stamp to) {
  ROS_WARN(
      "semfuse: time jumped back from %s to %s (bag loop or /clock reset): the map, the "
      "temporal filters and the trajectory start over",
      seconds(from).c_str(), seconds(to).c_str());
  Released tail = buffer_.flush(poses_until_);
  for (auto& m : tail.messages) epoch_tail_.push_back(std::move(m));
  buffer_.clear();
  pending_poses_.clear();
  for (auto& cam : cameras_) cam->assembler->clear();
  last_pose_.reset();
  poses_until_ = 0;
  tf_buffer_.clear();
  reset_pending_ = true;
}

void SemfuseNode::restart_runtime(std::vector<data::SourceMessage> tail) {
  for (const data::SourceMessage& m : tail) runtime_->push(m);
  const pipeline::RuntimeTotals totals = runtime_->finish();
  ROS_INFO("semfuse: run finished after %zu scans, %zu images; starting afresh", totals.scans,
           totals.images);
  start_runtime();
}

void SemfuseNode::finish() {
  {
    std::lock_guard lock(mutex_);
    if (finished_) return;
    finished_ = stop_ = true;
  }
  wake_.notify_all();
  if (worker_.joinable()) worker_.join();
  drain(true);
  const pipeline::RuntimeTotals totals = runtime_->finish();
  ROS_INFO("semfuse: %zu scans, %zu images processed, %zu semantic clouds published", totals.scans,
           totals.images, sink_->clouds_published());
  for (const std::string& w : totals.warnings) ROS_WARN("semfuse: %s", w.c_str());
}

}  // namespace semfuse::ros1
