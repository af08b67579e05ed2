#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <deque>
#include <future>

#include "semfuse/core/error.hpp"
#include "semfuse/io/sequence.hpp"
#include "semfuse/io/sources.hpp"

namespace semfuse::io {

namespace {

struct Entry {
  Stamp arrival = 0;
  int camera = -1;  ///< −1 = LiDAR
  std::size_t index = 0;
};

/// The identity pose over the span of the messages (and a sweep around it).
Trajectory static_trajectory(const std::vector<Entry>& entries) {
  TrajectoryConfig tc;
  tc.out_of_range = OutOfRangePolicy::kClamp;
  tc.max_outside_ns = 3600LL * kNanosPerSecond;
  const Stamp t0 = entries.empty() ? 0 : entries.front().arrival - kNanosPerSecond;
  const Stamp t1 = entries.empty() ? 1 : entries.back().arrival + kNanosPerSecond;
  return Trajectory({{t0, Pose()}, {t1, Pose()}}, tc);
}

/// A semfuse sequence folder (written by `semfuse sim` or a recorder), read lazily in stamp
/// order, two frames decoded ahead in parallel. A damaged file skips its frame with a warning.
class SequenceFolderSource final : public data::Source {
 public:
  explicit SequenceFolderSource(const std::filesystem::path& dir)
      : reader_(dir), calib_(std::make_shared<data::RigCalibration>(reader_.calibration())) {
    const Stamp sweep = calib_->lidar.sweep_duration_ns();
    for (std::size_t i = 0; i < reader_.num_scans(); ++i) {
      entries_.push_back({reader_.scan_stamp(i) + sweep, -1, i});
    }
    for (std::size_t c = 0; c < reader_.num_cameras(); ++c) {
      for (std::size_t i = 0; i < reader_.num_images(c); ++i) {
        entries_.push_back({reader_.image_stamp(c, i), static_cast<int>(c), i});
      }
    }
    std::stable_sort(entries_.begin(), entries_.end(), [](const Entry& a, const Entry& b) {
      return a.arrival != b.arrival ? a.arrival < b.arrival : a.camera < b.camera;
    });
    if (reader_.has_gt_voxel_map()) {
      try {
        gt_map_ = reader_.load_gt_voxel_map();
        have_gt_map_ = true;
      } catch (const InputError& e) {
        spdlog::warn("ground-truth voxel map not used: {}", e.what());
      }
    }
    if (reader_.gt_trajectory().empty()) {
      // No poses: a static sensor, the map is built in the base frame.
      spdlog::info("sequence {} has no poses (poses_gt.csv): a static sensor is assumed",
                   dir.string());
      static_trajectory_ = static_trajectory(entries_);
    }
  }

  ~SequenceFolderSource() override {
    for (auto& f : inflight_) {
      if (f.valid()) f.wait();
    }
  }

  std::optional<data::SourceMessage> next() override {
    for (;;) {
      fill();
      if (inflight_.empty()) return std::nullopt;
      std::optional<data::SourceMessage> m = inflight_.front().get();
      inflight_.pop_front();
      if (m) return m;
    }
  }

  std::shared_ptr<const data::RigCalibration> calibration() const override { return calib_; }
  const Trajectory& trajectory() const override {
    return reader_.gt_trajectory().empty() ? static_trajectory_ : reader_.gt_trajectory();
  }
  const data::GtVoxelMap* gt_map() const override { return have_gt_map_ ? &gt_map_ : nullptr; }
  std::size_t size_hint() const override { return entries_.size(); }
  bool has_ground_truth() const override { return true; }
  /// Written by `semfuse sim` (sequence.yaml's source says so; io/sim write it that way).
  bool simulated() const override { return reader_.info().source.rfind("semfuse sim", 0) == 0; }
  std::string description() const override {
    return fmt::format("sequence {} ({}, {:.1f} s, {} messages)", reader_.dir().string(),
                       reader_.info().source, reader_.info().duration_s, entries_.size());
  }

 private:
  void fill() {
    while (inflight_.size() < 2 && next_ < entries_.size()) {
      const Entry e = entries_[next_++];
      inflight_.push_back(std::async(std::launch::async, [this, e] { return load(e); }));
    }
  }

  std::optional<data::SourceMessage> load(const Entry& e) {
    data::SourceMessage m;
    m.stamp = e.arrival;
    m.calibration = calib_;
    m.frame_id = fmt::format("{:06d}", e.index);
    try {
      if (e.camera < 0) {
        m.scan = std::make_shared<data::LidarScan>(reader_.load_scan(e.index));
      } else {
        m.image = std::make_shared<data::CameraFrame>(
            reader_.load_image(static_cast<std::size_t>(e.camera), e.index));
      }
      return m;
    } catch (const InputError& err) {
      std::lock_guard lock(mutex_);
      ++skipped_;
      spdlog::warn("skipping damaged {} frame {}: {}",
                   e.camera < 0 ? std::string("LiDAR")
                                : calib_->cameras[static_cast<std::size_t>(e.camera)].name,
                   e.index, err.what());
      return std::nullopt;
    }
  }

  io::SequenceReader reader_;
  std::shared_ptr<data::RigCalibration> calib_;
  std::vector<Entry> entries_;
  std::size_t next_ = 0;
  std::deque<std::future<std::optional<data::SourceMessage>>> inflight_;
  data::GtVoxelMap gt_map_;
  bool have_gt_map_ = false;
  Trajectory static_trajectory_;  ///< identity over the messages' span, when there are no poses
  std::mutex mutex_;
};

}  // namespace

std::unique_ptr<data::Source> make_sequence_folder_source(const std::filesystem::path& dir) {
  return std::make_unique<SequenceFolderSource>(dir);
}

}  // namespace semfuse::io
