#include "semfuse/pipeline/runtime.hpp"

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <deque>
#include <iterator>
#include <limits>
#include <mutex>
#include <span>
#include <thread>

#include <sys/resource.h>
#include <sys/syscall.h>
#include <unistd.h>

#include "semfuse/core/error.hpp"
#include "semfuse/core/hash.hpp"
#include "semfuse/core/scan_poses.hpp"
#include "semfuse/core/voxel_key.hpp"
#include "semfuse/fusion/camera_coverage.hpp"
#include "semfuse/fusion/cloud_fusion.hpp"
#include "semfuse/fusion/image_fusion.hpp"
#include "semfuse/map/observation_weights.hpp"
#include "semfuse/map/semantic_map.hpp"
#include "semfuse/pipeline/bounded_queue.hpp"
#include "semfuse/pipeline/stage_stats.hpp"

namespace semfuse::pipeline {
namespace fs = std::filesystem;

namespace {

constexpr Stamp kMinStamp = std::numeric_limits<Stamp>::min();
/// Extra room of the sinks' queue in real-time mode (one scan and the frames around it).
constexpr std::size_t kSinkBurst = 8;
/// Real time: a map update re-sends at least this many voxels of dropped updates (at most as
/// many as the scan's own voxels when those are more).
constexpr std::size_t kMinResend = 4096;
/// Offline: sink items (fused clouds, frames, map updates) the source may be ahead by.
constexpr std::size_t kOfflineSinkBacklog = 16;
/// Real time: how much lower the output thread's OS priority is (nice increment).
constexpr int kSinkNiceIncrement = 10;

/// Lowers the calling thread's scheduling priority by `increment` nice levels (Linux: the nice
/// value is per thread). Best effort: needs no privileges, and a failure changes nothing else.
void lower_this_thread_priority(int increment) {
  const auto tid = static_cast<id_t>(::syscall(SYS_gettid));
  errno = 0;
  const int now = ::getpriority(PRIO_PROCESS, tid);
  if (errno != 0) return;
  (void)::setpriority(PRIO_PROCESS, tid, std::min(19, now + increment));
}

/// One camera frame moving through the pipeline.
struct Frame {
  std::size_t seq = 0;
  std::size_t camera = 0;  ///< index into the calibration's cameras
  bool thermal = false;
  std::string id;
  std::shared_ptr<const data::RigCalibration> calib;
  std::shared_ptr<const Trajectory> traj;  ///< poses pushed before this frame
  std::shared_ptr<data::CameraFrame> image;
  std::shared_ptr<ProbabilityImage> probabilities;     ///< image segmentation output
  std::shared_ptr<std::vector<Detection>> detections;  ///< detector output
  std::atomic<int> pending{0};                         ///< perception stages still to finish
};
using FramePtr = std::shared_ptr<Frame>;

/// End-to-end latencies of one kind of delivery (fused clouds, map updates): from a scan's push
/// to its result at the sinks, and the wall times of the first and the last delivery.
struct Deliveries {
  explicit Deliveries(std::string name) : stats(std::move(name)) {}
  /// One delivery at `at` of a scan pushed at `pushed`; returns the latency (ms).
  double record(std::chrono::steady_clock::time_point at,
                std::chrono::steady_clock::time_point pushed,
                std::chrono::steady_clock::time_point run_start) {
    const double now_s = std::chrono::duration<double>(at - run_start).count();
    if (stats.processed() == 0) first_s = now_s;
    last_s = now_s;
    const double ms = std::chrono::duration<double, std::milli>(at - pushed).count();
    stats.record(ms, 0.0);
    return ms;
  }
  [[nodiscard]] eval::EndToEndTiming summary() const {
    return eval::summarize_end_to_end(stats.latency_sample(), stats.processed(), first_s, last_s);
  }

  StageStats stats;  ///< latency only (bounded sample for hours-long runs)
  double first_s = 0.0, last_s = 0.0;
};

/// One LiDAR scan moving through the pipeline.
struct Scan {
  std::size_t seq = 0;
  std::string id;
  std::shared_ptr<const data::RigCalibration> calib;
  std::shared_ptr<const Trajectory> traj;  ///< poses pushed before this scan
  std::shared_ptr<data::LidarScan> scan;
  std::shared_ptr<ClassProbabilities> lidar;     ///< LiDAR segmentation output (may be null)
  Stamp t_mid = 0;                               ///< mid-sweep time: images are matched to it
  std::chrono::steady_clock::time_point pushed;  ///< when Runtime::push received it
};
using ScanPtr = std::shared_ptr<Scan>;

/// A fused scan on its way to the sinks and the map. The cloud stage fills everything but
/// `changed` and hands it to both at once: from then on the sink and the map stage only read it,
/// and the map stage writes `changed` before it hands the map update on.
struct CloudOut {
  ScanPtr scan;
  fusion::CloudFusionResult fused;
  std::vector<FramePtr> frames;  ///< the camera frames used (kept alive for evaluation)
  std::vector<fusion::CameraObservation> observations;
  PointCloud points_W;  ///< the scan in W (cloud stage, when the map or a sink needs it)
  bool have_points_W = false;
  WorkTime world_time;  ///< of computing points_W (the map's share of eq. 1, counted as map time)
  std::shared_ptr<const std::vector<map::VoxelInfo>> changed;  ///< map voxels after integration
  fusion::CameraCoverage coverage;  ///< of the RGB cameras' field of view (cloud stage)
  /// A map update that only re-sends voxels of dropped updates (the end-of-run flush): no
  /// scan of its own, no latency sample.
  bool resend = false;
  std::size_t resent_voxels = 0;  ///< of `changed`, voxels of dropped updates sent again
};
using CloudPtr = std::shared_ptr<CloudOut>;

/// A fused (or only segmented) RGB frame on its way to the sink.
struct ImageOut {
  FramePtr frame;
  std::shared_ptr<fusion::ImageFusionResult> fused;  ///< null when image fusion is off
  std::vector<Detection> thermal_detections;
  bool have_thermal = false;
};
using ImagePtr = std::shared_ptr<ImageOut>;

/// One delivery of the sink stage: a fused scan (on_scan), the map after a scan (on_map) or a
/// frame (on_frame). A scan goes to the sinks as soon as it is fused and its map update follows
/// once the map stage has integrated it, so the map never delays the fused cloud.
struct SinkItem {
  CloudPtr cloud;  ///< on_scan
  CloudPtr map;    ///< on_map (the same CloudOut, after integration)
  ImagePtr image;  ///< on_frame

  static SinkItem scan(CloudPtr c) { return {std::move(c), nullptr, nullptr}; }
  static SinkItem map_update(CloudPtr c) { return {nullptr, std::move(c), nullptr}; }
  static SinkItem frame(ImagePtr i) { return {nullptr, nullptr, std::move(i)}; }
  /// Real time: scans go first, then map updates, then frames; a full queue drops the oldest
  /// frame, else the oldest map update, a scan last (map updates in the scans' lane pushed
  /// scans out when the outputs fell behind).
  [[nodiscard]] int priority() const { return cloud ? 2 : (map ? 1 : 0); }
};

/// What a consumer takes from a camera frame (the cloud stage: the segmentation, boxes when
/// cloud fusion fuses them; image fusion: the thermal camera's boxes).
struct FrameTakes {
  bool segmentation = false;
  bool boxes = false;
};

/// Per-camera store of completed frames, with the watermarks that make offline selection
/// deterministic.
struct CameraState {
  std::deque<FramePtr> done;  ///< completed frames, stamp order
  std::size_t emitted = 0, completed = 0;
  Stamp completed_until = kMinStamp;
  /// Stamps of the emitted frames (pruned with `done`): how long the camera was silent before a
  /// scan is measured from the last frame at or before the scan, whatever the source has
  /// emitted since (the reader may be past the end of a gap before the scan is fused).
  std::deque<Stamp> emitted_stamps;
  bool dropout_warned = false;

