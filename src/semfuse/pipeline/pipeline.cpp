#include "semfuse/pipeline/pipeline.hpp"

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <condition_variable>
#include <deque>
#include <limits>
#include <mutex>
#include <opencv2/imgproc.hpp>
#include <thread>
#include <unordered_map>

#include "semfuse/core/error.hpp"
#include "semfuse/eval/confusion.hpp"
#include "semfuse/eval/label_flip.hpp"
#include "semfuse/fusion/cloud_fusion.hpp"
#include "semfuse/fusion/image_fusion.hpp"
#include "semfuse/io/image_io.hpp"
#include "semfuse/io/ply.hpp"
#include "semfuse/map/semantic_map.hpp"
#include "semfuse/pipeline/bounded_queue.hpp"
#include "semfuse/pipeline/progress.hpp"
#include "semfuse/pipeline/stage_stats.hpp"

namespace semfuse::pipeline {
namespace fs = std::filesystem;

namespace {

constexpr Stamp kMinStamp = std::numeric_limits<Stamp>::min();

std::uint64_t fnv1a(std::uint64_t h, const void* data, std::size_t n) {
  const auto* p = static_cast<const std::uint8_t*>(data);
  for (std::size_t i = 0; i < n; ++i) {
    h ^= p[i];
    h *= 1099511628211ull;
  }
  return h;
}

std::uint64_t voxel_key(std::int32_t x, std::int32_t y, std::int32_t z) {
  const auto u = [](std::int32_t v) {
    return static_cast<std::uint64_t>(v + (1 << 20)) & 0x1FFFFF;
  };
  return (u(x) << 42) | (u(y) << 21) | u(z);
}

/// One camera frame moving through the pipeline.
struct Frame {
  std::size_t seq = 0;
  std::size_t camera = 0;  ///< index into the calibration's cameras
  bool thermal = false;
  std::string id;
  std::shared_ptr<const SequenceCalibration> calib;
  std::shared_ptr<SequenceImage> image;
  std::shared_ptr<ProbabilityImage> probabilities;     ///< image segmentation output
  std::shared_ptr<std::vector<Detection>> detections;  ///< detector output
  std::atomic<int> pending{0};                         ///< perception stages still to finish
};
using FramePtr = std::shared_ptr<Frame>;

/// One LiDAR scan moving through the pipeline.
struct Scan {
  std::size_t seq = 0;
  std::string id;
  std::shared_ptr<const SequenceCalibration> calib;
  std::shared_ptr<SequenceScan> scan;
  std::shared_ptr<ClassProbabilities> lidar;  ///< LiDAR segmentation output (may be null)
  Stamp t_mid = 0;                            ///< mid-sweep time: images are matched to it
};
using ScanPtr = std::shared_ptr<Scan>;

/// A fused scan on its way to the map and the sink.
struct CloudOut {
  ScanPtr scan;
  CloudFusionResult fused;
  std::vector<FramePtr> frames;  ///< the camera frames used (kept alive for evaluation)
  std::vector<CameraObservation> observations;
  PointCloud points_W;  ///< filled by the map stage
  bool have_points_W = false;
};
using CloudPtr = std::shared_ptr<CloudOut>;

/// A fused (or only segmented) RGB frame on its way to the sink.
struct ImageOut {
  FramePtr frame;
  std::shared_ptr<ImageFusionResult> fused;  ///< null when image fusion is off
  std::vector<Detection> thermal_detections;
};
using ImagePtr = std::shared_ptr<ImageOut>;

struct SinkItem {
  CloudPtr cloud;
  ImagePtr image;
};

/// Per-camera store of completed frames, with the watermarks that make offline selection
/// deterministic.
struct CameraState {
  std::deque<FramePtr> done;  ///< completed frames, stamp order
  std::size_t emitted = 0, completed = 0;
  Stamp completed_until = kMinStamp;
  Stamp last_emitted = kMinStamp;
  bool dropout_warned = false;
};

/// Evaluation state of one camera.
struct CameraEval {
  std::unique_ptr<eval::LabelFlipRate> flip_raw, flip_fused;
};

cv::Mat resize_nearest(const cv::Mat& m, int w, int h) {
  if (m.empty() || (m.cols == w && m.rows == h)) return m;
  cv::Mat out;
  cv::resize(m, out, {w, h}, 0, 0, cv::INTER_NEAREST);
  return out;
}

std::vector<Label> mat_to_labels(const cv::Mat& m) {
  std::vector<Label> v(static_cast<std::size_t>(m.rows) * m.cols);
  for (int r = 0; r < m.rows; ++r) {
    const auto* p = m.ptr<std::uint8_t>(r);
    std::copy(p, p + m.cols, v.begin() + static_cast<std::ptrdiff_t>(r) * m.cols);
  }
  return v;
}

}  // namespace

struct Pipeline::Impl {
  const io::PipelineConfig& cfg;
  const Taxonomy& tax;
  PerceptionModels& models;
  Source& source;
  fs::path out;
  std::size_t C;
  bool threaded;
  bool realtime;
  Stamp tolerance_ns;

