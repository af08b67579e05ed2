#include "semfuse/viewer/viewer_sink.hpp"

#include <algorithm>
#include <opencv2/imgcodecs.hpp>

#include "semfuse/pipeline/sinks.hpp"

namespace semfuse::viewer {

namespace {

/// Every k-th point of the scan in W, so that at most `max_points` remain.
ScanSample subsample_scan(const pipeline::FusedScan& scan, std::size_t max_points) {
  ScanSample s;
  s.id = scan.id;
  const PointCloud& p = *scan.points_W;
  const std::size_t n = std::min(p.size(), scan.cloud->labels.size());
  const std::size_t step =
      std::max<std::size_t>(1, (n + max_points - 1) / std::max<std::size_t>(1, max_points));
  s.xyz_W.reserve(3 * (n / step + 1));
  s.labels.reserve(n / step + 1);
  for (std::size_t i = 0; i < n; i += step) {
    s.xyz_W.insert(s.xyz_W.end(), {p.x[i], p.y[i], p.z[i]});
    s.labels.push_back(scan.cloud->labels[i]);
  }
  return s;
}

std::string encode_jpeg(const cv::Mat& bgr, int quality) {
  std::vector<unsigned char> buf;
  cv::imencode(".jpg", bgr, buf, {cv::IMWRITE_JPEG_QUALITY, quality});
  return {buf.begin(), buf.end()};
}

}  // namespace

VoxelSample to_sample(const map::VoxelInfo& voxel) {
  VoxelSample s;
  s.index = voxel.index;
  s.mean_W = voxel.mean_W;
  s.label = voxel.label;
  s.entropy = voxel.entropy;
  if (voxel.label < voxel.probabilities.size()) s.confidence = voxel.probabilities[voxel.label];
  return s;
}

std::vector<VoxelSample> map_samples(const map::SemanticMap& map) {
  const map::Horizon h =
      map.has_horizon(map::Horizon::infinite) ? map::Horizon::infinite : map::Horizon::window;
  std::vector<VoxelSample> out;
  out.reserve(map.size());
  map.for_each(h, [&](const map::VoxelView& v) {
    VoxelSample s;
    s.index = v.index;
    s.mean_W = v.mean_W;
    s.label = v.label;
    s.confidence = v.label < v.probabilities.size() ? v.probabilities[v.label] : 0.f;
    s.entropy = entropy(v.probabilities.data(), v.probabilities.size());
    out.push_back(s);
  });
  return out;
}

ViewerSink::ViewerSink(ViewerState& state, ViewerSinkOptions options)
    : state_(state), options_(options), worker_([this] { run_worker(); }) {}

ViewerSink::~ViewerSink() {
  {
    std::lock_guard lock(mutex_);
    stop_ = true;
  }
  wake_.notify_all();
  worker_.join();
}

void ViewerSink::on_scan(const pipeline::FusedScan& scan) {
  std::optional<Eigen::Vector3f> position;
  if (scan.trajectory != nullptr && scan.scan != nullptr) {
    if (const auto T_W_B = scan.trajectory->try_at(scan.scan->cloud.stamp)) {
      position = T_W_B->translation().cast<float>();
    }
  }
  std::optional<ScanSample> sample;
  if (scan.points_W != nullptr && scan.cloud != nullptr) {
    sample = subsample_scan(scan, options_.max_scan_points);
  }
  {
    std::lock_guard lock(mutex_);
    ++counters_.scans;
    if (position) pending_.positions.push_back(*position);
    if (sample) {
      if (pending_.scan) ++counters_.dropped_scans;
      pending_.scan = std::move(sample);
    }
  }
  wake_.notify_one();
}

void ViewerSink::on_frame(const pipeline::FusedFrame& frame) {
  if (frame.labels == nullptr || frame.raw == nullptr || frame.frame == nullptr) return;
  FrameJob job;
  job.camera = frame.camera;
  job.camera_name = frame.calibration != nullptr && frame.camera < frame.calibration->cameras.size()
                        ? frame.calibration->cameras[frame.camera].name
                        : "camera " + std::to_string(frame.camera);
  job.id = frame.id;
  job.image = frame.frame->image;  // shared buffer: the runtime does not write it again
  job.labels = *frame.labels;
  job.width = frame.raw->width();
  job.height = frame.raw->height();
  if (frame.detections != nullptr) job.detections = *frame.detections;
  {
    std::lock_guard lock(mutex_);
    ++counters_.frames;
    if (pending_.frames.size() <= job.camera) pending_.frames.resize(job.camera + 1);
    if (pending_.frames[job.camera]) ++counters_.dropped_frames;
    pending_.frames[job.camera] = std::move(job);
  }
  wake_.notify_one();
}

void ViewerSink::on_map(const pipeline::MapUpdate& update) {
  if (update.changed == nullptr) return;
  std::vector<VoxelSample> samples;
  samples.reserve(update.changed->size());
  for (const map::VoxelInfo& v : *update.changed) samples.push_back(to_sample(v));
  {
    std::lock_guard lock(mutex_);
    ++counters_.map_updates;
    for (const VoxelSample& s : samples) {  // a newer state of a voxel replaces the older one
      pending_voxels_[pack_voxel_key(s.index.x(), s.index.y(), s.index.z())] = s;
    }
  }
  wake_.notify_one();
}

void ViewerSink::on_stats(const pipeline::StageTable& table) {
  {
    std::lock_guard lock(mutex_);
    if (pending_.stats) ++counters_.dropped_stats;
    pending_.stats = table;
  }
  wake_.notify_one();
}

void ViewerSink::on_finish(const pipeline::RunEnd& end) {
  std::optional<std::vector<VoxelSample>> final_map;
  // Once, at the end: the page then shows exactly the map that was saved.
  if (end.map != nullptr) final_map = map_samples(*end.map);
  {
    std::lock_guard lock(mutex_);
    pending_.stats = end.stats;
    pending_.final_map = std::move(final_map);
    pending_.finished = true;
  }
  wake_.notify_one();  // no flush here: the sink thread never waits on the viewer
}

bool ViewerSink::pending_locked() const {
  const bool frames = std::any_of(pending_.frames.begin(), pending_.frames.end(),
                                  [](const auto& f) { return f.has_value(); });
  return frames || pending_.scan || !pending_voxels_.empty() || pending_.final_map ||
         !pending_.positions.empty() || pending_.stats || pending_.finished;
}

void ViewerSink::run_worker() {
  std::unique_lock lock(mutex_);
  for (;;) {
    wake_.wait(lock, [&] { return stop_ || pending_locked(); });
    if (!pending_locked()) break;  // stop_ and nothing left
    Batch batch = std::move(pending_);
    pending_ = Batch{};
    batch.voxels.reserve(pending_voxels_.size());
    for (const auto& [key, v] : pending_voxels_) batch.voxels.push_back(v);
    pending_voxels_.clear();
    const ViewerCounters counters = counters_;
    busy_ = true;
    lock.unlock();
    apply(batch);  // rendering and encoding happen here, never on the sink thread
    state_.set_counters(counters);
    lock.lock();
    busy_ = false;
    idle_.notify_all();
  }
  busy_ = false;
  idle_.notify_all();
}

void ViewerSink::apply(Batch& batch) {
  for (auto& f : batch.frames) {
    if (!f) continue;
    const cv::Mat overlay =
        pipeline::render_overlay(f->image, f->labels, f->width, f->height,
                                 f->detections ? &*f->detections : nullptr, state_.taxonomy());
    EncodedImage image;
    image.camera = f->camera_name;
    image.id = f->id;
    image.mime = "image/jpeg";
    image.bytes = std::make_shared<const std::string>(encode_jpeg(overlay, options_.jpeg_quality));
    state_.set_image(f->camera, std::move(image));
  }
  if (!batch.voxels.empty()) state_.update_voxels(batch.voxels);
  if (batch.final_map) state_.replace_voxels(*batch.final_map);
  for (const auto& p : batch.positions) state_.add_position(p);
  if (batch.scan) state_.set_scan(std::move(*batch.scan));
  if (batch.stats) state_.set_stages(batch.stats->stages, batch.stats->wall_s);
  if (batch.finished) state_.set_finished();
}

void ViewerSink::flush() {
  std::unique_lock lock(mutex_);
  idle_.wait(lock, [&] { return !busy_ && !pending_locked(); });
}

ViewerCounters ViewerSink::counters() const {
  std::lock_guard lock(mutex_);
  return counters_;
}

}  // namespace semfuse::viewer