  /// The newest emitted stamp at or before t; kMinStamp when none is known.
  [[nodiscard]] Stamp last_emitted_until(Stamp t) const {
    Stamp best = kMinStamp;
    for (const Stamp s : emitted_stamps) {
      if (s <= t) best = std::max(best, s);
    }
    return best;
  }
};

}  // namespace

struct Runtime::Impl {
  config::PipelineConfig cfg;
  Taxonomy tax;
  data::PerceptionModels& models;
  RuntimeOptions options;
  std::size_t C;
  bool threaded;
  bool realtime;
  Stamp tolerance_ns;
  std::vector<Sink*> sinks;
  bool started = false;

  std::shared_ptr<const data::RigCalibration> calib0;
  std::vector<std::size_t> cams;           ///< cameras in use (indices into calib0->cameras)
  std::vector<std::size_t> coverage_cams;  ///< segmented cameras whose view coverage is counted
  std::vector<bool> cam_used;

  // Trajectory: a snapshot shared by the messages pushed after it; poses pushed one at a time
  // are appended to a new snapshot when the next message is pushed.
  std::mutex traj_mutex;
  std::shared_ptr<const Trajectory> traj = std::make_shared<Trajectory>();
  std::vector<StampedPose> pending_poses;

  // Stages.
  std::unique_ptr<fusion::CloudFusion> cloud_fusion, overlay_fusion;
  FrameTakes cloud_takes{true, false};  ///< what a scan takes from each camera's frames
  std::vector<std::unique_ptr<fusion::ImageFusion>> image_fusion;  ///< per camera
  std::unique_ptr<map::SemanticMap> semantic_map;
  map::ObservationWeighting map_weighting;
  std::vector<float> map_weights;  ///< scratch of the map stage (one thread at a time)

  // Statistics.
  StageStats st_lidar{"lidar_segmentation"}, st_seg{"image_segmentation"}, st_det{"rgb_detection"},
      st_therm{"thermal_detection"}, st_cloud{"cloud_fusion"}, st_ifuse{"image_fusion"},
      st_map{"map"}, st_sink{"evaluation_output"};
  // Scan push → fused cloud at the sinks, and → its map update at the sinks (sink thread only).
  Deliveries to_cloud{"scan_to_cloud"}, to_map{"scan_to_map"};
  Stamp first_scan_mid = kMinStamp;  ///< the first fused scan's mid-time (cloud stage only)
  fusion::CameraCoverage coverage_total;

  // Queues (threaded mode).
  std::unique_ptr<BoundedQueue<ScanPtr>> q_lidar, q_cloud;
  std::unique_ptr<BoundedQueue<FramePtr>> q_seg, q_det, q_therm, q_ifuse;
  std::unique_ptr<BoundedQueue<CloudPtr>> q_map;
  std::unique_ptr<BoundedQueue<SinkItem>> q_sink;

  // Camera store.
  std::mutex store_mutex;
  std::condition_variable store_cv;
  std::vector<CameraState> cam_state;
  Stamp source_watermark = kMinStamp;
  bool source_done = false;
  Stamp consumed_cloud = kMinStamp, consumed_ifuse = kMinStamp;

  // Serial mode pending work.
  std::deque<ScanPtr> serial_scans;
  std::deque<FramePtr> serial_frames;

  // Sink thread only.
  std::uint64_t digest_cloud = kFnv1aOffset, digest_image = kFnv1aOffset;
  std::chrono::steady_clock::time_point run_start, last_stats;
  double cpu_start = 0.0;
  std::vector<std::thread> threads;
  std::atomic<std::size_t> scans_seen{0};
  std::size_t images_seen = 0;
  std::atomic<std::size_t> map_points_skipped{0};  // NaN / Inf / out of range / bad rows
  std::atomic<std::size_t> sink_scan_drops{0}, sink_map_drops{0};  // real time: the outputs' queue
  // Real time: the voxels whose map update the outputs' queue dropped (the dropped updates' lists,
  // taken as they are by the dropping thread, and keys not sent yet). Later map updates re-send
  // them in their current state, so that a sink mirroring the map (ROS map topic, viewer) misses
  // no voxel: without it, a voxel no later scan touched stayed missing.
  std::mutex map_carry_mutex;
  std::vector<std::shared_ptr<const std::vector<map::VoxelInfo>>> map_dropped;
  std::vector<std::uint64_t> map_carry;
  std::atomic<std::size_t> map_voxels_resent{0};
  ScanPtr last_map_scan;  // real time with map updates: map thread; read after it is joined

  // Warnings (any thread).
  std::mutex warn_mutex;
  std::vector<std::string> warnings;
  std::atomic<std::size_t> failures{0};

  Impl(config::PipelineConfig c, Taxonomy t, data::PerceptionModels& m, RuntimeOptions o)
      : cfg(std::move(c)),
        tax(std::move(t)),
        models(m),
        options(o),
        C(tax.size()),
        threaded(cfg.runtime.threads > 1),
        realtime(cfg.runtime.realtime),
        tolerance_ns(from_seconds(cfg.runtime.image_tolerance_s)) {
    ensure<InputError>(tax.ignore_label().has_value(),
                       "the taxonomy needs an ignore_in_eval class (e.g. 'unlabeled')");
  }

  void warn(const std::string& message) {
    spdlog::warn("{}", message);
    std::lock_guard lock(warn_mutex);
    if (warnings.size() < 200) warnings.push_back(message);
  }