  std::shared_ptr<const SequenceCalibration> calib0;
  std::vector<std::size_t> cams;  ///< cameras in use (indices into calib0->cameras)
  std::vector<bool> cam_used;

  // Stages.
  std::unique_ptr<CloudFusion> cloud_fusion, eval_fusion;
  std::vector<std::unique_ptr<ImageFusion>> image_fusion;  ///< per camera
  std::unique_ptr<map::SemanticMap> semantic_map;

  // Statistics.
  StageStats st_lidar{"lidar_segmentation"}, st_seg{"image_segmentation"}, st_det{"rgb_detection"},
      st_therm{"thermal_detection"}, st_cloud{"cloud_fusion"}, st_ifuse{"image_fusion"},
      st_map{"map"}, st_sink{"evaluation_output"};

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

  // Evaluation (sink thread only).
  eval::ConfusionMatrix cm_ref, cm_ref_fov, cm_lidar, cm_lidar_fov, cm_fused, cm_fused_fov,
      cm_overlay_fov;
  eval::ConfusionMatrix vx_lidar, vx_lidar_fov, vx_fused, vx_fused_fov, vx_overlay_fov;
  eval::ConfusionMatrix cm_img_raw, cm_img_fused;
  std::vector<CameraEval> cam_eval;
  std::unordered_map<std::uint64_t, Label> gt_voxels;
  double gt_voxel_size = 0.25;
  std::uint64_t digest_cloud = 1469598103934665603ull, digest_image = 1469598103934665603ull;
  std::atomic<std::size_t> scans_seen{0};
  std::size_t images_seen = 0, clouds_written = 0, images_written = 0;
  std::size_t cloud_results = 0, image_results = 0, image_eval_count = 0;

  // Warnings (any thread).
  std::mutex warn_mutex;
  std::vector<std::string> warnings;
  std::atomic<std::size_t> failures{0};

  Impl(const io::PipelineConfig& c, const Taxonomy& t, PerceptionModels& m, Source& s, fs::path o)
      : cfg(c),
        tax(t),
        models(m),
        source(s),
        out(std::move(o)),
        C(t.size()),
        threaded(c.runtime.threads > 1),
        realtime(c.runtime.realtime),
        tolerance_ns(from_seconds(c.runtime.image_tolerance_s)),
        cm_ref(C),
        cm_ref_fov(C),
        cm_lidar(C),
        cm_lidar_fov(C),
        cm_fused(C),
        cm_fused_fov(C),
        cm_overlay_fov(C),
        vx_lidar(C),
        vx_lidar_fov(C),
        vx_fused(C),
        vx_fused_fov(C),
        vx_overlay_fov(C),
        cm_img_raw(C),
        cm_img_fused(C) {}

  void warn(const std::string& message) {
    spdlog::warn("{}", message);
    std::lock_guard lock(warn_mutex);
    if (warnings.size() < 200) warnings.push_back(message);
  }

  // ---------------------------------------------------------------- setup
  void setup() {
    calib0 = source.calibration();
    ensure<InputError>(calib0 != nullptr, "the data source has no calibration");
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
      if (cam_used[k]) cams.push_back(k);
    }
    cam_state.resize(calib0->cameras.size());
    cam_eval.resize(calib0->cameras.size());
    eval::LabelFlipConfig fc;
    fc.pixel_stride = cfg.eval.flip_pixel_stride;
    for (auto& e : cam_eval) {
      e.flip_raw = std::make_unique<eval::LabelFlipRate>(tax, fc);
      e.flip_fused = std::make_unique<eval::LabelFlipRate>(tax, fc);
    }

