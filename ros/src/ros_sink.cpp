#include "ros_sink.hpp"

#include <diagnostic_msgs/DiagnosticArray.h>
#include <fmt/format.h>
#include <sensor_msgs/PointCloud2.h>
#include <visualization_msgs/MarkerArray.h>

#include "conversions.hpp"
#include "semfuse/core/voxel_key.hpp"
#include "semfuse/pipeline/sinks.hpp"
#include "topics.hpp"

namespace semfuse::ros1 {

namespace {

diagnostic_msgs::KeyValue kv(const std::string& key, double value) {
  diagnostic_msgs::KeyValue k;
  k.key = key;
  k.value = fmt::format("{:.6g}", value);
  return k;
}

diagnostic_msgs::DiagnosticStatus stage_status(const eval::StageTiming& s) {
  diagnostic_msgs::DiagnosticStatus d;
  d.name = "semfuse: " + s.name;
  d.hardware_id = "semfuse";
  d.level = s.failures > 0 ? diagnostic_msgs::DiagnosticStatus::ERROR
            : s.drops > 0  ? diagnostic_msgs::DiagnosticStatus::WARN
                           : diagnostic_msgs::DiagnosticStatus::OK;
  d.message = fmt::format("{:.1f} Hz, {:.1f} ms median, {} drops, {} failures, {:.0f} % CPU",
                          s.rate_hz, s.latency_ms_median, s.drops, s.failures, s.cpu_percent);
  d.values = {kv("rate_hz", s.rate_hz),
              kv("latency_ms_median", s.latency_ms_median),
              kv("latency_ms_p95", s.latency_ms_p95),
              kv("processed", static_cast<double>(s.processed)),
              kv("drops", static_cast<double>(s.drops)),
              kv("failures", static_cast<double>(s.failures)),
              kv("cpu_percent", s.cpu_percent),
              kv("cpu_ms_per_item", s.cpu_ms_per_item)};
  return d;
}

/// A box of the image as a line loop on the plane z = 1 m of the camera's optical frame, which
/// RViz draws inside the camera's frustum.
visualization_msgs::Marker box_marker(const Detection& d, const PinholeCamera& k,
                                      const Taxonomy& taxonomy) {
  visualization_msgs::Marker m;
  m.ns = d.label < taxonomy.size() ? taxonomy[d.label].name : "unknown";
  m.type = visualization_msgs::Marker::LINE_STRIP;
  m.action = visualization_msgs::Marker::ADD;
  m.pose.orientation.w = 1.0;
  m.scale.x = 0.005;
  const Rgb c = d.label < taxonomy.size() ? taxonomy[d.label].color : Rgb{255, 255, 255};
  m.color.r = c.r / 255.f;
  m.color.g = c.g / 255.f;
  m.color.b = c.b / 255.f;
  m.color.a = std::clamp(d.score, 0.2f, 1.f);
  const float us[] = {d.box.x0, d.box.x1, d.box.x1, d.box.x0, d.box.x0};
  const float vs[] = {d.box.y0, d.box.y0, d.box.y1, d.box.y1, d.box.y0};
  for (int i = 0; i < 5; ++i) {
    geometry_msgs::Point p;
    p.x = (us[i] - k.cx()) / k.fx();
    p.y = (vs[i] - k.cy()) / k.fy();
    p.z = 1.0;
    m.points.push_back(p);
  }
  return m;
}

}  // namespace

RosSink::RosSink(ros::NodeHandle& pnh, const NodeParams& params) : params_(params) {
  cloud_pub_ = pnh.advertise<sensor_msgs::PointCloud2>("semantic_cloud", 5);
  map_pub_ = pnh.advertise<sensor_msgs::PointCloud2>("map", 1, /*latch=*/true);
  diag_pub_ = pnh.advertise<diagnostic_msgs::DiagnosticArray>("/diagnostics", 10);
  const auto& rig = *params.calibration;
  cameras_.resize(rig.cameras.size());
  for (std::size_t k = 0; k < rig.cameras.size(); ++k) {
    const std::string& name = rig.cameras[k].name;
    if (params.cameras.count(name) == 0) continue;
    cameras_[k].labels = pnh.advertise<sensor_msgs::Image>(name + "/labels", 2);
    cameras_[k].overlay = pnh.advertise<sensor_msgs::Image>(name + "/overlay", 2);
    cameras_[k].detections =
        pnh.advertise<visualization_msgs::MarkerArray>(name + "/detections", 2);
  }
}

void RosSink::on_scan(const pipeline::FusedScan& scan) {
  sensor_msgs::PointCloud2 msg =
      semantic_cloud_to_msg(*scan.cloud, params_.taxonomy, params_.publish_probabilities);
  msg.header.stamp = to_ros_time(scan.scan->cloud.stamp);
  msg.header.frame_id = scan.scan->cloud.frame_id;
  cloud_pub_.publish(msg);
  ++clouds_;
}

void RosSink::on_frame(const pipeline::FusedFrame& frame) {
  if (frame.camera >= cameras_.size()) return;
  CameraPublishers& pubs = cameras_[frame.camera];
  const std::string optical = camera_frame(frame.calibration->cameras[frame.camera].name);
  const Stamp t = frame.frame->stamp;
  const pipeline::FrameImages images = pipeline::render_frame(frame, params_.taxonomy);
  if (!images.labels.empty()) {
    pubs.labels.publish(image_to_msg(images.labels, optical, t));
    pubs.overlay.publish(image_to_msg(images.overlay, optical, t));
  }
  publish_detections(frame, pubs);
}

void RosSink::publish_detections(const pipeline::FusedFrame& frame, CameraPublishers& pubs) {
  const std::vector<Detection>* boxes =
      frame.detections != nullptr ? frame.detections : frame.thermal_detections;
  if (boxes == nullptr || pubs.detections.getNumSubscribers() == 0) return;
  const auto& cam = frame.calibration->cameras[frame.camera];
  visualization_msgs::MarkerArray array;
  visualization_msgs::Marker clear;
  clear.action = visualization_msgs::Marker::DELETEALL;
  array.markers.push_back(clear);
  for (const Detection& d : *boxes) {
    visualization_msgs::Marker m = box_marker(d, cam.camera, params_.taxonomy);
    m.header.stamp = to_ros_time(frame.frame->stamp);
    m.header.frame_id = camera_frame(cam.name);
    m.id = static_cast<int>(array.markers.size());
    array.markers.push_back(m);
  }
  pubs.detections.publish(array);
}

void RosSink::on_map(const pipeline::MapUpdate& update) {
  if (update.changed == nullptr) return;
  last_map_stamp_ = update.stamp;
  for (const map::VoxelInfo& v : *update.changed) {
    voxels_[pack_voxel_key(v.index.x(), v.index.y(), v.index.z())] = v;
  }
  if (params_.map_rate_hz <= 0) return;
  const auto now = std::chrono::steady_clock::now();
  if (now - last_map_ < std::chrono::duration<double>(1.0 / params_.map_rate_hz)) return;
  last_map_ = now;
  publish_map(update.stamp);
}

void RosSink::publish_map(Stamp stamp) {
  SemanticCloud cloud;
  const std::size_t C = params_.taxonomy.size();
  cloud.points.resize(voxels_.size());
  cloud.probabilities.assign(voxels_.size(), C, 0.f);
  cloud.labels.resize(voxels_.size());
  std::size_t i = 0;
  for (const auto& [key, v] : voxels_) {
    cloud.points.x[i] = v.mean_W.x();
    cloud.points.y[i] = v.mean_W.y();
    cloud.points.z[i] = v.mean_W.z();
    std::copy_n(v.probabilities.begin(), std::min(C, v.probabilities.size()),
                cloud.probabilities.row(i));
    cloud.labels[i++] = v.label;
  }
  sensor_msgs::PointCloud2 msg = semantic_cloud_to_msg(cloud, params_.taxonomy, false);
  msg.header.stamp = to_ros_time(stamp);
  msg.header.frame_id = params_.world_frame;
  map_pub_.publish(msg);
}

void RosSink::on_stats(const pipeline::StageTable& table) {
  diagnostic_msgs::DiagnosticArray array;
  array.header.stamp = ros::Time::now();
  for (const eval::StageTiming& s : table.stages) array.status.push_back(stage_status(s));
  diag_pub_.publish(array);
}

void RosSink::on_finish(const pipeline::RunEnd& /*end*/) {
  // The rate limit may have held back the last updates: the latched map ends complete.
  if (!voxels_.empty()) publish_map(last_map_stamp_);
}

}  // namespace semfuse::ros1