  // ---------------------------------------------------------------- setup
  void setup(std::shared_ptr<const data::RigCalibration> calibration) {
    calib0 = std::move(calibration);
    ensure<InputError>(calib0 != nullptr, "the runtime was started without a rig calibration");
    cam_used.assign(calib0->cameras.size(), cfg.runtime.cameras.empty());
    for (const auto& name : cfg.runtime.cameras) {
      const auto k = calib0->find_camera(name);
      if (!k) {
        std::string names;
        for (const auto& c : calib0->cameras) names += (names.empty() ? "" : ", ") + c.name;
        fail<InputError>("runtime.cameras: the data has no camera '{}' (it has: {})", name,
                         names.empty() ? "none" : names);
      }
      cam_used[*k] = true;
    }
    for (std::size_t k = 0; k < cam_used.size(); ++k) {
      if (!cam_used[k]) continue;
      cams.push_back(k);
      if (calib0->cameras[k].kind == SensorKind::kRgb && seg_on() && cfg.modules.cloud_fusion)
        coverage_cams.push_back(k);
    }
    cam_state.resize(calib0->cameras.size());

    fusion::CloudFusionConfig cf = cfg.cloud_fusion;
    cf.threads = cfg.runtime.stage_threads;
    // Points no source informed are "unlabeled", not the arg-max of a uniform row (class 0).
    if (cf.unobserved_label < 0) cf.unobserved_label = *tax.ignore_label();
    if (!cf.class_w_img.empty()) {  // class names -> per-class eq. 2 weights
      cf.w_img_per_class.assign(C, cf.w_img);
      for (const auto& [name, w] : cf.class_w_img) {
        const std::optional<Label> l = tax.find(name);
        ensure<InputError>(l.has_value(),
                           "cloud_fusion.class_w_img: '{}' is not a class of the taxonomy '{}'",
                           name, tax.name());
        cf.w_img_per_class[*l] = w;
      }
    }
    if (cfg.modules.cloud_fusion) {
      cf.fuse_detections =
          cf.fuse_detections && (cfg.modules.rgb_detection || cfg.modules.thermal_detection);
      cloud_fusion = std::make_unique<fusion::CloudFusion>(cf, C);
      cloud_takes.boxes = cf.fuse_detections;
    }
    if (options.image_overlay) {
      fusion::CloudFusionConfig ef = cf;
      ef.fuse_detections = false;
      ef.threads = 1;
      overlay_fusion = std::make_unique<fusion::CloudFusion>(ef, C);
    }
    fusion::ImageFusionConfig ifc = cfg.image_fusion;
    ifc.threads = cfg.runtime.stage_threads;
    if (ifc.smoothing_alpha.empty()) ifc.smoothing_alpha = tax.smoothing_alphas();
    if (cfg.modules.image_fusion) {
      for (std::size_t k = 0; k < calib0->cameras.size(); ++k) {
        image_fusion.push_back(std::make_unique<fusion::ImageFusion>(ifc, C));
      }
    }
    if (cfg.modules.map) {
      map::MapConfig mc = cfg.map;
      mc.num_threads = cfg.runtime.stage_threads;
      semantic_map = std::make_unique<map::SemanticMap>(mc, C);
      map_weighting = cfg.map_weighting;
      if (map_weighting.enabled) map::validate_weighting(map_weighting);
    }
    const std::size_t qcap = static_cast<std::size_t>(realtime ? cfg.runtime.realtime_queue_capacity
                                                               : cfg.runtime.queue_capacity);
    const std::size_t unbounded = std::numeric_limits<std::size_t>::max() / 2;
    // Offline: queues behind a join (cloud, image fusion) and after fusion are unbounded, so a
    // fusion stage waiting for later images can never block the stages that produce them.
    q_lidar = std::make_unique<BoundedQueue<ScanPtr>>(qcap);
    q_seg = std::make_unique<BoundedQueue<FramePtr>>(qcap);
    q_det = std::make_unique<BoundedQueue<FramePtr>>(qcap);
    q_therm = std::make_unique<BoundedQueue<FramePtr>>(qcap);
    q_cloud = std::make_unique<BoundedQueue<ScanPtr>>(realtime ? qcap : unbounded);
    q_ifuse = std::make_unique<BoundedQueue<FramePtr>>(realtime ? qcap : unbounded);
    // Real time: every queue is bounded, the map's and the sinks' too, so a stage that falls
    // behind drops (counted) instead of growing a backlog of latency and memory without end (the
    // soak test found the map queue growing by 350 MiB a minute on an overloaded machine). The
    // sinks get a few items more: results arrive in bursts (a scan and several frames at once).
    q_map = std::make_unique<BoundedQueue<CloudPtr>>(realtime ? qcap : unbounded);
    // Real time: clouds before map updates before images (a fused cloud does not wait behind
    // frames being written), and a full queue drops images first, clouds last. Offline: one
    // FIFO, nothing dropped.
    q_sink = realtime ? std::make_unique<BoundedQueue<SinkItem>>(
                            qcap + kSinkBurst, [](const SinkItem& s) { return s.priority(); })
                      : std::make_unique<BoundedQueue<SinkItem>>(unbounded);
  }

  [[nodiscard]] bool lidar_on() const { return cfg.modules.lidar_segmentation && models.lidar; }
  [[nodiscard]] bool seg_on() const { return cfg.modules.image_segmentation && models.image; }
  [[nodiscard]] bool det_on() const {
    return cfg.modules.rgb_detection && models.rgb_detector != nullptr;
  }
  [[nodiscard]] bool therm_on() const {
    return cfg.modules.thermal_detection && models.thermal_detector != nullptr;
  }

  // ---------------------------------------------------------------- perception
  void run_lidar(const ScanPtr& s) {
    StageTimer timer(st_lidar);
    try {
      s->lidar = std::make_shared<ClassProbabilities>(models.lidar->segment(*s->scan, *s->calib));
      timer.finish();
    } catch (const std::exception& e) {
      st_lidar.add_failure();
      ++failures;
      warn(fmt::format("LiDAR segmentation failed on scan {}: {} (fusing without it)", s->id,
                       e.what()));
    }
  }

  void run_seg(const FramePtr& f) {
    StageTimer timer(st_seg);
    try {
      f->probabilities = std::make_shared<ProbabilityImage>(
          models.image->segment(*f->image, f->calib->cameras[f->camera]));
      timer.finish();
    } catch (const std::exception& e) {
      st_seg.add_failure();
      ++failures;
      warn(fmt::format("image segmentation failed on {} frame {}: {}", f->image->camera, f->id,
                       e.what()));
    }
    part_done(f);
  }

  void run_det(const FramePtr& f, bool thermal) {
    StageStats& st = thermal ? st_therm : st_det;
    StageTimer timer(st);
    try {
      data::DetectionModel& m = thermal ? *models.thermal_detector : *models.rgb_detector;
      f->detections = std::make_shared<std::vector<Detection>>(
          m.detect(*f->image, f->calib->cameras[f->camera]));
      timer.finish();
    } catch (const std::exception& e) {
      st.add_failure();
      ++failures;
      warn(fmt::format("detection failed on {} frame {}: {}", f->image->camera, f->id, e.what()));
    }
    part_done(f);
  }

  /// One perception stage of a frame finished (or dropped it); the last one completes the frame.
  void part_done(const FramePtr& f) {
    if (f->pending.fetch_sub(1) != 1) return;
    {
      std::lock_guard lock(store_mutex);
      CameraState& cs = cam_state[f->camera];
      auto it = cs.done.end();
      while (it != cs.done.begin() && (*(it - 1))->image->stamp > f->image->stamp) --it;
      cs.done.insert(it, f);
      ++cs.completed;
      cs.completed_until = std::max(cs.completed_until, f->image->stamp);
      prune_locked();
    }
    store_cv.notify_all();
    if (f->thermal) return;
    if (cfg.modules.image_fusion) {
      if (threaded) {
        push(*q_ifuse, f, st_ifuse);
      } else {
        serial_frames.push_back(f);
      }
    } else {
      auto item = std::make_shared<ImageOut>();
      item->frame = f;
      to_sink(SinkItem::frame(item));
    }
  }

  /// Drops frames no consumer can still select.
  void prune_locked() {
    // Only consumers that can still select frames bound what is kept: the cloud stage (once
    // scans flow) and image fusion (thermal boxes). Without either, frames are dropped at once.
    Stamp horizon = std::numeric_limits<Stamp>::max();
    if (scans_seen.load() > 0) horizon = std::min(horizon, consumed_cloud);
    if (cfg.modules.image_fusion && thermal_camera()) horizon = std::min(horizon, consumed_ifuse);
    if (horizon == kMinStamp) return;
    if (horizon != std::numeric_limits<Stamp>::max()) horizon -= tolerance_ns + from_millis(50);
    for (auto& cs : cam_state) {
      // Keep at least the newest frame so a scan just behind still finds it.
      while (cs.done.size() > 1 && cs.done.front()->image->stamp < horizon) cs.done.pop_front();
      // The newest stamp before the horizon stays: it measures a silence that starts there.
      while (cs.emitted_stamps.size() > 1 && cs.emitted_stamps[1] < horizon) {
        cs.emitted_stamps.pop_front();
      }
    }
  }

