// The looping source: a recorded sequence replayed pass after pass with stamps moving forward (a
// soak test of hours from a minute of data). See make_looping_source in sources.hpp.

#include <fmt/format.h>

#include <cmath>

#include "semfuse/core/error.hpp"
#include "semfuse/io/sources.hpp"

namespace semfuse::io {

namespace {

/// Gap between the end of one pass's trajectory and the start of the next.
constexpr Stamp kPassGapNs = 100'000'000;

class LoopingSource final : public data::Source {
 public:
  LoopingSource(std::function<std::unique_ptr<data::Source>()> open, LoopOptions o)
      : open_(std::move(open)), options_(o), pass_source_(open_()) {
    ensure<InputError>(options_.passes > 0 || options_.duration_s > 0,
                       "a looping source needs a number of passes or a duration");
    const Trajectory& t = pass_source_->trajectory();
    ensure<InputError>(t.size() >= 2,
                       "{}: the data has no trajectory, so its passes cannot be placed one after "
                       "the other",
                       pass_source_->description());
    period_ = t.end() - t.start() + kPassGapNs;
    build_trajectory(t);
  }

  std::optional<data::SourceMessage> next() override {
    while (!done_) {
      if (auto m = pass_source_->next()) return shifted(std::move(*m));
      if (!more_passes()) break;
      skipped_ += pass_source_->skipped();
      ++pass_;
      seen_in_pass_ = false;
      pass_source_ = open_();
    }
    return std::nullopt;
  }
  std::shared_ptr<const data::RigCalibration> calibration() const override { return calib_; }
  const Trajectory& trajectory() const override { return trajectory_; }
  std::size_t size_hint() const override {
    return options_.duration_s > 0 ? 0 : size_per_pass_ * static_cast<std::size_t>(passes());
  }
  std::size_t skipped() const override { return skipped_ + pass_source_->skipped(); }
  bool has_ground_truth() const override { return has_gt_; }
  bool simulated() const override { return simulated_; }
  std::string description() const override {
    return fmt::format("{}, looped ({}, stamps continuing, {:.1f} s a pass)", description_,
                       options_.duration_s > 0 ? fmt::format("{:.0f} s", options_.duration_s)
                                               : fmt::format("{} passes", options_.passes),
                       to_seconds(period_));
  }

 private:
  [[nodiscard]] int passes() const {
    if (options_.duration_s <= 0) return options_.passes;
    // +1: the data starts after the trajectory does, so the duration may reach one pass further.
    const int n =
        1 + static_cast<int>(std::ceil(static_cast<double>(from_seconds(options_.duration_s)) /
                                       static_cast<double>(period_)));
    return options_.passes > 0 ? std::min(options_.passes, n) : n;
  }
  [[nodiscard]] bool more_passes() const { return pass_ + 1 < passes(); }

  void build_trajectory(const Trajectory& t) {
    calib_ = pass_source_->calibration();
    description_ = pass_source_->description();
    size_per_pass_ = pass_source_->size_hint();
    has_gt_ = pass_source_->has_ground_truth();
    simulated_ = pass_source_->simulated();
    std::vector<StampedPose> poses;
    poses.reserve(t.size() * static_cast<std::size_t>(passes()));
    for (int k = 0; k < passes(); ++k) {
      for (const StampedPose& p : t.poses()) poses.push_back({p.stamp + k * period_, p.T_W_B});
    }
    trajectory_ = Trajectory(std::move(poses), t.config());
  }

  /// The message moved into pass pass_ (a copy of the payload: the pass's source may share it);
  /// nullopt past the duration.
  std::optional<data::SourceMessage> shifted(data::SourceMessage m) {
    const Stamp shift = pass_ * period_;
    if (!first_stamp_) first_stamp_ = m.stamp;
    m.stamp += shift;
    if (options_.duration_s > 0 && to_seconds(m.stamp - *first_stamp_) > options_.duration_s) {
      done_ = true;
      return std::nullopt;
    }
    ensure<InputError>(pass_ == 0 || seen_in_pass_ || m.stamp > last_stamp_,
                       "{}: its messages reach past its trajectory, so pass {} would overlap the "
                       "one before",
                       description_, pass_ + 1);
    last_stamp_ = m.stamp;
    seen_in_pass_ = true;
    if (pass_ == 0) return m;
    if (m.scan) {
      m.scan = std::make_shared<data::LidarScan>(*m.scan);
      m.scan->cloud.stamp += shift;
      m.frame_id = fmt::format("{}-{}", pass_, id_of(m.frame_id, m.scan->index));
    } else if (m.image) {
      m.image = std::make_shared<data::CameraFrame>(*m.image);
      m.image->stamp += shift;
      m.frame_id = fmt::format("{}-{}", pass_, id_of(m.frame_id, m.image->index));
    }
    return m;
  }
  static std::string id_of(const std::string& id, std::size_t index) {
    return id.empty() ? fmt::format("{:06d}", index) : id;
  }

  std::function<std::unique_ptr<data::Source>()> open_;
  LoopOptions options_;
  std::unique_ptr<data::Source> pass_source_;
  std::shared_ptr<const data::RigCalibration> calib_;
  Trajectory trajectory_;
  std::string description_;
  Stamp period_ = 0;
  int pass_ = 0;
  std::size_t size_per_pass_ = 0, skipped_ = 0;
  bool has_gt_ = false, simulated_ = false;
  std::optional<Stamp> first_stamp_;
  Stamp last_stamp_ = 0;
  bool seen_in_pass_ = false;
  bool done_ = false;
};

}  // namespace

std::unique_ptr<data::Source> make_looping_source(
    std::function<std::unique_ptr<data::Source>()> open, LoopOptions options) {
  return std::make_unique<LoopingSource>(std::move(open), options);
}

}  // namespace semfuse::io
