#include <spdlog/spdlog.h>

#include <deque>

#include "semfuse/core/error.hpp"
#include "semfuse/io/image_io.hpp"
#include "semfuse/io/kitti.hpp"
#include "semfuse/io/semantickitti.hpp"
#include "semfuse/io/sources.hpp"

namespace semfuse::io {
namespace fs = std::filesystem;

namespace {

Trajectory identity_trajectory(Stamp t0, Stamp t1) {
  TrajectoryConfig tc;
  tc.out_of_range = OutOfRangePolicy::kClamp;
  tc.max_outside_ns = 3600LL * kNanosPerSecond;
  return Trajectory({{t0, Pose()}, {t1 + 1, Pose()}}, tc);
}

std::shared_ptr<data::RigCalibration> kitti_calibration(const io::KittiCalib& calib, int width,
                                                        int height) {
  auto cal = std::make_shared<data::RigCalibration>();
  cal->lidar = LidarModel::velodyne_hdl64();
  cal->T_B_L = Pose();  // base = velodyne
  data::CameraCalibration cam;
  cam.name = "image_2";
  cam.kind = SensorKind::kRgb;
  cam.has_depth = false;
  cam.camera = calib.camera2(width, height);
  cam.T_B_C = calib.T_C2_L().inverse();
  cam.rate_hz = 10.0;
  cal->cameras.push_back(cam);
  return cal;
}

class KittiObjectSource final : public data::Source {
 public:
  explicit KittiObjectSource(const fs::path& dir) : dir_(dir), frames_(io::list_kitti_object(dir)) {
    trajectory_ = identity_trajectory(0, static_cast<Stamp>(frames_.size() + 1) * kNanosPerSecond);
    // The shared calibration is the first readable frame's.
    for (const auto& f : frames_) {
      try {
        const cv::Mat img = io::read_image(f.image, 1);
        first_calibration_ = kitti_calibration(io::read_kitti_calib(f.calib), img.cols, img.rows);
        break;
      } catch (const InputError&) {
      }
    }
    ensure<InputError>(first_calibration_ != nullptr,
                       "KITTI object folder '{}': no frame has a readable image and calib",
                       dir.string());
  }

  std::optional<data::SourceMessage> next() override {
    while (pending_.empty() && index_ < frames_.size()) load(index_++);
    if (pending_.empty()) return std::nullopt;
    data::SourceMessage m = std::move(pending_.front());
    pending_.pop_front();
    return m;
  }
  std::shared_ptr<const data::RigCalibration> calibration() const override {
    return first_calibration_;
  }
  const Trajectory& trajectory() const override { return trajectory_; }
  std::size_t size_hint() const override { return 2 * frames_.size(); }
  std::string description() const override {
    return fmt::format("KITTI object folder {} ({} frames)", dir_.string(), frames_.size());
  }

 private:
  void load(std::size_t i) {
    const auto& f = frames_[i];
    const Stamp stamp = static_cast<Stamp>(i) * kNanosPerSecond;
    try {
      auto image = std::make_shared<data::CameraFrame>();
      image->index = i;
      image->camera = "image_2";
      image->stamp = stamp;
      image->image = io::read_image(f.image, 1);  // BGR
      auto calib =
          kitti_calibration(io::read_kitti_calib(f.calib), image->image.cols, image->image.rows);
      auto scan = std::make_shared<data::LidarScan>();
      scan->index = i;
      scan->cloud = io::read_kitti_velodyne(f.velodyne);
      scan->cloud.stamp = stamp;
      pending_.push_back({stamp, f.id, nullptr, image, calib});
      pending_.push_back({stamp, f.id, scan, nullptr, calib});
    } catch (const InputError& e) {
      ++skipped_;
      spdlog::warn("skipping KITTI frame {}: {}", f.id, e.what());
    }
  }