  /// Offline readiness of camera k for selections up to time t (everything with stamp ≤ t that
  /// will ever exist has completed).
  [[nodiscard]] bool ready_locked(std::size_t k, Stamp t) const {
    const CameraState& cs = cam_state[k];
    // Frames of one camera complete in emission (= stamp) order, so a completed frame at or after
    // t means every frame up to t is final; otherwise all emitted frames must be done and the
    // source must have moved past t (it emits in stamp order).
    if (cs.completed_until != kMinStamp && cs.completed_until >= t) return true;
    return cs.completed == cs.emitted && (source_done || source_watermark > t);
  }

  /// Nearest completed frame of camera k within the tolerance of t that has what the consumer
  /// takes, a segmentation before boxes alone: in real time a frame whose segmentation was dropped
  /// still completes with its boxes, and taking it because it was nearest cost a scan that
  /// camera's contribution although a segmented frame lay within the tolerance (about one scan in
  /// twenty per camera, the real-time coverage gap below the offline ceiling).
  [[nodiscard]] FramePtr nearest_locked(std::size_t k, Stamp t, FrameTakes takes) const {
    FramePtr segmented, boxed;
    Stamp segmented_dt = std::numeric_limits<Stamp>::max(), boxed_dt = segmented_dt;
    for (const auto& f : cam_state[k].done) {
      const Stamp dt = std::abs(f->image->stamp - t);
      if (dt > tolerance_ns) continue;
      if (takes.segmentation && f->probabilities && dt < segmented_dt) {
        segmented = f;
        segmented_dt = dt;
      }
      if (takes.boxes && f->detections && dt < boxed_dt) {
        boxed = f;
        boxed_dt = dt;
      }
    }
    return segmented ? segmented : boxed;
  }

  template <typename T, typename S>
  void push(BoundedQueue<T>& q, T item, S& stats) {
    if (realtime) {
      q.push_drop_oldest(std::move(item), [&](T dropped) { on_drop(std::move(dropped), stats); });
    } else {
      q.push_blocking(std::move(item));
    }
  }

  void on_drop(FramePtr f, StageStats& stats) {
    stats.add_drop();
    if (&stats != &st_ifuse) part_done(f);
  }
  void on_drop(ScanPtr, StageStats& stats) { stats.add_drop(); }
  void on_drop(CloudPtr, StageStats& stats) { stats.add_drop(); }
  void on_drop(SinkItem item, StageStats& stats) {
    stats.add_drop();
    if (item.cloud) ++sink_scan_drops;
    if (item.map) {
      ++sink_map_drops;
      if (item.map->changed) {
        std::lock_guard lock(map_carry_mutex);
        map_dropped.push_back(item.map->changed);
      }
    }
  }

  /// The voxel keys that dropped map updates left to re-send, sorted, each once (and no longer
  /// held). Called on the map thread, which also does the packing.
  std::vector<std::uint64_t> take_map_carry() {
    std::vector<std::uint64_t> keys;
    std::vector<std::shared_ptr<const std::vector<map::VoxelInfo>>> dropped;
    {
      std::lock_guard lock(map_carry_mutex);
      keys.swap(map_carry);
      dropped.swap(map_dropped);
    }
    for (const auto& changed : dropped) {
      for (const map::VoxelInfo& v : *changed) {
        keys.push_back(pack_voxel_key(v.index.x(), v.index.y(), v.index.z()));
      }
    }
    std::sort(keys.begin(), keys.end());
    keys.erase(std::unique(keys.begin(), keys.end()), keys.end());
    return keys;
  }
  /// Keys taken but not sent (budget, or a failure) go back.
  void return_map_carry(std::span<const std::uint64_t> keys) {
    if (keys.empty()) return;
    std::lock_guard lock(map_carry_mutex);
    map_carry.insert(map_carry.end(), keys.begin(), keys.end());
  }

  void to_sink(SinkItem item) {
    if (threaded) {
      push(*q_sink, std::move(item), st_sink);
    } else {
      sink(item);
    }
  }

  // ---------------------------------------------------------------- cloud fusion
  /// Waits (offline, threaded) until every camera is final around the scan's time.
  void wait_cameras(Stamp t) {
    if (realtime || !threaded) return;
    std::unique_lock lock(store_mutex);
    store_cv.wait(lock, [&] {
      for (const auto k : cams) {
        if (!ready_locked(k, t + tolerance_ns)) return false;
      }
      return true;
    });
  }

  [[nodiscard]] bool cameras_ready(Stamp t) {
    std::lock_guard lock(store_mutex);
    for (const auto k : cams) {
      if (!ready_locked(k, t + tolerance_ns)) return false;
    }
    return true;
  }

  void process_scan(const ScanPtr& s) {
    wait_cameras(s->t_mid);
    auto outp = std::make_shared<CloudOut>();
    outp->scan = s;
    {
      std::lock_guard lock(store_mutex);
      if (first_scan_mid == kMinStamp) first_scan_mid = s->t_mid;
      for (const auto k : cams) {
        FramePtr f = nearest_locked(k, s->t_mid, cloud_takes);
        CameraState& cs = cam_state[k];
        const auto& cc = s->calib->cameras[k];
        if (!f) {
          const Stamp last = cs.last_emitted_until(s->t_mid);
          const double silent = to_seconds(s->t_mid - (last == kMinStamp ? first_scan_mid : last));
          if (!cs.dropout_warned && silent > cfg.runtime.sensor_timeout_s) {
            cs.dropout_warned = true;
            warn_camera_silent(
                cc, fmt::format("{} around scan {}: fusing without it",
                                last == kMinStamp
                                    ? fmt::format("the whole run so far ({:.1f} s)", silent)
                                    : fmt::format("{:.1f} s", silent),
                                s->id));
          }
          continue;
        }
        if (cs.dropout_warned) {
          cs.dropout_warned = false;
          spdlog::info("camera '{}' is back at scan {}", cc.name, s->id);
        }
        outp->frames.push_back(f);
        fusion::CameraObservation o;
        o.name = cc.name;
        o.camera = cc.camera;
        o.T_B_C = cc.T_B_C;
        o.stamp = f->image->stamp;
        o.probabilities = f->probabilities.get();
        o.detections = f->detections.get();
        outp->observations.push_back(o);
      }
      consumed_cloud = std::max(consumed_cloud, s->t_mid);
      prune_locked();
    }
    const PointCloud& pts = s->scan->cloud;
    if (cloud_fusion) {
      StageTimer timer(st_cloud);
      try {
        cloud_fusion->fuse_into(pts, s->lidar.get(), *s->traj, s->calib->T_B_L, outp->observations,
                                &outp->fused);
        timer.finish();
        if (!coverage_cams.empty()) {
          const auto& c = cfg.cloud_fusion;
          outp->coverage = fusion::camera_coverage(outp->fused.cloud, *s->calib, coverage_cams,
                                                   c.min_range_m, c.max_range_m, c.min_depth_m);
        }
      } catch (const std::exception& e) {
        st_cloud.add_failure();
        ++failures;
        warn(fmt::format("cloud fusion failed on scan {}: {} (skipped)", s->id, e.what()));
        return;
      }
    } else {
      SemanticCloud& c = outp->fused.cloud;
      c.points = pts;
      if (s->lidar && s->lidar->rows() == pts.size()) {
        c.probabilities = *s->lidar;
        c.sources.assign(pts.size(), kSourceLidar);
      } else {
        c.probabilities.assign(pts.size(), C, 1.f / static_cast<float>(C));
        c.sources.assign(pts.size(), 0);
      }
      c.update_labels();
    }
    if (semantic_map || options.world_points) compute_world_points(*outp);
    // The fused cloud is a result of its own: the sinks get it now, the map integrates it beside
    // them (on a slow 2-core machine the map took 50–70 ms of the scan-to-cloud latency when it
    // came first).
    to_sink(SinkItem::scan(outp));
    if (!semantic_map) return;
    if (threaded) {
      push(*q_map, outp, st_map);
    } else {
      process_map(outp);
    }
  }

