#include "bag_export.hpp"

#include <fmt/format.h>
#include <nav_msgs/Odometry.h>
#include <rosbag/bag.h>
#include <tf2_msgs/TFMessage.h>
#include <algorithm>

#include <boost/make_shared.hpp>
#include <limits>
#include <system_error>

#include "conversions.hpp"
#include "semfuse/core/error.hpp"
#include "topics.hpp"

namespace semfuse::ros1 {

namespace fs = std::filesystem;

namespace {

boost::shared_ptr<ros::M_string> latched_header(const char* type, const char* md5sum,
                                                const char* definition);

/// A bag being written: removes its temporary file unless commit() renamed it into place.
class BagFile {
 public:
  BagFile(fs::path out, bool lz4) : out_(std::move(out)), tmp_(out_.string() + ".tmp") {
    if (out_.has_parent_path()) fs::create_directories(out_.parent_path());
    try {
      bag_.open(tmp_.string(), rosbag::bagmode::Write);
    } catch (const rosbag::BagException& e) {
      throw Error(fmt::format("cannot write {}: {}", tmp_.string(), e.what()));
    }
    bag_.setCompression(lz4 ? rosbag::compression::LZ4 : rosbag::compression::Uncompressed);
  }
  ~BagFile() {
    if (bag_.isOpen()) bag_.close();
    std::error_code ec;
    if (!committed_) fs::remove(tmp_, ec);
  }
  BagFile(const BagFile&) = delete;
  BagFile& operator=(const BagFile&) = delete;

  template <typename M>
  void write(const std::string& topic, Stamp stamp, const M& msg) {
    bag_.write(topic, record_time(stamp), msg);
  }
  /// A latched topic (rosbag play re-publishes it latched, as /tf_static must be).
  template <typename M>
  void write_latched(const std::string& topic, Stamp stamp, const M& msg) {
    // A connection header given to rosbag replaces the one it would make: it needs the type.
    namespace mt = ros::message_traits;
    bag_.write(topic, record_time(stamp), msg,
               latched_header(mt::datatype<M>(), mt::md5sum<M>(), mt::definition<M>()));
  }
  /// A bag's record times must be >= ros::TIME_MIN (1 ns): data without clock times (KITTI object
  /// frames, a times.txt starting at 0) has its first record at 1 ns; message stamps stay as given.
  static ros::Time record_time(Stamp stamp) { return to_ros_time(std::max<Stamp>(stamp, 1)); }

  void commit() {
    bag_.close();
    fs::rename(tmp_, out_);
    committed_ = true;
  }

