#include "conversions.hpp"

#include <cv_bridge/cv_bridge.h>
#include <fmt/format.h>
#include <sensor_msgs/PointField.h>
#include <sensor_msgs/image_encodings.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <optional>
#include <vector>

#include "semfuse/core/error.hpp"

namespace semfuse::ros1 {

namespace {

using sensor_msgs::PointField;

ros::Time checked_ros_time(Stamp t) {
  ensure<InputError>(t >= 0, "stamp {} ns is before 1970: ROS time cannot hold it", t);
  return ros::Time(static_cast<std::uint32_t>(t / 1'000'000'000),
                   static_cast<std::uint32_t>(t % 1'000'000'000));
}

/// One field of a PointCloud2 point: where it is and how it is stored.
struct FieldSlot {
  std::uint32_t offset = 0;
  std::uint8_t datatype = 0;
};

std::size_t datatype_bytes(std::uint8_t datatype) {
  switch (datatype) {
    case PointField::INT8:
    case PointField::UINT8:
      return 1;
    case PointField::INT16:
    case PointField::UINT16:
      return 2;
    case PointField::INT32:
    case PointField::UINT32:
    case PointField::FLOAT32:
      return 4;
    case PointField::FLOAT64:
      return 8;
    default:
      return 0;
  }
}

std::string field_names(const sensor_msgs::PointCloud2& msg) {
  std::string s;
  for (const auto& f : msg.fields) s += (s.empty() ? "" : " ") + f.name;
  return s.empty() ? "none" : s;
}

/// The first of `names` the cloud has (validated against the point size), if any.
std::optional<FieldSlot> find_field(const sensor_msgs::PointCloud2& msg,
                                    std::initializer_list<const char*> names,
                                    const std::string& topic) {
  for (const char* name : names) {
    for (const auto& f : msg.fields) {
      if (f.name != name) continue;
      const std::size_t bytes = datatype_bytes(f.datatype);
      ensure<InputError>(bytes > 0 && f.offset + bytes <= msg.point_step,
                         "PointCloud2 on {}: field '{}' has datatype {} at offset {}, which does "
                         "not fit a {}-byte point",
                         topic, f.name, static_cast<int>(f.datatype), f.offset, msg.point_step);
      return FieldSlot{f.offset, f.datatype};
    }
  }
  return std::nullopt;
}

template <typename T>
T load(const std::uint8_t* p) {
  T v;
  std::memcpy(&v, p, sizeof(T));
  return v;
}

double read_value(const std::uint8_t* point, const FieldSlot& slot) {
  const std::uint8_t* p = point + slot.offset;
  switch (slot.datatype) {
    case PointField::INT8:
      return load<std::int8_t>(p);
    case PointField::UINT8:
      return load<std::uint8_t>(p);
    case PointField::INT16:
      return load<std::int16_t>(p);
    case PointField::UINT16:
      return load<std::uint16_t>(p);
    case PointField::INT32:
      return load<std::int32_t>(p);
    case PointField::UINT32:
      return load<std::uint32_t>(p);
    case PointField::FLOAT32:
      return load<float>(p);
    default:
      return load<double>(p);
  }
}

/// Where the attributes of a LiDAR cloud are (x y z always).
struct CloudLayout {
  FieldSlot x, y, z;
  std::optional<FieldSlot> intensity, time_ns, time_s, ring, column, label;
};

CloudLayout cloud_layout(const sensor_msgs::PointCloud2& msg, const CloudReadOptions& o) {
  ensure<InputError>(!msg.is_bigendian, "PointCloud2 on {}: big-endian clouds are not supported",
                     o.topic);
  ensure<InputError>(msg.point_step > 0 && msg.row_step >= msg.width * msg.point_step &&
                         msg.data.size() >= std::size_t{msg.row_step} * msg.height,
                     "PointCloud2 on {}: {} bytes of data for {}×{} points of {} bytes (row_step "
                     "{})",
                     o.topic, msg.data.size(), msg.height, msg.width, msg.point_step, msg.row_step);
  CloudLayout l;
  const auto need = [&](const char* name) {
    auto f = find_field(msg, {name}, o.topic);
    ensure<InputError>(f.has_value(), "PointCloud2 on {} has no '{}' field (fields: {})", o.topic,
                       name, field_names(msg));
    return *f;
  };
  l.x = need("x");
  l.y = need("y");
  l.z = need("z");
  l.intensity = find_field(msg, {"intensity", "reflectivity"}, o.topic);
  l.time_ns = find_field(msg, {"t"}, o.topic);    // Ouster: uint32 ns after the sweep start
  l.time_s = find_field(msg, {"time"}, o.topic);  // Velodyne: float32 s relative to the stamp
  l.ring = find_field(msg, {"ring"}, o.topic);
  l.column = find_field(msg, {"column"}, o.topic);
  l.label = find_field(msg, {"label"}, o.topic);
  ensure<InputError>(!o.require_time || l.time_ns || l.time_s,
                     "PointCloud2 on {} has no per-point time field ('t' in ns or 'time' in s; "
                     "fields: {}), which motion compensation needs: use a driver that publishes "
                     "it, or set cloud_fusion.motion_compensation: false in the config",
                     o.topic, field_names(msg));
  return l;
}

std::int32_t point_time_ns(const std::uint8_t* p, const CloudLayout& l) {
  const double ns = l.time_ns ? read_value(p, *l.time_ns) : read_value(p, *l.time_s) * 1e9;
  return static_cast<std::int32_t>(
      std::clamp(std::llround(ns), static_cast<long long>(std::numeric_limits<std::int32_t>::min()),
                 static_cast<long long>(std::numeric_limits<std::int32_t>::max())));
}

/// Appends point (row, col) of the message to `scan` unless it is a missing return.
void append_point(const std::uint8_t* p, std::uint32_t row, std::uint32_t col, bool organised,
                  const CloudLayout& l, const CloudReadOptions& o, data::LidarScan& scan) {
  const auto x = static_cast<float>(read_value(p, l.x));
  const auto y = static_cast<float>(read_value(p, l.y));
  const auto z = static_cast<float>(read_value(p, l.z));
  if (!std::isfinite(x) || !std::isfinite(y) || !std::isfinite(z)) return;
  if (x == 0.f && y == 0.f && z == 0.f) return;  // drivers' "no return" in organised clouds
  PointCloud& c = scan.cloud;
  c.x.push_back(x);
  c.y.push_back(y);
  c.z.push_back(z);
  if (l.intensity) {
    c.intensity.push_back(static_cast<float>(read_value(p, *l.intensity) * o.intensity_scale));
  }
  if (l.time_ns || l.time_s) c.time_offset_ns.push_back(point_time_ns(p, l));
  if (l.ring || organised) {
    c.ring.push_back(l.ring ? static_cast<std::uint16_t>(read_value(p, *l.ring))
                            : static_cast<std::uint16_t>(row));
  }
  if (l.column || organised) {
    c.column.push_back(l.column ? static_cast<std::uint16_t>(read_value(p, *l.column))
                                : static_cast<std::uint16_t>(col));
  }
  if (l.label) scan.gt_labels.push_back(static_cast<Label>(read_value(p, *l.label)));
}

/// Appends a field to a cloud being built and returns its offset.
std::uint32_t add_field(sensor_msgs::PointCloud2& msg, const std::string& name,
                        std::uint8_t datatype) {
  sensor_msgs::PointField f;
  f.name = name;
  f.offset = msg.point_step;
  f.datatype = datatype;
  f.count = 1;
  msg.fields.push_back(f);
  msg.point_step += static_cast<std::uint32_t>(datatype_bytes(datatype));
  return f.offset;
}

void size_cloud(sensor_msgs::PointCloud2& msg, std::size_t points) {
  msg.height = 1;
  msg.width = static_cast<std::uint32_t>(points);
  msg.row_step = msg.point_step * msg.width;
  msg.is_bigendian = false;
  msg.is_dense = true;
  msg.data.assign(std::size_t{msg.row_step}, 0);
}

template <typename T>
void store(sensor_msgs::PointCloud2& msg, std::size_t i, std::uint32_t offset, T value) {
  std::memcpy(msg.data.data() + i * msg.point_step + offset, &value, sizeof(T));
}

}  // namespace

ros::Time to_ros_time(Stamp t) { return checked_ros_time(t); }

Stamp from_ros_time(const ros::Time& t) {
  return static_cast<Stamp>(t.sec) * 1'000'000'000 + static_cast<Stamp>(t.nsec);
}

data::LidarScan scan_from_msg(const sensor_msgs::PointCloud2& msg, const CloudReadOptions& o) {
  const CloudLayout l = cloud_layout(msg, o);
  data::LidarScan scan;
  scan.cloud.stamp = from_ros_time(msg.header.stamp);
  scan.cloud.frame_id = msg.header.frame_id;
  scan.cloud.reserve(std::size_t{msg.width} * msg.height);
  const bool organised = msg.height > 1;
  for (std::uint32_t r = 0; r < msg.height; ++r) {
    const std::uint8_t* row = msg.data.data() + std::size_t{r} * msg.row_step;
    for (std::uint32_t c = 0; c < msg.width; ++c) {
      append_point(row + std::size_t{c} * msg.point_step, r, c, organised, l, o, scan);
    }
  }
  return scan;
}

sensor_msgs::PointCloud2 scan_to_msg(const data::LidarScan& scan, const std::string& frame_id) {
  const PointCloud& c = scan.cloud;
  sensor_msgs::PointCloud2 msg;
  msg.header.stamp = to_ros_time(c.stamp);
  msg.header.frame_id = frame_id;
  const std::uint32_t ox = add_field(msg, "x", PointField::FLOAT32);
  const std::uint32_t oy = add_field(msg, "y", PointField::FLOAT32);
  const std::uint32_t oz = add_field(msg, "z", PointField::FLOAT32);
  const std::uint32_t oi = add_field(msg, "intensity", PointField::FLOAT32);
  const bool negative_time =
      c.has_time() && *std::min_element(c.time_offset_ns.begin(), c.time_offset_ns.end()) < 0;
  // Ouster stores t as uint32; offsets before the stamp need a signed field.
  const std::uint32_t ot =
      c.has_time() ? add_field(msg, "t", negative_time ? PointField::INT32 : PointField::UINT32)
                   : 0;
  const std::uint32_t orr = c.has_ring() ? add_field(msg, "ring", PointField::UINT16) : 0;
  const std::uint32_t oc = c.has_column() ? add_field(msg, "column", PointField::UINT16) : 0;
  const bool labels = scan.gt_labels.size() == c.size() && !c.empty();
  const std::uint32_t ol = labels ? add_field(msg, "label", PointField::UINT16) : 0;
  size_cloud(msg, c.size());
  for (std::size_t i = 0; i < c.size(); ++i) {
    store(msg, i, ox, c.x[i]);
    store(msg, i, oy, c.y[i]);
    store(msg, i, oz, c.z[i]);
    store(msg, i, oi, c.has_intensity() ? c.intensity[i] : 0.f);
    if (c.has_time()) store(msg, i, ot, c.time_offset_ns[i]);  // same bits for int32 / uint32
    if (c.has_ring()) store(msg, i, orr, c.ring[i]);
    if (c.has_column()) store(msg, i, oc, c.column[i]);
    if (labels) store(msg, i, ol, static_cast<std::uint16_t>(scan.gt_labels[i]));
  }
  return msg;
}

sensor_msgs::PointCloud2 semantic_cloud_to_msg(const SemanticCloud& cloud, const Taxonomy& taxonomy,
                                               bool probabilities) {
  const PointCloud& p = cloud.points;
  sensor_msgs::PointCloud2 msg;
  const std::uint32_t ox = add_field(msg, "x", PointField::FLOAT32);
  const std::uint32_t oy = add_field(msg, "y", PointField::FLOAT32);
  const std::uint32_t oz = add_field(msg, "z", PointField::FLOAT32);
  const std::uint32_t ol = add_field(msg, "label", PointField::UINT16);
  msg.point_step += 2;  // keeps rgb 4-byte aligned, as PCL's PointXYZRGB readers expect
  const std::uint32_t orgb = add_field(msg, "rgb", PointField::FLOAT32);
  const std::uint32_t oconf = add_field(msg, "confidence", PointField::FLOAT32);
  const std::uint32_t oprob =
      probabilities ? add_field(msg, "prob_" + taxonomy[0].name, PointField::FLOAT32) : 0;
  for (std::size_t k = 1; probabilities && k < taxonomy.size(); ++k) {
    add_field(msg, "prob_" + taxonomy[k].name, PointField::FLOAT32);
  }
  size_cloud(msg, p.size());
  const std::size_t C = cloud.probabilities.classes();
  for (std::size_t i = 0; i < p.size(); ++i) {
    const Label label = cloud.labels[i];
    const Rgb rgb = label < taxonomy.size() ? taxonomy[label].color : Rgb{};
    const std::uint32_t packed = (std::uint32_t{rgb.r} << 16) | (std::uint32_t{rgb.g} << 8) | rgb.b;
    store(msg, i, ox, p.x[i]);
    store(msg, i, oy, p.y[i]);
    store(msg, i, oz, p.z[i]);
    store(msg, i, ol, static_cast<std::uint16_t>(label));
    store(msg, i, orgb, packed);  // the float's bits are the packed colour
    store(msg, i, oconf, label < C ? cloud.probabilities(i, label) : 0.f);
    for (std::size_t k = 0; probabilities && k < C; ++k) {
      store(msg, i, oprob + static_cast<std::uint32_t>(4 * k), cloud.probabilities(i, k));
    }
  }
  return msg;
}

cv::Mat image_from_msg(const sensor_msgs::Image& msg, const std::string& encoding,
                       const std::string& topic) {
  namespace enc = sensor_msgs::image_encodings;
  try {
    if (encoding == enc::MONO16 && msg.encoding == enc::TYPE_32FC1) {  // depth in metres
      cv::Mat mm;
      cv_bridge::toCvShare(msg, nullptr)->image.convertTo(mm, CV_16UC1, 1000.0);
      return mm;
    }
    if (encoding == enc::MONO16 && msg.encoding == enc::TYPE_16UC1) {
      return cv_bridge::toCvCopy(msg, enc::TYPE_16UC1)->image;
    }
    return cv_bridge::toCvCopy(msg, encoding)->image;
  } catch (const cv_bridge::Exception& e) {
    throw InputError(fmt::format("Image on {}: cannot convert encoding '{}' to {}: {}", topic,
                                 msg.encoding, encoding, e.what()));
  }
}

sensor_msgs::Image image_to_msg(const cv::Mat& image, const std::string& frame_id, Stamp stamp) {
  namespace enc = sensor_msgs::image_encodings;
  std_msgs::Header header;
  header.stamp = to_ros_time(stamp);
  header.frame_id = frame_id;
  const std::string& encoding = image.type() == CV_8UC3   ? enc::BGR8
                                : image.type() == CV_8UC1 ? enc::MONO8
                                                          : enc::TYPE_16UC1;
  ensure<InputError>(image.type() == CV_8UC3 || image.type() == CV_8UC1 || image.type() == CV_16UC1,
                     "image_to_msg: OpenCV type {} is not 8UC3, 8UC1 or 16UC1", image.type());
  sensor_msgs::Image msg;
  cv_bridge::CvImage(header, encoding, image).toImageMsg(msg);
  return msg;
}

sensor_msgs::CameraInfo camera_info_msg(const data::CameraCalibration& camera,
                                        const std::string& frame_id, Stamp stamp) {
  const PinholeCamera& k = camera.camera;
  sensor_msgs::CameraInfo info;
  info.header.stamp = to_ros_time(stamp);
  info.header.frame_id = frame_id;
  info.width = static_cast<std::uint32_t>(k.width());
  info.height = static_cast<std::uint32_t>(k.height());
  info.distortion_model = "plumb_bob";
  const Distortion& d = k.distortion();
  info.D = {d.k1, d.k2, d.p1, d.p2, d.k3};
  info.K = {k.fx(), 0, k.cx(), 0, k.fy(), k.cy(), 0, 0, 1};
  info.R = {1, 0, 0, 0, 1, 0, 0, 0, 1};
  info.P = {k.fx(), 0, k.cx(), 0, 0, k.fy(), k.cy(), 0, 0, 0, 1, 0};
  return info;
}

std::string camera_info_mismatch(const sensor_msgs::CameraInfo& info,
                                 const data::CameraCalibration& camera) {
  const PinholeCamera& k = camera.camera;
  const auto near = [](double a, double b) { return std::abs(a - b) <= 1e-3; };
  if (info.width != static_cast<std::uint32_t>(k.width()) ||
      info.height != static_cast<std::uint32_t>(k.height())) {
    return fmt::format("size {}×{} vs {}×{} in the calibration", info.width, info.height, k.width(),
                       k.height());
  }
  if (!near(info.K[0], k.fx()) || !near(info.K[4], k.fy()) || !near(info.K[2], k.cx()) ||
      !near(info.K[5], k.cy())) {
    return fmt::format("fx fy cx cy {} {} {} {} vs {} {} {} {} in the calibration", info.K[0],
                       info.K[4], info.K[2], info.K[5], k.fx(), k.fy(), k.cx(), k.cy());
  }
  return {};
}

geometry_msgs::Transform to_transform(const Pose& pose) {
  geometry_msgs::Transform t;
  t.translation.x = pose.translation().x();
  t.translation.y = pose.translation().y();
  t.translation.z = pose.translation().z();
  t.rotation.x = pose.rotation().x();
  t.rotation.y = pose.rotation().y();
  t.rotation.z = pose.rotation().z();
  t.rotation.w = pose.rotation().w();
  return t;
}

Pose from_transform(const geometry_msgs::Transform& t) {
  const Eigen::Quaterniond q(t.rotation.w, t.rotation.x, t.rotation.y, t.rotation.z);
  ensure<InputError>(q.norm() > 1e-6, "transform with a zero quaternion");
  return {q, Eigen::Vector3d(t.translation.x, t.translation.y, t.translation.z)};
}

geometry_msgs::Pose to_pose_msg(const Pose& pose) {
  const geometry_msgs::Transform t = to_transform(pose);
  geometry_msgs::Pose p;
  p.position.x = t.translation.x;
  p.position.y = t.translation.y;
  p.position.z = t.translation.z;
  p.orientation = t.rotation;
  return p;
}

Pose from_pose_msg(const geometry_msgs::Pose& p) {
  geometry_msgs::Transform t;
  t.translation.x = p.position.x;
  t.translation.y = p.position.y;
  t.translation.z = p.position.z;
  t.rotation = p.orientation;
  return from_transform(t);
}

}  // namespace semfuse::ros1