  // ---------------------------------------------------------------- map
  /// The scan's points in the world frame, one pose per time bin (per-column motion
  /// compensation; the map's share of eq. 1).
  void transform_to_world(CloudOut& o) {
    const PointCloud& p = o.scan->scan->cloud;
    const Pose& T_B_L = o.scan->calib->T_B_L;
    o.points_W = PointCloud();
    o.points_W.frame_id = "world";
    o.points_W.stamp = p.stamp;
    o.points_W.x.resize(p.size());
    o.points_W.y.resize(p.size());
    o.points_W.z.resize(p.size());
    constexpr int kBins = 64;
    const TimeBins bins =
        p.has_time() ? TimeBins::over_sweep(o.scan->calib->lidar.sweep_duration_ns(), kBins)
                     : TimeBins::over_range(0, 0, 1);
    ScanPoses poses;
    poses.compute(p, bins, p.has_time() ? ScanPoses::BinTime::kCentre : ScanPoses::BinTime::kMean,
                  *o.scan->traj);
    std::vector<Eigen::Isometry3f> T(static_cast<std::size_t>(poses.bins()));
    for (int b = 0; b < poses.bins(); ++b) {
      if (poses.count(b) == 0) continue;
      const auto& T_W_B = poses.T_W_B(b);
      if (!T_W_B) {
        fail<RangeError>("the trajectory does not cover t = {} s (scan {}, time bin {})",
                         to_seconds(poses.stamp(b)), o.scan->id, b);
      }
      T[static_cast<std::size_t>(b)] = (*T_W_B * T_B_L).isometry3f();
    }
    for (std::size_t i = 0; i < p.size(); ++i) {
      const Eigen::Vector3f w = T[static_cast<std::size_t>(poses.bin_of(i))] * p.point(i);
      o.points_W.x[i] = w.x();
      o.points_W.y[i] = w.y();
      o.points_W.z[i] = w.z();
    }
    o.have_points_W = true;
  }

  /// points_W of the scan; a failure (the trajectory does not cover the sweep) leaves it out
  /// and the map skips the scan.
  void compute_world_points(CloudOut& o) {
    const Stopwatch watch;
    try {
      transform_to_world(o);
    } catch (const std::exception& e) {
      st_map.add_failure();
      ++failures;
      warn(semantic_map ? fmt::format("map integration failed on scan {}: {} (skipped)", o.scan->id,
                                      e.what())
                        : fmt::format("no world points for scan {}: {}", o.scan->id, e.what()));
    }
    o.world_time = watch.elapsed();
  }

  void process_map(const CloudPtr& o) {
    if (!o->have_points_W) return;  // compute_world_points said why
    try {
      StageTimer timer(st_map);
      timer.include(o->world_time);
      std::span<const float> weights;
      if (map_weighting.enabled) {
        // Ranges in the LiDAR frame; the camera bits tell which points a camera confirmed.
        // Without a segmented camera fused into the clouds no point can have one: then the
        // camera factor would only scale every weight alike, and is left out.
        const std::span<const std::uint16_t> sources =
            coverage_cams.empty() ? std::span<const std::uint16_t>{}
                                  : std::span<const std::uint16_t>(o->fused.cloud.sources);
        map::observation_weights(o->scan->scan->cloud, sources, map_weighting, map_weights);
        weights = map_weights;
      }
      const map::IntegrateResult res =
          semantic_map->integrate(o->points_W, o->fused.cloud.probabilities, weights, o->scan->seq,
                                  o->scan->scan->cloud.stamp);
      map_points_skipped += res.points_skipped();
      // The voxels a map update hands to the sinks (viewer, ROS) are the map stage's work too.
      if (options.map_updates) build_map_update(*o);
      timer.finish();
    } catch (const std::exception& e) {
      st_map.add_failure();
      ++failures;
      warn(fmt::format("map integration failed on scan {}: {} (skipped)", o->scan->id, e.what()));
      return;
    }
    to_sink(SinkItem::map_update(o));
  }

  // ---------------------------------------------------------------- image fusion
  [[nodiscard]] std::optional<std::size_t> thermal_camera() const {
    for (const auto k : cams) {
      if (calib0->cameras[k].kind == SensorKind::kThermal) return k;
    }
    return std::nullopt;
  }

  [[nodiscard]] bool thermal_ready(Stamp t) {
    const auto th = thermal_camera();
    if (!th || realtime) return true;
    std::lock_guard lock(store_mutex);
    return ready_locked(*th, t + tolerance_ns);
  }

  void process_frame(const FramePtr& f) {
    const auto th = thermal_camera();
    const Stamp t = f->image->stamp;
    if (th && threaded && !realtime) {
      std::unique_lock lock(store_mutex);
      store_cv.wait(lock, [&] { return ready_locked(*th, t + tolerance_ns); });
    }
    auto item = std::make_shared<ImageOut>();
    item->frame = f;
    FramePtr tf;
    {
      std::lock_guard lock(store_mutex);
      if (th) tf = nearest_locked(*th, t, FrameTakes{false, true});  // image fusion: thermal boxes
      consumed_ifuse = std::max(consumed_ifuse, t);
      prune_locked();
    }
    if (f->probabilities && image_fusion.size() > f->camera) {
      const data::CameraCalibration& cc = f->calib->cameras[f->camera];
      fusion::ImageFusionInput in;
      in.stamp = t;
      in.rgb_camera = cc.camera;
      in.T_B_Crgb = cc.T_B_C;
      in.rgb_probabilities = f->probabilities.get();
      cv::Mat depth;
      if (!f->image->depth_mm.empty()) {
        depth = f->image->depth_mm;
        in.depth = &depth;
      }
      in.rgb_detections = f->detections.get();
      if (tf && tf->detections) {
        const data::CameraCalibration& tc = f->calib->cameras[tf->camera];
        in.thermal = fusion::ImageFusionInput::Thermal{tc.camera, tc.T_B_C, tf->image->stamp,
                                                       tf->detections.get()};
        item->thermal_detections = *tf->detections;
        item->have_thermal = true;
      }
      in.trajectory = f->traj.get();
      StageTimer timer(st_ifuse);
      try {
        auto r = std::make_shared<fusion::ImageFusionResult>();
        image_fusion[f->camera]->fuse(in, r.get());
        timer.finish();
        for (const auto& w : r->warnings) warn(fmt::format("image fusion ({}): {}", cc.name, w));
        item->fused = r;
      } catch (const std::exception& e) {
        st_ifuse.add_failure();
        ++failures;
        warn(fmt::format("image fusion failed on {} frame {}: {} (raw segmentation kept)", cc.name,
                         f->id, e.what()));
      }
    }
    to_sink(SinkItem::frame(item));
  }

