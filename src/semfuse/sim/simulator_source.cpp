#include <fmt/format.h>

#include <algorithm>
#include <deque>
#include <future>

#include "semfuse/sim/simulator_source.hpp"

#include "semfuse/sim/simulator.hpp"

namespace semfuse::sim {

namespace {

struct Entry {
  Stamp arrival = 0;  ///< when the message is complete (scan: end of sweep)
  int camera = -1;    ///< −1 = LiDAR
  std::size_t index = 0;
};

class SimulatorSource final : public data::Source {
 public:
  SimulatorSource(const Simulator& s, SimulatorSourceOptions o, bool scans_only = false)
      : sim_(s),
        opt_(o),
        scans_only_(scans_only),
        calib_(std::make_shared<data::RigCalibration>(s.calibration())) {
    const Stamp sweep = s.calibration().lidar.sweep_duration_ns();
    const Stamp end = o.seconds > 0 ? s.config().start_stamp + from_seconds(o.seconds)
                                    : std::numeric_limits<Stamp>::max();
    for (std::size_t i = 0; i < s.num_scans(); ++i) {
      if (s.scan_stamps()[i] + sweep <= end)
        entries_.push_back({s.scan_stamps()[i] + sweep, -1, i});
    }
    for (std::size_t c = 0; c < (scans_only ? 0 : s.num_cameras()); ++c) {
      for (std::size_t i = 0; i < s.num_images(c); ++i) {
        if (s.image_stamps(c)[i] <= end) {
          entries_.push_back({s.image_stamps(c)[i], static_cast<int>(c), i});
        }
      }
    }
    std::stable_sort(entries_.begin(), entries_.end(), [](const Entry& a, const Entry& b) {
      return a.arrival != b.arrival ? a.arrival < b.arrival : a.camera < b.camera;
    });
  }

  ~SimulatorSource() override {
    for (auto& f : inflight_) {
      if (f.valid()) f.wait();
    }
  }

  std::optional<data::SourceMessage> next() override {
    fill();
    if (inflight_.empty()) return std::nullopt;
    data::SourceMessage m = inflight_.front().get();
    inflight_.pop_front();
    fill();
    return m;
  }

  std::shared_ptr<const data::RigCalibration> calibration() const override { return calib_; }
  const Trajectory& trajectory() const override { return sim_.trajectory(); }
  std::unique_ptr<data::Source> scan_pass() const override {
    return std::make_unique<SimulatorSource>(sim_, opt_, true);
  }
  std::size_t size_hint() const override { return entries_.size(); }
  bool has_ground_truth() const override { return true; }
  bool simulated() const override { return true; }
  std::string description() const override {
    return fmt::format(
        "simulated scene (seed {}, {:.1f} s, {} messages{})", sim_.config().seed,
        opt_.seconds > 0 ? std::min(opt_.seconds, sim_.config().seconds) : sim_.config().seconds,
        entries_.size(), scans_only_ ? ", scans only" : "");
  }

 private:
  void fill() {
    const std::size_t ahead = static_cast<std::size_t>(std::max(1, opt_.render_threads));
    while (inflight_.size() < ahead && next_ < entries_.size()) {
      const Entry e = entries_[next_++];
      const auto launch = opt_.render_threads > 1 ? std::launch::async : std::launch::deferred;
      inflight_.push_back(std::async(launch, [this, e] { return render(e); }));
    }
  }

  data::SourceMessage render(const Entry& e) const {
    data::SourceMessage m;
    m.stamp = e.arrival;
    m.calibration = calib_;
    if (e.camera < 0) {
      m.scan = std::make_shared<data::LidarScan>(sim_.render_scan(e.index));
      m.frame_id = fmt::format("{:06d}", e.index);
    } else {
      m.image = std::make_shared<data::CameraFrame>(
          sim_.render_image(static_cast<std::size_t>(e.camera), e.index));
      m.frame_id = fmt::format("{:06d}", e.index);
    }
    return m;
  }

  const Simulator& sim_;
  SimulatorSourceOptions opt_;
  bool scans_only_ = false;
  std::shared_ptr<data::RigCalibration> calib_;
  std::vector<Entry> entries_;
  std::size_t next_ = 0;
  std::deque<std::future<data::SourceMessage>> inflight_;
};

}  // namespace

std::unique_ptr<data::Source> make_simulator_source(const Simulator& simulator,
                                                    SimulatorSourceOptions options) {
  return std::make_unique<SimulatorSource>(simulator, options);
}

}  // namespace semfuse::sim
