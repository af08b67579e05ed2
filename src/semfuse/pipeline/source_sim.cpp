#include <fmt/format.h>

#include <algorithm>
#include <deque>
#include <future>

#include "semfuse/pipeline/source.hpp"
#include "semfuse/sim/simulator.hpp"

namespace semfuse::pipeline {

namespace {

struct Entry {
  Stamp arrival = 0;  ///< when the message is complete (scan: end of sweep)
  int camera = -1;    ///< −1 = LiDAR
  std::size_t index = 0;
};

class SimulatorSource final : public Source {
 public:
  SimulatorSource(const sim::Simulator& s, SimulatorSourceOptions o)
      : sim_(s),
        opt_(o),
        calib_(std::make_shared<SequenceCalibration>(s.calibration())),
        gt_(s.config().gt_voxel_size_m, s.taxonomy().size()) {
    const Stamp sweep = s.calibration().lidar.sweep_duration_ns();
    const Stamp end = o.seconds > 0 ? s.config().start_stamp + from_seconds(o.seconds)
                                    : std::numeric_limits<Stamp>::max();
    for (std::size_t i = 0; i < s.num_scans(); ++i) {
      if (s.scan_stamps()[i] + sweep <= end)
        entries_.push_back({s.scan_stamps()[i] + sweep, -1, i});
    }
    for (std::size_t c = 0; c < s.num_cameras(); ++c) {
      for (std::size_t i = 0; i < s.num_images(c); ++i) {
        if (s.image_stamps(c)[i] <= end) {
          entries_.push_back({s.image_stamps(c)[i], static_cast<int>(c), i});
        }
      }
    }
    std::stable_sort(entries_.begin(), entries_.end(), [](const Entry& a, const Entry& b) {
      return a.arrival != b.arrival ? a.arrival < b.arrival : a.camera < b.camera;
    });
    if (opt_.precompute_gt_map) precompute_gt_map();
  }

  ~SimulatorSource() override {
    for (auto& f : inflight_) {
      if (f.valid()) f.wait();
    }
  }

  std::optional<SourceMessage> next() override {
    fill();
    if (inflight_.empty()) {
      if (!gt_done_) {
        gt_map_ = gt_.result();
        gt_done_ = true;
      }
      return std::nullopt;
    }
    SourceMessage m = inflight_.front().get();
    inflight_.pop_front();
    fill();
    if (m.scan && !gt_done_) gt_.add(*m.scan, sim_.trajectory(), calib_->T_B_L);
    return m;
  }

  std::shared_ptr<const SequenceCalibration> calibration() const override { return calib_; }
  const Trajectory& trajectory() const override { return sim_.trajectory(); }
  const GtVoxelMap* gt_map() const override { return gt_done_ ? &gt_map_ : nullptr; }
  std::size_t size_hint() const override { return entries_.size(); }
  bool has_ground_truth() const override { return true; }
  std::string description() const override {
    return fmt::format(
        "simulated scene (seed {}, {:.1f} s, {} messages)", sim_.config().seed,
        opt_.seconds > 0 ? std::min(opt_.seconds, sim_.config().seconds) : sim_.config().seconds,
        entries_.size());
  }

 private:
  // Renders the delivered scans once (in parallel, render_threads at a time) into the GT map.
  // The accumulator is order-independent (counts per voxel and label), so the map equals the one
  // built on the way.
  void precompute_gt_map() {
    std::vector<std::size_t> scans;
    for (const Entry& e : entries_) {
      if (e.camera < 0) scans.push_back(e.index);
    }
    const std::size_t batch = static_cast<std::size_t>(std::max(1, opt_.render_threads));
    for (std::size_t i = 0; i < scans.size(); i += batch) {
      std::vector<std::future<void>> jobs;
      for (std::size_t k = i; k < std::min(scans.size(), i + batch); ++k) {
        jobs.push_back(std::async(batch > 1 ? std::launch::async : std::launch::deferred, [&, k] {
          gt_.add(sim_.render_scan(scans[k]), sim_.trajectory(), calib_->T_B_L);
        }));
      }
      for (auto& j : jobs) j.get();
    }
    gt_map_ = gt_.result();
    gt_done_ = true;
  }

  void fill() {
    const std::size_t ahead = static_cast<std::size_t>(std::max(1, opt_.render_threads));
    while (inflight_.size() < ahead && next_ < entries_.size()) {
      const Entry e = entries_[next_++];
      const auto launch = opt_.render_threads > 1 ? std::launch::async : std::launch::deferred;
      inflight_.push_back(std::async(launch, [this, e] { return render(e); }));
    }
  }

  SourceMessage render(const Entry& e) const {
    SourceMessage m;
    m.stamp = e.arrival;
    m.calibration = calib_;
    if (e.camera < 0) {
      m.scan = std::make_shared<SequenceScan>(sim_.render_scan(e.index));
      m.frame_id = fmt::format("{:06d}", e.index);
    } else {
      m.image = std::make_shared<SequenceImage>(
          sim_.render_image(static_cast<std::size_t>(e.camera), e.index));
      m.frame_id = fmt::format("{:06d}", e.index);
    }
    return m;
  }

  const sim::Simulator& sim_;
  SimulatorSourceOptions opt_;
  std::shared_ptr<SequenceCalibration> calib_;
  std::vector<Entry> entries_;
  std::size_t next_ = 0;
  std::deque<std::future<SourceMessage>> inflight_;
  sim::GtVoxelAccumulator gt_;
  GtVoxelMap gt_map_;
  bool gt_done_ = false;
};

}  // namespace

std::unique_ptr<Source> make_simulator_source(const sim::Simulator& simulator,
                                              SimulatorSourceOptions options) {
  return std::make_unique<SimulatorSource>(simulator, options);
}

}  // namespace semfuse::pipeline