  // ---------------------------------------------------------------- sinks
  /// `changed` of a map update: the voxels the scan's world points fall into, after integration,
  /// then voxels of dropped updates (real time), at most as many as the scan's own (at least
  /// kMinResend): a stalled sink must not make every update re-send the whole area it missed, on
  /// the map thread. The rest waits for later updates. A failure leaves the update without
  /// voxels (warned) and keeps the carried keys.
  void build_map_update(CloudOut& o) {
    std::vector<std::uint64_t> carried = take_map_carry();  // empty offline: nothing is dropped
    try {
      std::vector<std::uint64_t> own;
      semantic_map->add_voxel_keys(o.points_W, own);
      // Carried keys the scan did not touch, up to the budget.
      std::vector<std::uint64_t> extra;
      std::set_difference(carried.begin(), carried.end(), own.begin(), own.end(),
                          std::back_inserter(extra));
      const std::size_t budget = std::max(own.size(), kMinResend);
      if (extra.size() > budget) {
        return_map_carry(std::span(extra).subspan(budget));
        extra.resize(budget);
      }
      set_changed(o, own, extra);
      if (realtime) last_map_scan = o.scan;
    } catch (const std::exception& e) {
      return_map_carry(carried);
      warn(
          fmt::format("map update of scan {} failed: {} (sinks mirroring the map miss it until "
                      "later updates)",
                      o.scan->id, e.what()));
    }
  }

  /// o.changed: the voxels of `own`, then those of `resend` (counted in o.resent_voxels).
  void set_changed(CloudOut& o, std::span<const std::uint64_t> own,
                   std::span<const std::uint64_t> resend) const {
    const map::Horizon h = semantic_map->has_horizon(map::Horizon::infinite)
                               ? map::Horizon::infinite
                               : map::Horizon::window;
    auto out = std::make_shared<std::vector<map::VoxelInfo>>();
    semantic_map->voxels_at(own, h, *out);
    const std::size_t before = out->size();
    semantic_map->voxels_at(resend, h, *out);
    o.resent_voxels = out->size() - before;
    o.changed = std::move(out);
  }

  void sink(const SinkItem& item) {
    StageTimer timer(st_sink);
    try {
      if (item.cloud) deliver_cloud(*item.cloud);
      if (item.map) deliver_map(*item.map);
      if (item.image) deliver_image(*item.image);
      maybe_stats(false);
    } catch (const std::exception& e) {
      st_sink.add_failure();
      ++failures;
      warn(fmt::format("a sink failed: {}", e.what()));
    }
    timer.finish();
  }

  /// The cloud labelled by projecting the RGB segmentation only (no LiDAR, no boxes).
  std::optional<fusion::CloudFusionResult> image_overlay(const CloudOut& o) {
    if (!overlay_fusion) return std::nullopt;
    std::vector<fusion::CameraObservation> rgb_obs;
    for (const auto& ob : o.observations) {
      if (ob.probabilities) rgb_obs.push_back(ob);
    }
    if (rgb_obs.empty()) return std::nullopt;
    fusion::CloudFusionResult overlay;
    overlay_fusion->fuse_into(o.scan->scan->cloud, nullptr, *o.scan->traj, o.scan->calib->T_B_L,
                              rgb_obs, &overlay);
    return overlay;
  }

  void deliver_cloud(const CloudOut& o) {
    // The scan-to-cloud latency ends here, where the fused cloud reaches the sinks: before the
    // image overlay, which only the evaluation needs (the image_overlay_fov ablation; a flight
    // computes none) and which would otherwise count a second fusion of the scan.
    const auto at_sinks = std::chrono::steady_clock::now();
    const SemanticCloud& cloud = o.fused.cloud;
    digest_cloud = fnv1a(digest_cloud, cloud.labels.data(), cloud.labels.size());
    const std::optional<fusion::CloudFusionResult> overlay = image_overlay(o);
    const double latency_ms = to_cloud.record(at_sinks, o.scan->pushed, run_start);
    coverage_total += o.coverage;
    FusedScan fs;
    fs.seq = o.scan->seq;
    fs.latency_ms = latency_ms;
    fs.coverage = coverage_cams.empty() ? nullptr : &o.coverage;
    fs.id = o.scan->id;
    fs.calibration = o.scan->calib.get();
    fs.scan = o.scan->scan.get();
    fs.lidar = o.scan->lidar.get();
    fs.cloud = &cloud;
    fs.stats = cloud_fusion ? &o.fused.stats : nullptr;
    fs.observations = &o.observations;
    fs.image_overlay = overlay ? &overlay->cloud : nullptr;
    fs.points_W = o.have_points_W ? &o.points_W : nullptr;
    fs.trajectory = o.scan->traj.get();
    for (Sink* k : sinks) k->on_scan(fs);
  }

  void deliver_map(const CloudOut& o) {
    if (!o.resend) (void)to_map.record(std::chrono::steady_clock::now(), o.scan->pushed, run_start);
    map_voxels_resent += o.resent_voxels;
    MapUpdate u;
    u.scan_seq = o.scan->seq;
    u.stamp = o.scan->scan->cloud.stamp;
    u.points_W = o.resend ? nullptr : &o.points_W;
    u.changed = o.changed.get();
    u.resend = o.resend;
    for (Sink* k : sinks) k->on_map(u);
  }

  void deliver_image(ImageOut& o) {
    const Frame& f = *o.frame;
    std::vector<Label> raw_labels;
    const std::vector<Label>* labels = nullptr;
    if (f.probabilities) {
      if (o.fused) {
        labels = &o.fused->labels;
      } else {
        raw_labels = f.probabilities->argmax();
        labels = &raw_labels;
      }
      digest_image = fnv1a(digest_image, labels->data(), labels->size());
    }
    FusedFrame ff;
    ff.camera = f.camera;
    ff.id = f.id;
    ff.calibration = f.calib.get();
    ff.frame = f.image.get();
    ff.raw = f.probabilities.get();
    ff.fused = o.fused.get();
    ff.labels = labels;
    ff.detections = f.detections.get();
    ff.thermal_detections = o.have_thermal ? &o.thermal_detections : nullptr;
    ff.trajectory = f.traj.get();
    for (Sink* k : sinks) k->on_frame(ff);
  }

  [[nodiscard]] StageTable stage_table() const {
    StageTable t;
    t.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - run_start).count();
    const auto add = [&](const StageStats& s, bool on) {
      if (on) t.stages.push_back(s.summary(t.wall_s));
    };
    add(st_lidar, lidar_on());
    add(st_seg, seg_on());
    add(st_det, det_on());
    add(st_therm, therm_on());
    add(st_cloud, cloud_fusion != nullptr);
    add(st_ifuse, cfg.modules.image_fusion && seg_on());
    add(st_map, semantic_map != nullptr);
    add(st_sink, true);
    return t;
  }

  /// on_stats every options.stats_interval_s (force: now).
  void maybe_stats(bool force) {
    const auto now = std::chrono::steady_clock::now();
    if (!force &&
        std::chrono::duration<double>(now - last_stats).count() < options.stats_interval_s)
      return;
    last_stats = now;
    const StageTable t = stage_table();
    for (Sink* k : sinks) k->on_stats(t);
  }

  // ---------------------------------------------------------------- source loop
  /// The trajectory snapshot for a message pushed now (appends poses pushed since the last one).
  std::shared_ptr<const Trajectory> trajectory_now() {
    std::lock_guard lock(traj_mutex);
    if (!pending_poses.empty()) {
      // Copy only the poses within the history (plus one before it, for interpolation), so a
      // snapshot costs O(history), not O(run length).
      const Stamp cutoff = pending_poses.back().stamp - from_seconds(options.pose_history_s);
      const auto& old = traj->poses();
      auto first = std::lower_bound(old.begin(), old.end(), cutoff,
                                    [](const StampedPose& p, Stamp t) { return p.stamp < t; });
      if (first != old.begin()) --first;
      auto next =
          std::make_shared<Trajectory>(std::vector<StampedPose>(first, old.end()), traj->config());
      for (const auto& sp : pending_poses) next->push_back(sp.stamp, sp.T_W_B);
      pending_poses.clear();
      traj = std::move(next);
    }
    return traj;
  }