  fs::path dir_;
  std::vector<io::KittiObjectFrame> frames_;
  std::size_t index_ = 0;
  std::deque<data::SourceMessage> pending_;
  Trajectory trajectory_;
  std::shared_ptr<data::RigCalibration> first_calibration_;
};

class KittiSequenceSource final : public data::Source {
 public:
  KittiSequenceSource(const fs::path& dir, const Taxonomy& taxonomy, const fs::path& sk_yaml)
      : seq_(io::read_kitti_sequence(dir)) {
    if (!sk_yaml.empty()) mapping_ = io::load_semantickitti_mapping(sk_yaml, taxonomy);
    int w = 1242, h = 375;
    for (const auto& f : seq_.frames) {
      if (!f.image) continue;
      try {
        const cv::Mat img = io::read_image(*f.image, 1);
        w = img.cols, h = img.rows;
        break;
      } catch (const InputError&) {
      }
    }
    const bool images = std::any_of(seq_.frames.begin(), seq_.frames.end(),
                                    [](const auto& f) { return f.image.has_value(); });
    if (images && !seq_.has_calib) {
      spdlog::warn(
          "KITTI sequence '{}': no {} (camera intrinsics P2 and Tr), so its images are "
          "not used: LiDAR only",
          dir.string(), (dir / "calib.txt").string());
    }
    if (seq_.has_calib && images) {
      calibration_ = kitti_calibration(seq_.calib, w, h);
    } else {  // LiDAR only (no calib.txt means no camera model to build)
      calibration_ = std::make_shared<data::RigCalibration>();
      calibration_->lidar = LidarModel::velodyne_hdl64();
      calibration_->T_B_L = Pose();
    }
    if (seq_.trajectory.empty()) {
      trajectory_ = identity_trajectory(seq_.frames.front().stamp - kNanosPerSecond,
                                        seq_.frames.back().stamp + kNanosPerSecond);
    } else {
      trajectory_ = seq_.trajectory;
    }
  }

  std::optional<data::SourceMessage> next() override {
    while (pending_.empty() && index_ < seq_.frames.size()) load(index_++);
    if (pending_.empty()) return std::nullopt;
    data::SourceMessage m = std::move(pending_.front());
    pending_.pop_front();
    return m;
  }
  std::shared_ptr<const data::RigCalibration> calibration() const override { return calibration_; }
  const Trajectory& trajectory() const override { return trajectory_; }
  std::size_t size_hint() const override { return seq_.frames.size(); }
  bool has_ground_truth() const override { return mapping_.has_value(); }
  std::string description() const override {
    return fmt::format("KITTI sequence {} ({} scans{})", seq_.dir.string(), seq_.frames.size(),
                       mapping_ ? ", SemanticKITTI labels" : "");
  }

 private:
  void load(std::size_t i) {
    const auto& f = seq_.frames[i];
    try {
      if (f.image && !calibration_->cameras.empty()) {
        auto image = std::make_shared<data::CameraFrame>();
        image->index = i;
        image->camera = "image_2";
        image->stamp = f.stamp;
        image->image = io::read_image(*f.image, 1);
        pending_.push_back({f.stamp, f.id, nullptr, image, calibration_});
      }
      auto scan = std::make_shared<data::LidarScan>();
      scan->index = i;
      scan->cloud = io::read_kitti_velodyne(f.velodyne);
      scan->cloud.stamp = f.stamp;
      if (mapping_ && f.label) {
        scan->gt_labels = mapping_->map(io::read_semantickitti_label(*f.label, scan->cloud.size()));
      }
      pending_.push_back({f.stamp, f.id, scan, nullptr, calibration_});
    } catch (const InputError& e) {
      ++skipped_;
      spdlog::warn("skipping KITTI frame {}: {}", f.id, e.what());
    }
  }

  io::KittiSequence seq_;
  std::optional<io::SemanticKittiMapping> mapping_;
  std::shared_ptr<data::RigCalibration> calibration_;
  Trajectory trajectory_;
  std::size_t index_ = 0;
  std::deque<data::SourceMessage> pending_;
};

}  // namespace

std::unique_ptr<data::Source> make_kitti_object_source(const fs::path& dir) {
  return std::make_unique<KittiObjectSource>(dir);
}

std::unique_ptr<data::Source> make_kitti_sequence_source(const fs::path& dir,
                                                         const Taxonomy& taxonomy,
                                                         const fs::path& semantic_kitti_yaml) {
  return std::make_unique<KittiSequenceSource>(dir, taxonomy, semantic_kitti_yaml);
}

}  // namespace semfuse::io
