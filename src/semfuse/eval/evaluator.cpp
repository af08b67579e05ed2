#include "semfuse/eval/evaluator.hpp"

#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>

#include "semfuse/core/voxel_key.hpp"

namespace semfuse::eval {

namespace {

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

/// z-depth in metres at w × h (nearest), from millimetres (CV_16UC1) or metres (CV_32FC1).
std::vector<float> depth_metres(const cv::Mat& depth, int w, int h) {
  std::vector<float> out;
  if (depth.empty()) return out;
  const cv::Mat d = resize_nearest(depth, w, h);
  out.resize(static_cast<std::size_t>(w) * h);
  for (int v = 0; v < h; ++v) {
    for (int u = 0; u < w; ++u) {
      out[static_cast<std::size_t>(v) * w + u] =
          d.type() == CV_16UC1 ? 1e-3f * static_cast<float>(d.at<std::uint16_t>(v, u))
                               : d.at<float>(v, u);
    }
  }
  return out;
}

double flip_rate(const std::vector<std::unique_ptr<LabelFlipRate>>& rates) {
  std::uint64_t flips = 0, compared = 0;
  for (const auto& r : rates) flips += r->flips(), compared += r->compared();
  return compared ? static_cast<double>(flips) / static_cast<double>(compared)
                  : std::numeric_limits<double>::quiet_NaN();
}

}  // namespace

Evaluator::Evaluator(const Taxonomy& taxonomy, EvaluatorConfig config, std::size_t cameras,
                     data::LidarSegmentationModel* reference, const data::GtVoxelMap* gt_map,
                     double gt_voxel_size_m)
    : tax_(taxonomy),
      config_(config),
      reference_(reference),
      C_(taxonomy.size()),
      cm_ref_(C_),
      cm_ref_fov_(C_),
      cm_lidar_(C_),
      cm_lidar_fov_(C_),
      cm_fused_(C_),
      cm_fused_fov_(C_),
      cm_overlay_fov_(C_),
      vx_lidar_(C_),
      vx_lidar_fov_(C_),
      vx_fused_(C_),
      vx_fused_fov_(C_),
      vx_overlay_fov_(C_),
      cm_img_raw_(C_),
      cm_img_fused_(C_),
      gt_voxel_size_m_(gt_voxel_size_m) {
  LabelFlipConfig fc;
  fc.pixel_stride = config.flip_pixel_stride;
  for (std::size_t k = 0; k < cameras; ++k) {
    flip_raw_.push_back(std::make_unique<LabelFlipRate>(taxonomy, fc));
    flip_fused_.push_back(std::make_unique<LabelFlipRate>(taxonomy, fc));
  }
  if (gt_map != nullptr) {
    use_gt_map(*gt_map);
  } else {
    on_the_way_ = std::make_unique<GtVoxelAccumulator>(gt_voxel_size_m, C_);
  }
}

Evaluator::~Evaluator() = default;

void Evaluator::use_gt_map(const data::GtVoxelMap& map) {
  gt_voxel_size_m_ = map.voxel_size_m;
  gt_voxels_.reserve(map.voxels.size());
  for (const auto& v : map.voxels) gt_voxels_[pack_voxel_key(v.ix, v.iy, v.iz)] = v.label;
}

void Evaluator::add_scan(const ScanResult& r) {
  const data::LidarScan& scan = *r.scan;
  const std::size_t n = r.fused->size();
  if (on_the_way_) on_the_way_->add(scan, *r.trajectory, r.calibration->T_B_L);
  if (scan.gt_labels.size() != n || n == 0) return;
  std::vector<std::uint8_t> fov(n, 0);
  if (r.image_overlay != nullptr) {
    const auto& src = r.image_overlay->sources;
    for (std::size_t i = 0; i < n && i < src.size(); ++i) {
      fov[i] = (src[i] & ~static_cast<std::uint16_t>(kSourceLidar)) != 0;
    }
  }
  std::vector<Label> lidar_labels;
  if (r.lidar != nullptr && r.lidar->rows() == n) lidar_labels = r.lidar->argmax();
  const std::vector<Label>& gt = scan.gt_labels;
  if (!lidar_labels.empty()) {
    cm_lidar_.add(gt, lidar_labels);
    cm_lidar_fov_.add(gt, lidar_labels, fov);
  }
  cm_fused_.add(gt, *r.fused);
  cm_fused_fov_.add(gt, *r.fused, fov);
  if (reference_) {
    const std::vector<Label> ref = reference_->segment(scan, *r.calibration).argmax();
    cm_ref_.add(gt, ref);
    cm_ref_fov_.add(gt, ref, fov);
    reference_scored_ = true;
  }
  if (r.image_overlay != nullptr) cm_overlay_fov_.add(gt, r.image_overlay->labels, fov);
  score_voxels(r, lidar_labels.empty() ? nullptr : &lidar_labels, fov);
}

void Evaluator::score_voxels(const ScanResult& r, const std::vector<Label>* lidar_labels,
                             const std::vector<std::uint8_t>& fov) {
  // Against the GT voxel map: every point takes the label of the GT voxel it falls in.
  if (gt_voxels_.empty() || r.points_W == nullptr) return;
  const std::size_t n = r.fused->size();
  std::vector<Label> vgt(n, *tax_.ignore_label());
  const double inv = 1.0 / gt_voxel_size_m_;
  for (std::size_t i = 0; i < n; ++i) {
    const auto key = voxel_key_of(r.points_W->point(i), inv);
    if (!key) continue;
    const auto it = gt_voxels_.find(*key);
    if (it != gt_voxels_.end()) vgt[i] = it->second;
  }
  if (lidar_labels != nullptr) {
    vx_lidar_.add(vgt, *lidar_labels);
    vx_lidar_fov_.add(vgt, *lidar_labels, fov);
  }
  vx_fused_.add(vgt, *r.fused);
  vx_fused_fov_.add(vgt, *r.fused, fov);
  if (r.image_overlay != nullptr) vx_overlay_fov_.add(vgt, r.image_overlay->labels, fov);
}

void Evaluator::add_frame(const FrameResult& r) {
  ++image_results_;
  if (r.raw == nullptr) return;
  const data::CameraFrame& f = *r.frame;
  if (f.gt_labels.empty() ||
      (image_results_ - 1) % static_cast<std::size_t>(config_.image_every) != 0) {
    return;
  }
  ++frames_evaluated_;
  const int w = r.raw->width(), h = r.raw->height();
  const std::vector<Label> raw_labels = r.raw->argmax();
  const std::vector<Label> gt = mat_to_labels(resize_nearest(f.gt_labels, w, h));
  cm_img_raw_.add(gt, raw_labels);
  cm_img_fused_.add(gt, *r.fused);
  const std::vector<float> depth = depth_metres(f.depth_mm, w, h);
  const auto T_W_B = r.trajectory->try_at(f.stamp);
  if (!T_W_B || r.camera >= flip_raw_.size()) return;
  FlipFrame ff;
  ff.ground_truth = &gt;
  ff.depth_m = depth.empty() ? nullptr : &depth;
  ff.width = w;
  ff.height = h;
  ff.camera = r.calibration->camera.scaled(w, h);
  ff.T_W_C = *T_W_B * r.calibration->T_B_C;
  ff.predicted = &raw_labels;
  flip_raw_[r.camera]->add(ff);
  ff.predicted = r.fused;
  flip_fused_[r.camera]->add(ff);
}

IouResult Evaluator::score_map(const SemanticCloud* map) const {
  ConfusionMatrix cm(C_);
  if (map != nullptr && !gt_voxels_.empty()) {
    const double inv = 1.0 / gt_voxel_size_m_;
    for (std::size_t i = 0; i < map->size(); ++i) {
      const auto key = voxel_key_of(map->points.point(i), inv);
      if (!key) continue;
      const auto it = gt_voxels_.find(*key);
      if (it != gt_voxels_.end()) cm.add(it->second, map->labels[i]);
    }
  }
  return cm.iou(tax_);
}

void Evaluator::finish(const SemanticCloud* map_infinite, const SemanticCloud* map_window,
                       RunReport* report) {
  report->cloud.lidar_only = cm_lidar_.iou(tax_);
  report->cloud.lidar_only_fov = cm_lidar_fov_.iou(tax_);
  report->cloud.fused = cm_fused_.iou(tax_);
  report->cloud.fused_fov = cm_fused_fov_.iou(tax_);
  report->cloud.image_overlay_fov = cm_overlay_fov_.iou(tax_);
  if (reference_ && reference_scored_ && cm_ref_.total() > 0) {
    const bool main_adapted = reference_->name().find("unadapted") != std::string::npos;
    report->cloud.reference_name = main_adapted ? "lidar_only_unadapted" : "lidar_only_adapted";
    report->cloud.reference = cm_ref_.iou(tax_);
    report->cloud.reference_fov = cm_ref_fov_.iou(tax_);
  }
  report->cloud_voxel.lidar_only = vx_lidar_.iou(tax_);
  report->cloud_voxel.lidar_only_fov = vx_lidar_fov_.iou(tax_);
  report->cloud_voxel.fused = vx_fused_.iou(tax_);
  report->cloud_voxel.fused_fov = vx_fused_fov_.iou(tax_);
  report->cloud_voxel.image_overlay_fov = vx_overlay_fov_.iou(tax_);
  report->image.raw = cm_img_raw_.iou(tax_);
  report->image.fused = cm_img_fused_.iou(tax_);
  report->image.flip_rate_raw = flip_rate(flip_raw_);
  report->image.flip_rate_fused = flip_rate(flip_fused_);
  report->image.frames_evaluated = frames_evaluated_;
  // A GT map built from the scans of the run is known only now.
  if (gt_voxels_.empty() && on_the_way_) use_gt_map(on_the_way_->result());
  report->map.infinite = score_map(map_infinite);
  report->map.window = score_map(map_window);
}

}  // namespace semfuse::eval