  void emit(const data::SourceMessage& m) {
    auto calib = m.calibration ? m.calibration : calib0;
    if (m.scan) {
      ++scans_seen;
      auto s = std::make_shared<Scan>();
      s->seq = scans_seen.load() - 1;
      s->id = m.frame_id.empty() ? fmt::format("{:06d}", m.scan->index) : m.frame_id;
      s->calib = calib;
      s->traj = trajectory_now();
      s->scan = m.scan;
      s->pushed = std::chrono::steady_clock::now();
      s->t_mid = m.scan->cloud.has_time()
                     ? m.scan->cloud.stamp + calib->lidar.sweep_duration_ns() / 2
                     : m.scan->cloud.stamp;
      if (threaded) {
        if (lidar_on()) {
          push(*q_lidar, s, st_lidar);
        } else {
          push(*q_cloud, s, st_cloud);
        }
      } else {
        if (lidar_on()) run_lidar(s);
        serial_scans.push_back(s);
      }
    } else if (m.image) {
      const auto k = calib->find_camera(m.image->camera);
      if (k && *k < cam_used.size() && cam_used[*k]) emit_image(m, calib, *k);
    }
    {
      std::lock_guard lock(store_mutex);
      source_watermark = std::max(source_watermark, m.stamp);
    }
    store_cv.notify_all();
  }

  void emit_image(const data::SourceMessage& m,
                  const std::shared_ptr<const data::RigCalibration>& calib, std::size_t cam) {
    {
      const std::optional<std::size_t> k = cam;
      ++images_seen;
      auto f = std::make_shared<Frame>();
      f->seq = images_seen - 1;
      f->camera = *k;
      f->thermal = calib->cameras[*k].kind == SensorKind::kThermal;
      f->id = m.frame_id.empty() ? fmt::format("{:06d}", m.image->index) : m.frame_id;
      f->calib = calib;
      f->traj = trajectory_now();
      f->image = m.image;
      const bool seg = !f->thermal && seg_on();
      const bool det = f->thermal ? therm_on() : det_on();
      f->pending = (seg ? 1 : 0) + (det ? 1 : 0) + 1;  // +1: released below
      {
        std::lock_guard lock(store_mutex);
        CameraState& cs = cam_state[*k];
        ++cs.emitted;
        cs.emitted_stamps.push_back(m.image->stamp);
      }
      if (threaded) {
        if (seg) push(*q_seg, f, st_seg);
        if (det) push(f->thermal ? *q_therm : *q_det, f, f->thermal ? st_therm : st_det);
      } else {
        if (seg) run_seg(f);
        if (det) run_det(f, f->thermal);
      }
      part_done(f);
    }
  }

  /// Serial mode: runs the fusion work whose inputs are final.
  void drain_serial(bool all) {
    for (;;) {
      bool progressed = false;
      if (!serial_scans.empty() && (all || cameras_ready(serial_scans.front()->t_mid))) {
        const ScanPtr s = serial_scans.front();
        serial_scans.pop_front();
        process_scan(s);
        progressed = true;
      }
      if (!serial_frames.empty() && (all || thermal_ready(serial_frames.front()->image->stamp))) {
        const FramePtr f = serial_frames.front();
        serial_frames.pop_front();
        process_frame(f);
        progressed = true;
      }
      if (!progressed) return;
    }
  }

  /// A stage thread: `f` on every item of `q` until it is closed and drained. `nice` > 0 lowers
  /// the thread's OS priority by that many levels first.
  template <typename T, typename F>
  std::thread worker(BoundedQueue<T>& q, F&& f, int nice = 0) {
    return std::thread([&q, nice, f = std::forward<F>(f)]() mutable {
      if (nice > 0) lower_this_thread_priority(nice);
      while (auto item = q.pop()) f(*item);
    });
  }

  void start(std::shared_ptr<const data::RigCalibration> calibration) {
    ensure<Error>(!started, "Runtime::start called twice");
    setup(std::move(calibration));
    started = true;
    run_start = last_stats = std::chrono::steady_clock::now();
    cpu_start = process_cpu_seconds();
    if (!threaded) return;
    threads.push_back(worker(*q_lidar, [this](const ScanPtr& s) {
      run_lidar(s);
      push(*q_cloud, s, st_cloud);
    }));
    threads.push_back(worker(*q_seg, [this](const FramePtr& f) { run_seg(f); }));
    threads.push_back(worker(*q_det, [this](const FramePtr& f) { run_det(f, false); }));
    threads.push_back(worker(*q_therm, [this](const FramePtr& f) { run_det(f, true); }));
    threads.push_back(worker(*q_cloud, [this](const ScanPtr& s) { process_scan(s); }));
    threads.push_back(worker(*q_ifuse, [this](const FramePtr& f) { process_frame(f); }));
    threads.push_back(worker(*q_map, [this](const CloudPtr& c) { process_map(c); }));
    // Real time: the outputs (files, evaluation, viewers) are best effort; their thread runs at
    // a lower OS priority so that perception and fusion get the cores first (writing 30 frames/s
    // is about 60 % of a core; at equal priority it cost a camera on up to 12 % of the points in
    // view on this 2-core machine).
    threads.push_back(worker(
        *q_sink, [this](const SinkItem& s) { sink(s); }, realtime ? kSinkNiceIncrement : 0));
  }

  void push_message(const data::SourceMessage& m) {
    ensure<Error>(started, "Runtime::push before start()");
    // Offline the sinks' queue is unbounded (nothing is dropped) and the sinks may be slower than
    // the stages (PNG overlays of every frame): the source holds back while they are more than
    // kOfflineSinkBacklog items behind, so memory stays bounded (a 15 s simulated run with image
    // outputs grew to 3.2 GB without it). Sinks wait on no stage, so this cannot deadlock.
    if (threaded && !realtime && q_sink) q_sink->wait_until_at_most(kOfflineSinkBacklog);
    emit(m);
    if (!threaded) drain_serial(false);
  }

  /// "camera 'NAME' sent nothing for WHAT (LiDAR-only where no other camera sees…)".
  void warn_camera_silent(const data::CameraCalibration& cc, const std::string& what) {
    warn(fmt::format("camera '{}' sent nothing for {} (LiDAR-only where no other camera sees{})",
                     cc.name, what, cc.kind == SensorKind::kThermal ? ", no thermal boxes" : ""));
  }

  /// A camera of the rig that sent no frame at all while scans were fused is said once at the
  /// end (a run shorter than sensor_timeout_s never reaches the warning of process_scan).
  void warn_cameras_never_seen() {
    std::lock_guard lock(store_mutex);
    if (first_scan_mid == kMinStamp || !calib0) return;
    for (const auto k : cams) {
      const CameraState& cs = cam_state[k];
      if (cs.emitted > 0 || cs.dropout_warned) continue;
      const auto& cc = calib0->cameras[k];
      warn_camera_silent(cc, "the whole run: fused without it");
    }
  }

