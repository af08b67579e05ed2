#include "semfuse/pipeline/sinks.hpp"

#include <opencv2/imgproc.hpp>

#include "semfuse/eval/report.hpp"
#include "semfuse/io/atomic_file.hpp"
#include "semfuse/io/image_io.hpp"
#include "semfuse/io/ply.hpp"
#include "semfuse/map/semantic_map.hpp"

namespace semfuse::pipeline {
namespace fs = std::filesystem;

namespace {

cv::Mat resize_nearest(const cv::Mat& m, int w, int h) {
  if (m.empty() || (m.cols == w && m.rows == h)) return m;
  cv::Mat out;
  cv::resize(m, out, {w, h}, 0, 0, cv::INTER_NEAREST);
  return out;
}

bool every(std::size_t count, int n) { return (count - 1) % static_cast<std::size_t>(n) == 0; }

/// The map cloud written to map.ply: the infinite horizon unless it is absent or empty.
const SemanticCloud* map_to_write(const RunEnd& end) {
  if (end.map_infinite && end.map_infinite->size() > 0) return &*end.map_infinite;
  if (end.map_window) return &*end.map_window;
  return end.map_infinite ? &*end.map_infinite : nullptr;
}

}  // namespace

namespace {

/// `label_mat` (CV_8UC1, any size) coloured over `image` (scaled to it), detections drawn.
cv::Mat overlay_of(const cv::Mat& image, const cv::Mat& label_mat,
                   const std::vector<Detection>* detections, const Taxonomy& taxonomy) {
  cv::Mat rgb = image;
  if (rgb.channels() == 1) cv::cvtColor(rgb, rgb, cv::COLOR_GRAY2BGR);
  cv::Mat overlay =
      io::overlay_labels(rgb, resize_nearest(label_mat, rgb.cols, rgb.rows), taxonomy);
  if (detections != nullptr) io::draw_detections(overlay, *detections, taxonomy);
  return overlay;
}

}  // namespace

FrameImages render_frame(const FusedFrame& f, const Taxonomy& taxonomy) {
  if (f.raw == nullptr || f.labels == nullptr) return {};
  FrameImages out;
  out.labels = io::labels_to_mat(*f.labels, f.raw->width(), f.raw->height());
  out.overlay = overlay_of(f.frame->image, out.labels, f.detections, taxonomy);
  return out;
}

cv::Mat render_overlay(const cv::Mat& image, const std::vector<Label>& labels, int width,
                       int height, const std::vector<Detection>* detections,
                       const Taxonomy& taxonomy) {
  return overlay_of(image, io::labels_to_mat(labels, width, height), detections, taxonomy);
}

OutputSink::OutputSink(fs::path dir, config::OutputConfig config, const Taxonomy& taxonomy)
    : dir_(std::move(dir)), config_(config), tax_(taxonomy) {}

void OutputSink::on_scan(const FusedScan& scan) {
  ++scans_;
  if (!config_.clouds || !every(scans_, config_.clouds_every)) return;
  io::SemanticPlyOptions po;
  po.with_probabilities = config_.cloud_probabilities;
  po.with_sources = true;
  io::write_semantic_ply(dir_ / "clouds" / (scan.id + ".ply"), *scan.cloud, tax_, po);
  ++clouds_written_;
}

void OutputSink::on_frame(const FusedFrame& f) {
  ++frames_;
  if (f.raw == nullptr || !config_.images || !every(frames_, config_.images_every)) return;
  const FrameImages images = render_frame(f, tax_);
  const fs::path dir = dir_ / "images" / f.calibration->cameras[f.camera].name;
  io::write_png(dir / (f.id + "_overlay.png"), images.overlay);
  io::write_png(dir / (f.id + "_labels.png"), images.labels);
  ++images_written_;
}

void OutputSink::on_finish(const RunEnd& end) {
  if (end.map == nullptr || !config_.map) return;
  const SemanticCloud* cloud = map_to_write(end);
  const SemanticCloud empty;
  const SemanticCloud& map_cloud = cloud != nullptr ? *cloud : empty;
  io::write_semantic_ply(dir_ / "map.ply", map_cloud, tax_);
  io::write_file_atomic(dir_ / "map.semfuse-map",
                        [&](std::ostream& out) { end.map->save(out, tax_.fingerprint()); });
  io::write_png(dir_ / "map_topdown.png", eval::render_top_down(map_cloud, tax_));
}

void EvaluationSink::on_scan(const FusedScan& scan) {
  if (!enabled_) return;
  eval::ScanResult r;
  r.scan = scan.scan;
  r.calibration = scan.calibration;
  r.lidar = scan.lidar;
  r.fused = &scan.cloud->labels;
  r.image_overlay = scan.image_overlay;
  r.points_W = scan.points_W;
  r.trajectory = scan.trajectory;
  evaluator_.add_scan(r);
}

void EvaluationSink::on_frame(const FusedFrame& frame) {
  if (!enabled_) return;
  eval::FrameResult r;
  r.camera = frame.camera;
  r.calibration = &frame.calibration->cameras[frame.camera];
  r.frame = frame.frame;
  r.raw = frame.raw;
  r.fused = frame.labels;
  r.trajectory = frame.trajectory;
  evaluator_.add_frame(r);
}

void EvaluationSink::on_finish(const RunEnd& end) {
  evaluator_.finish(end.map_infinite ? &*end.map_infinite : nullptr,
                    end.map_window ? &*end.map_window : nullptr, &scores_);
  scores_.map.voxels = end.map != nullptr ? end.map->size() : 0;
}

}  // namespace semfuse::pipeline