    CloudFusionConfig cf = cfg.cloud_fusion;
    cf.threads = cfg.runtime.stage_threads;
    // Points no source informed are "unlabeled", not the arg-max of a uniform row (class 0).
    if (cf.unobserved_label < 0) cf.unobserved_label = *tax.ignore_label();
    if (cfg.modules.cloud_fusion) {
      cf.fuse_detections =
          cf.fuse_detections && (cfg.modules.rgb_detection || cfg.modules.thermal_detection);
      cloud_fusion = std::make_unique<CloudFusion>(cf, C);
    }
    CloudFusionConfig ef = cf;
    ef.fuse_detections = false;
    ef.threads = 1;
    eval_fusion = std::make_unique<CloudFusion>(ef, C);
    ImageFusionConfig ifc = cfg.image_fusion;
    ifc.threads = cfg.runtime.stage_threads;
    if (ifc.smoothing_alpha.empty()) ifc.smoothing_alpha = tax.smoothing_alphas();
    if (cfg.modules.image_fusion) {
      for (std::size_t k = 0; k < calib0->cameras.size(); ++k) {
        image_fusion.push_back(std::make_unique<ImageFusion>(ifc, C));
      }
    }
    if (cfg.modules.map) {
      map::MapConfig mc = cfg.map;
      mc.num_threads = cfg.runtime.stage_threads;
      semantic_map = std::make_unique<map::SemanticMap>(mc, C);
    }
    if (const GtVoxelMap* gt = source.gt_map()) {
      gt_voxel_size = gt->voxel_size_m;
      gt_voxels.reserve(gt->voxels.size());
      for (const auto& v : gt->voxels) gt_voxels[voxel_key(v.ix, v.iy, v.iz)] = v.label;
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
    q_map = std::make_unique<BoundedQueue<CloudPtr>>(unbounded);
    q_sink = std::make_unique<BoundedQueue<SinkItem>>(unbounded);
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
      DetectionModel& m = thermal ? *models.thermal_detector : *models.rgb_detector;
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
      to_sink({nullptr, item});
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

  /// Nearest completed frame of camera k within the tolerance of t.
  [[nodiscard]] FramePtr nearest_locked(std::size_t k, Stamp t) const {
    FramePtr best;
    Stamp best_dt = std::numeric_limits<Stamp>::max();
    for (const auto& f : cam_state[k].done) {
      const Stamp dt = std::abs(f->image->stamp - t);
      if (dt <= tolerance_ns && dt < best_dt && (f->probabilities || f->detections)) {
        best = f;
        best_dt = dt;
      }
    }
    return best;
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

  void to_sink(SinkItem item) {
    if (threaded) {
      q_sink->push_blocking(std::move(item));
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
      for (const auto k : cams) {
        FramePtr f = nearest_locked(k, s->t_mid);
        CameraState& cs = cam_state[k];
        const auto& cc = s->calib->cameras[k];
        if (!f) {
          const double silent =
              cs.last_emitted == kMinStamp ? 1e9 : to_seconds(s->t_mid - cs.last_emitted);
          if (!cs.dropout_warned && silent > cfg.runtime.sensor_timeout_s) {
            cs.dropout_warned = true;
            warn(
                fmt::format("camera '{}' sent nothing for {} around scan {}: fusing without it "
                            "(LiDAR-only where no other camera sees{})",
                            cc.name,
                            cs.last_emitted == kMinStamp ? std::string("the whole run so far")
                                                         : fmt::format("{:.1f} s", silent),
                            s->id, cc.kind == SensorKind::kThermal ? ", no thermal boxes" : ""));
          }
          continue;
        }
        if (cs.dropout_warned) {
          cs.dropout_warned = false;
          spdlog::info("camera '{}' is back at scan {}", cc.name, s->id);
        }
        outp->frames.push_back(f);
        CameraObservation o;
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
        cloud_fusion->fuse_into(pts, s->lidar.get(), source.trajectory(), s->calib->T_B_L,
                                outp->observations, &outp->fused);
        timer.finish();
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
    if (threaded) {
      q_map->push_blocking(outp);
    } else {
      process_map(outp);
    }
  }

  // ---------------------------------------------------------------- map
  void transform_to_world(CloudOut& o) {
    const PointCloud& p = o.scan->scan->cloud;
    const Trajectory& traj = source.trajectory();
    const Pose& T_B_L = o.scan->calib->T_B_L;
    o.points_W = PointCloud();
    o.points_W.frame_id = "world";
    o.points_W.stamp = p.stamp;
    o.points_W.x.resize(p.size());
    o.points_W.y.resize(p.size());
    o.points_W.z.resize(p.size());
    // One pose per time bin (per-column motion compensation, as cloud fusion does).
    constexpr int kBins = 64;
    const Stamp sweep = std::max<Stamp>(o.scan->calib->lidar.sweep_duration_ns(), 1);
    std::array<Eigen::Isometry3f, kBins> T{};
    std::array<bool, kBins> have{};
    for (std::size_t i = 0; i < p.size(); ++i) {
      int b = 0;
      if (p.has_time()) {
        b = static_cast<int>(
            std::clamp<Stamp>(Stamp{p.time_offset_ns[i]} * kBins / sweep, 0, kBins - 1));
      }
      if (!have[static_cast<std::size_t>(b)]) {
        const Stamp t = p.has_time() ? p.stamp + (2 * b + 1) * sweep / (2 * kBins) : p.stamp;
        T[static_cast<std::size_t>(b)] = (traj.at(t) * T_B_L).isometry3f();
        have[static_cast<std::size_t>(b)] = true;
      }
      const Eigen::Vector3f w = T[static_cast<std::size_t>(b)] * p.point(i);
      o.points_W.x[i] = w.x();
      o.points_W.y[i] = w.y();
      o.points_W.z[i] = w.z();
    }
    o.have_points_W = true;
  }

  void process_map(const CloudPtr& o) {
    try {
      if (semantic_map) {
        StageTimer timer(st_map);
        transform_to_world(*o);
        (void)semantic_map->integrate(o->points_W, o->fused.cloud.probabilities, o->scan->seq,
                                      o->scan->scan->cloud.stamp);
        timer.finish();
      } else if (!gt_voxels.empty()) {
        transform_to_world(*o);
      }
    } catch (const std::exception& e) {
      st_map.add_failure();
      ++failures;
      warn(fmt::format("map integration failed on scan {}: {} (skipped)", o->scan->id, e.what()));
    }
    to_sink({o, nullptr});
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
      if (th) tf = nearest_locked(*th, t);
      consumed_ifuse = std::max(consumed_ifuse, t);
      prune_locked();
    }
    if (f->probabilities && image_fusion.size() > f->camera) {
      const CameraCalibration& cc = f->calib->cameras[f->camera];
      ImageFusionInput in;
      in.stamp = t;
      in.rgb_camera = cc.camera;
      in.T_B_Crgb = cc.T_B_C;
      in.rgb_probabilities = f->probabilities.get();
      cv::Mat depth;
      if (!f->image->depth_mm.empty()) {
        depth = f->image->depth_mm;
        in.depth_m = &depth;
      }
      in.rgb_detections = f->detections.get();
      if (tf && tf->detections) {
        const CameraCalibration& tc = f->calib->cameras[tf->camera];
        in.thermal =
            ImageFusionInput::Thermal{tc.camera, tc.T_B_C, tf->image->stamp, tf->detections.get()};
        item->thermal_detections = *tf->detections;
      }
      in.trajectory = &source.trajectory();
      StageTimer timer(st_ifuse);
      try {
        auto r = std::make_shared<ImageFusionResult>();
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
    to_sink({nullptr, item});
  }

  // ---------------------------------------------------------------- sink: evaluation + output
  void sink(const SinkItem& item) {
    StageTimer timer(st_sink);
    try {
      if (item.cloud) sink_cloud(*item.cloud);
      if (item.image) sink_image(*item.image);
    } catch (const std::exception& e) {
      st_sink.add_failure();
      ++failures;
      warn(fmt::format("writing / evaluating output failed: {}", e.what()));
    }
    timer.finish();
  }

  void sink_cloud(CloudOut& o) {
    const SemanticCloud& cloud = o.fused.cloud;
    ++cloud_results;
    digest_cloud = fnv1a(digest_cloud, cloud.labels.data(), cloud.labels.size());
    const SequenceScan& scan = *o.scan->scan;
    const std::size_t n = cloud.size();
    if (cfg.eval.enabled && scan.gt_labels.size() == n && n > 0) {
      // Image-overlay-only labels (RGB probabilities projected, no LiDAR, no boxes): also
      // defines the camera field of view used by every *_fov row.
      std::vector<CameraObservation> rgb_obs;
      for (const auto& ob : o.observations) {
        if (ob.probabilities) rgb_obs.push_back(ob);
      }
      CloudFusionResult overlay;
      std::vector<std::uint8_t> fov(n, 0);
      if (!rgb_obs.empty()) {
        eval_fusion->fuse_into(scan.cloud, nullptr, source.trajectory(), o.scan->calib->T_B_L,
                               rgb_obs, &overlay);
        for (std::size_t i = 0; i < n && i < overlay.cloud.sources.size(); ++i) {
          fov[i] = (overlay.cloud.sources[i] & ~static_cast<std::uint16_t>(kSourceLidar)) != 0;
        }
      }
      std::vector<Label> lidar_labels;
      if (o.scan->lidar && o.scan->lidar->rows() == n) lidar_labels = o.scan->lidar->argmax();
      const std::vector<Label>& gt = scan.gt_labels;
      if (!lidar_labels.empty()) {
        cm_lidar.add(gt, lidar_labels);
        cm_lidar_fov.add(gt, lidar_labels, fov);
      }
      cm_fused.add(gt, cloud.labels);
      cm_fused_fov.add(gt, cloud.labels, fov);
      if (models.lidar_reference && lidar_on()) {
        const std::vector<Label> ref =
            models.lidar_reference->segment(scan, *o.scan->calib).argmax();
        cm_ref.add(gt, ref);
        cm_ref_fov.add(gt, ref, fov);
      }
      if (!rgb_obs.empty()) cm_overlay_fov.add(gt, overlay.cloud.labels, fov);
      // Against the GT voxel map: every point takes the label of the GT voxel it falls in.
      if (!gt_voxels.empty() && o.have_points_W) {
        std::vector<Label> vgt(n, *tax.ignore_label());
        const double inv = 1.0 / gt_voxel_size;
        for (std::size_t i = 0; i < n; ++i) {
          const auto key = voxel_key(static_cast<std::int32_t>(std::floor(o.points_W.x[i] * inv)),
                                     static_cast<std::int32_t>(std::floor(o.points_W.y[i] * inv)),
                                     static_cast<std::int32_t>(std::floor(o.points_W.z[i] * inv)));
          const auto it = gt_voxels.find(key);
          if (it != gt_voxels.end()) vgt[i] = it->second;
        }
        if (!lidar_labels.empty()) {
          vx_lidar.add(vgt, lidar_labels);
          vx_lidar_fov.add(vgt, lidar_labels, fov);
        }
        vx_fused.add(vgt, cloud.labels);
        vx_fused_fov.add(vgt, cloud.labels, fov);
        if (!rgb_obs.empty()) vx_overlay_fov.add(vgt, overlay.cloud.labels, fov);
      }
    }
    if (!out.empty() && cfg.output.clouds &&
        (cloud_results - 1) % static_cast<std::size_t>(cfg.output.clouds_every) == 0) {
      io::SemanticPlyOptions po;
      po.with_probabilities = cfg.output.cloud_probabilities;
      po.with_sources = true;
      io::write_semantic_ply(out / "clouds" / (o.scan->id + ".ply"), cloud, tax, po);
      ++clouds_written;
    }
  }

  void sink_image(ImageOut& o) {
    const Frame& f = *o.frame;
    ++image_results;
    if (!f.probabilities) return;
    const ProbabilityImage& raw = *f.probabilities;
    const int w = raw.width(), h = raw.height();
    const std::vector<Label> raw_labels = raw.argmax();
    const std::vector<Label>& fused_labels = o.fused ? o.fused->labels : raw_labels;
    digest_image = fnv1a(digest_image, fused_labels.data(), fused_labels.size());
    const CameraCalibration& cc = f.calib->cameras[f.camera];
    const bool eval_this =
        cfg.eval.enabled && !f.image->gt_labels.empty() &&
        (image_results - 1) % static_cast<std::size_t>(cfg.eval.image_every) == 0;
    if (eval_this) {
      ++image_eval_count;
      const std::vector<Label> gt = mat_to_labels(resize_nearest(f.image->gt_labels, w, h));
      cm_img_raw.add(gt, raw_labels);
      cm_img_fused.add(gt, fused_labels);
      std::vector<float> depth;
      if (!f.image->depth_mm.empty()) {
        const cv::Mat d = resize_nearest(f.image->depth_mm, w, h);
        depth.resize(static_cast<std::size_t>(w) * h);
        for (int v = 0; v < h; ++v) {
          for (int u = 0; u < w; ++u) {
            depth[static_cast<std::size_t>(v) * w + u] =
                d.type() == CV_16UC1 ? 1e-3f * static_cast<float>(d.at<std::uint16_t>(v, u))
                                     : d.at<float>(v, u);
          }
        }
      }
      const auto T_W_B = source.trajectory().try_at(f.image->stamp);
      if (T_W_B) {
        eval::FlipFrame ff;
        ff.ground_truth = &gt;
        ff.depth_m = depth.empty() ? nullptr : &depth;
        ff.width = w;
        ff.height = h;
        ff.camera = cc.camera.scaled(w, h);
        ff.T_W_C = *T_W_B * cc.T_B_C;
        ff.predicted = &raw_labels;
        cam_eval[f.camera].flip_raw->add(ff);
        ff.predicted = &fused_labels;
        cam_eval[f.camera].flip_fused->add(ff);
      }
    }
    if (!out.empty() && cfg.output.images &&
        (image_results - 1) % static_cast<std::size_t>(cfg.output.images_every) == 0) {
      const cv::Mat labels = io::labels_to_mat(fused_labels, w, h);
      cv::Mat rgb = f.image->image;
      if (rgb.channels() == 1) cv::cvtColor(rgb, rgb, cv::COLOR_GRAY2BGR);
      cv::Mat overlay = io::overlay_labels(rgb, resize_nearest(labels, rgb.cols, rgb.rows), tax);
      if (f.detections) io::draw_detections(overlay, *f.detections, tax);
      const fs::path dir = out / "images" / cc.name;
      io::write_png(dir / (f.id + "_overlay.png"), overlay);
      io::write_png(dir / (f.id + "_labels.png"), labels);
      ++images_written;
    }
  }

  // ---------------------------------------------------------------- source loop
  void emit(SourceMessage& m) {
    auto calib = m.calibration ? m.calibration : calib0;
    if (m.scan) {
      ++scans_seen;
      auto s = std::make_shared<Scan>();
      s->seq = scans_seen.load() - 1;
      s->id = m.frame_id.empty() ? fmt::format("{:06d}", m.scan->index) : m.frame_id;
      s->calib = calib;
      s->scan = m.scan;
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

  void emit_image(SourceMessage& m, const std::shared_ptr<const SequenceCalibration>& calib,
                  std::size_t cam) {
    {
      const std::optional<std::size_t> k = cam;
      ++images_seen;
      auto f = std::make_shared<Frame>();
      f->seq = images_seen - 1;
      f->camera = *k;
      f->thermal = calib->cameras[*k].kind == SensorKind::kThermal;
      f->id = m.frame_id.empty() ? fmt::format("{:06d}", m.image->index) : m.frame_id;
      f->calib = calib;
      f->image = m.image;
      const bool seg = !f->thermal && seg_on();
      const bool det = f->thermal ? therm_on() : det_on();
      f->pending = (seg ? 1 : 0) + (det ? 1 : 0) + 1;  // +1: released below
      {
        std::lock_guard lock(store_mutex);
        CameraState& cs = cam_state[*k];
        ++cs.emitted;
        cs.last_emitted = std::max(cs.last_emitted, m.image->stamp);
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

  template <typename T, typename F>
  std::thread worker(BoundedQueue<T>& q, F&& f) {
    return std::thread([&q, f = std::forward<F>(f)]() mutable {
      while (auto item = q.pop()) f(*item);
    });
  }

  RunSummary run(bool progress_on) {
    setup();
    const auto t0 = std::chrono::steady_clock::now();
    const double cpu0 = process_cpu_seconds();
    std::vector<std::thread> threads;
    if (threaded) {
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
      threads.push_back(worker(*q_sink, [this](const SinkItem& s) { sink(s); }));
    }
    Progress progress("processing", source.size_hint(), progress_on);
    std::size_t messages = 0;
    Stamp first_stamp = kMinStamp, last_stamp = kMinStamp;
    const auto wall_start = std::chrono::steady_clock::now();
    const int max_scans = cfg.runtime.max_scans;
    try {
      while (auto m = source.next()) {
        if (max_scans > 0 && m->scan && scans_seen >= static_cast<std::size_t>(max_scans)) break;
        if (first_stamp == kMinStamp) first_stamp = m->stamp;
        last_stamp = std::max(last_stamp, m->stamp);
        if (realtime) {
          const auto due =
              wall_start +
              std::chrono::nanoseconds(static_cast<Stamp>(
                  static_cast<double>(m->stamp - first_stamp) / cfg.runtime.realtime_speed));
          std::this_thread::sleep_until(due);
        }
        emit(*m);
        if (!threaded) drain_serial(false);
        progress.update(++messages);
      }
    } catch (...) {
      shutdown(threads);
      throw;
    }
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
    progress.finish();
    const double wall =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    RunSummary r;
    r.wall_seconds = wall;
    r.process_cpu_percent = wall > 0 ? 100.0 * (process_cpu_seconds() - cpu0) / wall : 0.0;
    r.data_seconds = first_stamp == kMinStamp ? 0.0 : to_seconds(last_stamp - first_stamp);
    finish(r);
    return r;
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
    q_sink->close();
    join(7);
  }

  // ---------------------------------------------------------------- results
  void finish(RunSummary& r) {
    const double wall = r.wall_seconds;
    const auto add = [&](const StageStats& s, bool on) {
      if (on) r.stages.push_back(s.summary(wall));
    };
    add(st_lidar, lidar_on());
    add(st_seg, seg_on());
    add(st_det, det_on());
    add(st_therm, therm_on());
    add(st_cloud, cloud_fusion != nullptr);
    add(st_ifuse, cfg.modules.image_fusion && seg_on());
    add(st_map, semantic_map != nullptr);
    add(st_sink, true);
    r.scans = scans_seen;
    r.images = images_seen;
    r.skipped_inputs = source.skipped();
    r.failed_messages = failures.load();
    r.clouds_written = clouds_written;
    r.images_written = images_written;
    r.perception = models.description;
    r.modules = cfg.modules.names();
    r.data = source.description();
    r.has_ground_truth = source.has_ground_truth();
    r.label_digest = fnv1a(digest_cloud, &digest_image, sizeof(digest_image));
    if (source.skipped() > 0) {
      warn(fmt::format("{} damaged input frame(s) were skipped (see the warnings above)",
                       source.skipped()));
    }
    r.cloud_rows = {{"lidar_only", cm_lidar.iou(tax)},
                    {"lidar_only_fov", cm_lidar_fov.iou(tax)},
                    {"fused", cm_fused.iou(tax)},
                    {"fused_fov", cm_fused_fov.iou(tax)},
                    {"image_overlay_fov", cm_overlay_fov.iou(tax)}};
    if (models.lidar_reference && lidar_on() && cm_ref.total() > 0) {
      const bool adapted_main =
          models.lidar_reference->name().find("unadapted") != std::string::npos;
      const std::string n = adapted_main ? "lidar_only_unadapted" : "lidar_only_adapted";
      r.cloud_rows.push_back({n, cm_ref.iou(tax)});
      r.cloud_rows.push_back({n + "_fov", cm_ref_fov.iou(tax)});
    }
    r.cloud_voxel_rows = {{"lidar_only", vx_lidar.iou(tax)},
                          {"lidar_only_fov", vx_lidar_fov.iou(tax)},
                          {"fused", vx_fused.iou(tax)},
                          {"fused_fov", vx_fused_fov.iou(tax)},
                          {"image_overlay_fov", vx_overlay_fov.iou(tax)}};
    r.image_rows = {{"raw", cm_img_raw.iou(tax)}, {"fused", cm_img_fused.iou(tax)}};
    // Flip rates pooled over the cameras.
    std::uint64_t fr = 0, cr = 0, ff = 0, cf = 0;
    for (const auto& e : cam_eval) {
      fr += e.flip_raw->flips(), cr += e.flip_raw->compared();
      ff += e.flip_fused->flips(), cf += e.flip_fused->compared();
    }
    const double nan = std::numeric_limits<double>::quiet_NaN();
    r.flip_rate_raw = cr ? static_cast<double>(fr) / static_cast<double>(cr) : nan;
    r.flip_rate_fused = cf ? static_cast<double>(ff) / static_cast<double>(cf) : nan;

    // Map vs GT map (a source that builds the GT map from its scans has it only now).
    if (gt_voxels.empty()) {
      if (const GtVoxelMap* gt = source.gt_map()) {
        gt_voxel_size = gt->voxel_size_m;
        for (const auto& v : gt->voxels) gt_voxels[voxel_key(v.ix, v.iy, v.iz)] = v.label;
      }
    }
    io::Json map_json = io::Json::object();
    SemanticCloud map_cloud;
    for (const auto& [name, h] :
         {std::pair<const char*, map::Horizon>{"infinite", map::Horizon::infinite},
          {"window", map::Horizon::window}}) {
      eval::ConfusionMatrix cm(C);
      if (semantic_map && semantic_map->has_horizon(h)) {
        SemanticCloud mc = semantic_map->extract(h);
        if (!gt_voxels.empty()) {
          const double inv = 1.0 / gt_voxel_size;
          for (std::size_t i = 0; i < mc.size(); ++i) {
            const auto key = voxel_key(static_cast<std::int32_t>(std::floor(mc.points.x[i] * inv)),
                                       static_cast<std::int32_t>(std::floor(mc.points.y[i] * inv)),
                                       static_cast<std::int32_t>(std::floor(mc.points.z[i] * inv)));
            const auto it = gt_voxels.find(key);
            if (it != gt_voxels.end()) cm.add(it->second, mc.labels[i]);
          }
        }
        if (map_cloud.size() == 0 || h == map::Horizon::infinite) map_cloud = std::move(mc);
      }
      r.map_rows.push_back({std::string("map_") + name, cm.iou(tax)});
    }
    if (!out.empty() && semantic_map && cfg.output.map) {
      io::write_semantic_ply(out / "map.ply", map_cloud, tax);
      semantic_map->save(out / "map.semfuse-map", tax.fingerprint());
      io::write_png(out / "map_topdown.png", eval::render_top_down(map_cloud, tax));
    }
    {
      std::lock_guard lock(warn_mutex);
      r.warnings = warnings;
    }
    build_metrics(r, semantic_map ? semantic_map->size() : 0);
  }

  void build_metrics(RunSummary& r, std::size_t map_voxels) {
    io::Json m = io::Json::object();
    m["perception"] = r.perception;
    m["modules"] = r.modules;
    m["data"] = r.data;
    m["mode"] = realtime ? "realtime" : "offline";
    m["threads"] = cfg.runtime.threads;
    io::Json& cloud = m["cloud"];
    for (const auto& row : r.cloud_rows) cloud[row.name] = eval::iou_to_json(row.result, tax);
    io::Json& cvx = m["cloud_voxel"];
    for (const auto& row : r.cloud_voxel_rows) cvx[row.name] = eval::iou_to_json(row.result, tax);
    io::Json& mp = m["map"];
    mp["infinite"] = eval::iou_to_json(r.map_rows[0].result, tax);
    mp["window"] = eval::iou_to_json(r.map_rows[1].result, tax);
    mp["voxels"] = map_voxels;
    io::Json& im = m["image"];
    im["raw"] = eval::iou_to_json(r.image_rows[0].result, tax);
    im["fused"] = eval::iou_to_json(r.image_rows[1].result, tax);
    im["label_flip_rate_raw"] = r.flip_rate_raw;
    im["label_flip_rate_fused"] = r.flip_rate_fused;
    im["frames_evaluated"] = image_eval_count;
    io::Json& tm = m["timing"];
    tm["stages"] = eval::timing_to_json(r.stages);
    tm["wall_s"] = r.wall_seconds;
    tm["data_s"] = r.data_seconds;
    tm["process_cpu_percent"] = r.process_cpu_percent;
    io::Json& counts = m["counts"];
    counts["scans"] = r.scans;
    counts["images"] = r.images;
    counts["skipped_inputs"] = r.skipped_inputs;
    counts["failed_messages"] = r.failed_messages;
    counts["clouds_written"] = r.clouds_written;
    counts["images_written"] = r.images_written;
    io::Json& w = m["warnings"];
    w = io::Json::array();
    for (const auto& s : r.warnings) w.push_back(s);
    r.metrics = std::move(m);
  }
};

Pipeline::Pipeline(io::PipelineConfig config, Taxonomy taxonomy, PerceptionModels models)
    : config_(std::move(config)), taxonomy_(std::move(taxonomy)), models_(std::move(models)) {
  ensure<InputError>(taxonomy_.ignore_label().has_value(),
                     "the taxonomy needs an ignore_in_eval class (e.g. 'unlabeled')");
}

Pipeline::~Pipeline() = default;

RunSummary Pipeline::run(Source& source, const fs::path& out_dir) {
  Impl impl(config_, taxonomy_, models_, source, out_dir);
  RunSummary r = impl.run(progress_);
  return r;
}

}  // namespace semfuse::pipeline