  RuntimeTotals finish() {
    ensure<Error>(started, "Runtime::finish before start()");
    {
      std::lock_guard lock(store_mutex);
      source_done = true;
    }
    store_cv.notify_all();
    if (threaded) {
      shutdown(threads);
    } else {
      drain_serial(true);
    }
    warn_cameras_never_seen();
    RuntimeTotals r;
    r.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - run_start).count();
    r.process_cpu_percent =
        r.wall_s > 0 ? 100.0 * (process_cpu_seconds() - cpu_start) / r.wall_s : 0.0;
    RunEnd end;
    end.stats = stage_table();
    end.stats.wall_s = r.wall_s;
    for (Sink* k : sinks) k->on_stats(end.stats);
    if (semantic_map) {
      end.map = semantic_map.get();
      if (semantic_map->has_horizon(map::Horizon::infinite))
        end.map_infinite = semantic_map->extract(map::Horizon::infinite);
      if (semantic_map->has_horizon(map::Horizon::window))
        end.map_window = semantic_map->extract(map::Horizon::window);
    }
    for (Sink* k : sinks) {
      try {
        k->on_finish(end);
      } catch (const std::exception& e) {
        ++failures;
        warn(fmt::format("a sink failed at the end of the run: {}", e.what()));
      }
    }
    r.stages = end.stats.stages;
    r.scan_to_cloud = to_cloud.summary();
    r.scan_to_map = to_map.summary();
    r.camera_coverage = coverage_total;
    r.coverage_counted = !coverage_cams.empty();
    r.scans = scans_seen;
    r.images = images_seen;
    r.map_points_skipped = map_points_skipped.load();
    r.failed_messages = failures.load();
    r.label_digest = fnv1a(digest_cloud, &digest_image, sizeof(digest_image));
    warn_low_coverage();
    warn_lost_scans();
    {
      std::lock_guard lock(warn_mutex);
      r.warnings = warnings;
    }
    return r;
  }

  /// A real-time run that fused clouds without camera input (segmentation behind, frames
  /// dropped, cameras silent) says so: its clouds look complete but are LiDAR-only in view.
  void warn_low_coverage() {
    const double share = coverage_total.share();
    if (!realtime || !(share < options.min_camera_coverage)) return;
    warn(fmt::format(
        "real time: a camera informed only {:.0f} % of the points in the RGB cameras' view "
        "({} of {}); the rest carry LiDAR-only labels (image segmentation dropped {} frame(s), "
        "{:.0f} ms median per frame)",
        100 * share, coverage_total.covered, coverage_total.in_fov, st_seg.drops(),
        st_seg.summary(1.0).latency_ms_median));
  }

  /// A real-time run that fused or delivered fewer clouds than it got scans says how many and
  /// where they went (a stage queue or the outputs' queue dropped them, or fusion failed).
  void warn_lost_scans() {
    if (!realtime) return;
    const std::size_t scans = scans_seen.load();
    const std::size_t delivered = to_cloud.stats.processed();
    if (delivered < scans) {
      const std::size_t lidar = st_lidar.drops(), cloud = st_cloud.drops();
      const std::size_t sink = sink_scan_drops.load(), failed = st_cloud.failures();
      const std::size_t known = lidar + cloud + sink + failed;
      warn(fmt::format(
          "real time: {} of {} scans did not reach the outputs as fused clouds (dropped before "
          "LiDAR segmentation {}, before cloud fusion {}, at the outputs {}; fusion failed {}{}): "
          "the pipeline or the outputs fell behind the data",
          scans - delivered, scans, lidar, cloud, sink, failed,
          known == scans - delivered
              ? ""
              : fmt::format("; unaccounted {}", static_cast<long long>(scans - delivered) -
                                                    static_cast<long long>(known))));
    }
    if (st_map.drops() > 0) {
      warn(
          fmt::format("real time: the map's queue dropped {} scan(s), left out of the map (the "
                      "map stage fell behind the data)",
                      st_map.drops()));
    }
    if (sink_map_drops > 0) {
      // Without map updates for the sinks (no viewer, no ROS) an update only carries its latency.
      const std::string what =
          options.map_updates
              ? fmt::format(
                    "later updates sent their voxels again, {} in all: a viewer or the "
                    "ROS map topic showed them late",
                    map_voxels_resent.load())
              : "only their scan-to-map latency samples are missing";
      warn(
          fmt::format("real time: the outputs dropped {} map update(s) (the map has those scans; "
                      "{})",
                      sink_map_drops.load(), what));
    }
  }

  /// End of a real-time run, every stage but the sinks done: voxels of map updates dropped since
  /// the last delivered one go out in one last update (waiting for room: nothing else is pushed
  /// now), so that a sink's mirror of the map ends equal to the map. A failure is warned; the
  /// sinks are closed and joined either way.
  void resend_dropped_map_voxels() noexcept {
    if (!last_map_scan) return;
    try {
      std::vector<std::uint64_t> keys = take_map_carry();
      if (keys.empty()) return;
      auto o = std::make_shared<CloudOut>();
      o->scan = last_map_scan;
      o->resend = true;
      set_changed(*o, {}, keys);
      q_sink->push_blocking(SinkItem::map_update(std::move(o)));
    } catch (const std::exception& e) {
      try {
        warn(fmt::format("the last map update (voxels of dropped updates) failed: {}", e.what()));
      } catch (...) {  // nothing more to do: the sinks must still be closed and joined
      }
    }
  }

  void shutdown(std::vector<std::thread>& threads) {
    // Close in data-flow order: each stage drains its queue before the next one closes.
    const auto join = [&](std::size_t i) {
      if (i < threads.size() && threads[i].joinable()) threads[i].join();
    };
    if (threads.empty()) return;
    q_lidar->close();
    q_seg->close();
    q_det->close();
    q_therm->close();
    join(0), join(1), join(2), join(3);
    {
      std::lock_guard lock(store_mutex);
      source_done = true;
    }
    store_cv.notify_all();
    q_cloud->close();
    join(4);
    q_ifuse->close();
    join(5);
    q_map->close();
    join(6);
    resend_dropped_map_voxels();
    q_sink->close();
    join(7);
  }
};

Runtime::Runtime(config::PipelineConfig config, Taxonomy taxonomy, data::PerceptionModels& models,
                 RuntimeOptions options)
    : impl_(std::make_unique<Impl>(std::move(config), std::move(taxonomy), models, options)) {}

Runtime::~Runtime() {
  if (impl_->started && !impl_->threads.empty()) {
    try {
      impl_->shutdown(impl_->threads);
    } catch (...) {
    }
  }
}

void Runtime::add_sink(Sink& sink) {
  ensure<Error>(!impl_->started, "Runtime::add_sink after start()");
  impl_->sinks.push_back(&sink);
}

void Runtime::start(std::shared_ptr<const data::RigCalibration> calibration) {
  impl_->start(std::move(calibration));
}

void Runtime::push_trajectory(const Trajectory& trajectory) {
  std::lock_guard lock(impl_->traj_mutex);
  if (impl_->traj->empty() && impl_->pending_poses.empty()) {
    impl_->traj = std::make_shared<Trajectory>(trajectory);
    return;
  }
  for (const auto& p : trajectory.poses()) impl_->pending_poses.push_back(p);
}

void Runtime::push_pose(Stamp stamp, const Pose& T_W_B) {
  std::lock_guard lock(impl_->traj_mutex);
  const auto& pending = impl_->pending_poses;
  const bool have_last = !pending.empty() || !impl_->traj->empty();
  const Stamp last =
      !pending.empty() ? pending.back().stamp : (impl_->traj->empty() ? 0 : impl_->traj->end());
  ensure<InputError>(!have_last || stamp > last,
                     "Runtime::push_pose: pose stamp {} ns is not after the last pose ({} ns); "
                     "a time jump needs a new runtime",
                     stamp, last);
  impl_->pending_poses.push_back({stamp, T_W_B});
}

void Runtime::push(const data::SourceMessage& message) { impl_->push_message(message); }

void Runtime::warn(const std::string& message) { impl_->warn(message); }

RuntimeTotals Runtime::finish() { return impl_->finish(); }

}  // namespace semfuse::pipeline