 private:
  fs::path out_, tmp_;
  rosbag::Bag bag_;
  bool committed_ = false;
};

// GCC 12 at -O3 reports a false -Wrestrict in the inlined std::string assignments below (GCC
// PR 105329); out of line and with the warning off for this function.
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wrestrict"
[[gnu::noinline]] boost::shared_ptr<ros::M_string> latched_header(const char* type,
                                                                  const char* md5sum,
                                                                  const char* definition) {
  auto header = boost::make_shared<ros::M_string>();
  (*header)["type"] = type;
  (*header)["md5sum"] = md5sum;
  (*header)["message_definition"] = definition;
  (*header)["latching"] = "1";
  (*header)["callerid"] = "/semfuse_export_bag";
  return header;
}
#pragma GCC diagnostic pop

geometry_msgs::TransformStamped stamped(const Pose& T_parent_child, const std::string& parent,
                                        const std::string& child, Stamp stamp) {
  geometry_msgs::TransformStamped t;
  t.header.stamp = to_ros_time(stamp);
  t.header.frame_id = parent;
  t.child_frame_id = child;
  t.transform = to_transform(T_parent_child);
  return t;
}

void write_static_tf(BagFile& bag, const data::RigCalibration& rig, Stamp stamp) {
  tf2_msgs::TFMessage tf;
  tf.transforms.push_back(stamped(rig.T_B_L, kBaseFrame, kLidarFrame, stamp));
  for (const auto& c : rig.cameras) {
    tf.transforms.push_back(stamped(c.T_B_C, kBaseFrame, camera_frame(c.name), stamp));
  }
  bag.write_latched("/tf_static", stamp, tf);
}

/// Every trajectory pose within [first, last] (plus one on each side, for interpolation).
std::size_t write_trajectory(BagFile& bag, const Trajectory& trajectory, Stamp first, Stamp last) {
  std::size_t n = 0;
  const auto& poses = trajectory.poses();
  for (std::size_t i = 0; i < poses.size(); ++i) {
    const bool before = i + 1 < poses.size() && poses[i + 1].stamp < first;
    const bool after = i > 0 && poses[i - 1].stamp > last;
    if (before || after || poses[i].stamp <= 0) continue;
    tf2_msgs::TFMessage tf;
    tf.transforms.push_back(stamped(poses[i].T_W_B, kWorldFrame, kBaseFrame, poses[i].stamp));
    bag.write("/tf", poses[i].stamp, tf);
    // The same pose as nav_msgs/Odometry, as odometry drivers and SLAM publish it (the node's
    // ~odom_topic); no twist or covariance is known here.
    nav_msgs::Odometry odom;
    odom.header = tf.transforms[0].header;
    odom.child_frame_id = kBaseFrame;
    odom.pose.pose = to_pose_msg(poses[i].T_W_B);
    bag.write(kOdomTopic, poses[i].stamp, odom);
    ++n;
  }
  return n;
}

void write_image(BagFile& bag, const data::CameraFrame& f, const data::CameraCalibration& cam,
                 const BagExportOptions& o) {
  const bool thermal = cam.kind == SensorKind::kThermal;
  const std::string frame = camera_frame(cam.name);
  const std::string ns = camera_namespace(cam.name);
  bag.write(thermal ? thermal_topic(ns) : color_topic(ns), f.stamp,
            image_to_msg(f.image, frame, f.stamp));
  bag.write(camera_info_topic(ns, thermal), f.stamp, camera_info_msg(cam, frame, f.stamp));
  if (!f.depth_mm.empty()) {
    bag.write(depth_topic(ns), f.stamp, image_to_msg(f.depth_mm, frame, f.stamp));
  }
  if (!f.thermal_raw.empty()) {
    bag.write(thermal_raw_topic(ns), f.stamp, image_to_msg(f.thermal_raw, frame, f.stamp));
  }
  if (o.label_images && !f.gt_labels.empty()) {
    bag.write(label_gt_topic(ns), f.stamp, image_to_msg(f.gt_labels, frame, f.stamp));
  }
}

}  // namespace

BagExportSummary export_bag(data::Source& source, const BagExportOptions& o) {
  const auto rig0 = source.calibration();
  ensure<InputError>(rig0 != nullptr, "{}: the data has no calibration", source.description());
  BagFile bag(o.out, o.lz4);
  BagExportSummary s;
  Stamp first = std::numeric_limits<Stamp>::min(), last = first;
  while (auto m = source.next()) {
    if (first == std::numeric_limits<Stamp>::min()) {
      first = m->stamp;
      write_static_tf(bag, *rig0, first);
    }
    if (o.max_seconds > 0 && to_seconds(m->stamp - first) > o.max_seconds) break;
    last = std::max(last, m->stamp);
    const data::RigCalibration& rig = m->calibration ? *m->calibration : *rig0;
    if (m->scan) {
      bag.write(kLidarTopic, m->scan->cloud.stamp, scan_to_msg(*m->scan, kLidarFrame));
      ++s.scans;
      if (!m->scan->gt_labels.empty()) ++s.labelled_scans;
    } else if (m->image) {
      const auto k = rig.find_camera(m->image->camera);
      ensure<InputError>(k.has_value(), "{}: image of camera '{}', which the calibration lacks",
                         source.description(), m->image->camera);
      write_image(bag, *m->image, rig.cameras[*k], o);
      ++s.images;
    }
  }
  ensure<InputError>(s.scans + s.images > 0, "{}: no messages to export", source.description());
  // Poses beyond the last scan's sweep end are what the node needs to release it.
  const Stamp margin = rig0->lidar.sweep_duration_ns() + from_seconds(0.5);
  s.poses = write_trajectory(bag, source.trajectory(), first - margin, last + margin);
  s.seconds = to_seconds(last - first);
  bag.commit();
  return s;
}

}  // namespace semfuse::ros1
