#include "semfuse/fusion/cloud_fusion.hpp"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <tuple>

#include "semfuse/core/error.hpp"
#include "semfuse/fusion/depth_cluster.hpp"
#include "semfuse/fusion/detection_weight.hpp"

namespace semfuse {

namespace {

constexpr std::uint16_t kInvalidBin = 0xFFFF;
constexpr std::size_t kMaxCameras = 14;  // sources bits 1..14 (semantic_cloud.hpp)

using Matrix34f = Eigen::Matrix<float, 3, 4>;

Matrix34f to_matrix34f(const Eigen::Isometry3d& T) { return T.matrix().topRows<3>().cast<float>(); }

bool detection_usable(const Detection& d, std::size_t classes) {
  const Box2f& b = d.box;
  return std::isfinite(b.x0) && std::isfinite(b.y0) && std::isfinite(b.x1) && std::isfinite(b.y1) &&
         b.x1 > b.x0 && b.y1 > b.y0 && d.label < classes && std::isfinite(d.score) &&
         d.score >= 0.f && d.score <= 1.f;
}

}  // namespace

const char* to_string(CameraSkip reason) {
  switch (reason) {
    case CameraSkip::kNone:
      return "none";
    case CameraSkip::kNoInput:
      return "no input";
    case CameraSkip::kBadCamera:
      return "bad camera model";
    case CameraSkip::kWrongClassCount:
      return "wrong class count";
    case CameraSkip::kBadProbabilityImage:
      return "bad probability image";
    case CameraSkip::kStampOutsideTrajectory:
      return "stamp outside trajectory";
  }
  return "unknown";
}

Pose motion_compensated_T_C_L(const Trajectory& T_W_B, const Pose& T_B_C, const Pose& T_B_L,
                              Stamp t_camera, Stamp t_point) {
  return T_B_C.inverse() * T_W_B.relative(t_camera, t_point) * T_B_L;
}

struct CloudFusion::Arena {
  explicit Arena(int threads) : arena(threads) {}
  tbb::task_arena arena;
};

/// A point that projects into a camera.
struct CloudFusion::Hit {
  float u, v;           ///< pixel in the camera (detection-box) resolution
  float z;              ///< camera-frame depth
  std::uint32_t point;  ///< input index
  std::uint16_t bin;
  std::uint16_t occluded;
};

/// One eq. 3 update: point takes `label` with weight w_det.
struct CloudFusion::DetectionRecord {
  std::uint32_t point;
  float weight;
  std::uint16_t camera;
  std::uint16_t box;
  Label label;
};

/// Per-camera buffers, reused across scans.
struct CloudFusion::CameraWork {
  CameraFusionStats stats;
  std::vector<Matrix34f> T_C_L;  ///< per time bin (one when motion compensation is off)
  std::vector<Hit> hits;
  std::vector<float> zbuf;
  std::vector<std::uint32_t> row_start;
  std::vector<std::uint32_t> order;  ///< sampled hits sorted by probability-image row
  std::vector<float> uvp;            ///< probability-image pixel of each hit
  std::vector<std::uint32_t> sample_point;
  std::vector<float> samples;                             ///< sample_point.size() × C
  std::vector<std::uint32_t> boxes;                       ///< usable detection indices
  std::vector<std::pair<float, std::uint32_t>> box_hits;  ///< (depth, hit) of one box
  std::vector<float> box_depths;
  std::vector<DetectionRecord> records;
  // Normalised-plane bounds of the image (cached per camera model), for early rejection.
  PinholeCamera bounds_camera;
  bool bounds_set = false;
  float xn_min = 0, xn_max = 0, yn_min = 0, yn_max = 0;
};

CloudFusion::CloudFusion(CloudFusionConfig config, std::size_t num_classes)
    : config_(config), classes_(num_classes) {
  const CloudFusionConfig& c = config_;
  ensure<InputError>(num_classes >= 1 && num_classes <= 255,
                     "cloud fusion: num_classes must be in [1, 255], got {}", num_classes);
  ensure<InputError>(c.w_img >= 0.f && c.w_img <= 1.f,
                     "cloud fusion: w_img must be in [0, 1], got {}", c.w_img);
  ensure<InputError>(c.foreground_quantile >= 0.f && c.foreground_quantile <= 1.f,
                     "cloud fusion: foreground_quantile must be in [0, 1], got {}",
                     c.foreground_quantile);
  ensure<InputError>(c.depth_gap_m > 0.f, "cloud fusion: depth_gap_m must be > 0, got {}",
                     c.depth_gap_m);
  ensure<InputError>(c.ground_margin_m >= 0.f, "cloud fusion: ground_margin_m must be >= 0, got {}",
                     c.ground_margin_m);
  ensure<InputError>(c.occlusion_cell_px >= 1,
                     "cloud fusion: occlusion_cell_px must be >= 1, got {}", c.occlusion_cell_px);
  ensure<InputError>(c.occlusion_tolerance_m >= 0.f && c.occlusion_tolerance_fraction >= 0.f,
                     "cloud fusion: occlusion tolerances must be >= 0, got {} m and {}",
                     c.occlusion_tolerance_m, c.occlusion_tolerance_fraction);
  ensure<InputError>(c.min_range_m >= 0.f && c.max_range_m > c.min_range_m,
                     "cloud fusion: need 0 <= min_range_m < max_range_m, got {} and {}",
                     c.min_range_m, c.max_range_m);
  ensure<InputError>(c.min_depth_m > 0.f, "cloud fusion: min_depth_m must be > 0, got {}",
                     c.min_depth_m);
  ensure<InputError>(c.time_bins_per_scan >= 1 && c.time_bins_per_scan < kInvalidBin,
                     "cloud fusion: time_bins_per_scan must be in [1, {}], got {}", kInvalidBin - 1,
                     c.time_bins_per_scan);
  ensure<InputError>(c.threads >= 1, "cloud fusion: threads must be >= 1, got {}", c.threads);
  ensure<InputError>(c.unobserved_label >= -1 && c.unobserved_label < static_cast<int>(num_classes),
                     "cloud fusion: unobserved_label must be -1 or a class index below {}, got {}",
                     num_classes, c.unobserved_label);
  if (c.threads > 1) arena_ = std::make_unique<Arena>(c.threads);
}

CloudFusion::~CloudFusion() = default;
CloudFusion::CloudFusion(CloudFusion&&) noexcept = default;
CloudFusion& CloudFusion::operator=(CloudFusion&&) noexcept = default;

template <typename F>
void CloudFusion::parallel_for(std::size_t n, std::size_t grain, F&& f) {
  if (!arena_ || n <= grain) {
    f(std::size_t{0}, n);
    return;
  }
  arena_->arena.execute([&] {
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, n, grain),
                      [&](const tbb::blocked_range<std::size_t>& r) { f(r.begin(), r.end()); });
  });
}

CloudFusionResult CloudFusion::fuse(const PointCloud& points_L,
                                    const ClassProbabilities* lidar_probabilities,
                                    const Trajectory& T_W_B, const Pose& T_B_L,
                                    std::span<const CameraObservation> cameras) {
  CloudFusionResult result;
  fuse_into(points_L, lidar_probabilities, T_W_B, T_B_L, cameras, &result);
  return result;
}

void CloudFusion::fuse_into(const PointCloud& points_L,
                            const ClassProbabilities* lidar_probabilities, const Trajectory& T_W_B,
                            const Pose& T_B_L, std::span<const CameraObservation> cameras,
                            CloudFusionResult* result) {
  // Arguments: anything wrong here makes the whole call meaningless.
  ensure<InputError>(result != nullptr, "cloud fusion: result must not be null");
  points_L.validate("cloud fusion: points_L");
  const std::size_t n = points_L.size();
  if (lidar_probabilities != nullptr) {
    ensure<InputError>(
        lidar_probabilities->rows() == n && lidar_probabilities->classes() == classes_,
        "cloud fusion: lidar_probabilities is {}x{}, expected {} points x {} classes",
        lidar_probabilities->rows(), lidar_probabilities->classes(), n, classes_);
    if (config_.validate_probabilities) {
      require_valid(*lidar_probabilities, "cloud fusion: lidar_probabilities");
    }
  }
  ensure<InputError>(cameras.size() <= kMaxCameras,
                     "cloud fusion: at most {} cameras (source bits), got {}", kMaxCameras,
                     cameras.size());
  ensure<InputError>(cameras.empty() || !config_.motion_compensation || !T_W_B.empty(),
                     "cloud fusion: motion compensation needs a trajectory, but T_W_B is empty");

  CloudFusionStats& stats = result->stats;
  stats.points = n;
  stats.skipped_non_finite = stats.skipped_out_of_range = stats.skipped_out_of_trajectory = 0;
  stats.seen_by_camera = 0;

  // 1. Valid points grouped by capture-time bin; one pose T_W_L per bin (eq. 1, right half).
  prepare_points(points_L, T_W_B, T_B_L, &stats);

  // 2. Per camera: project (eq. 1), occlusion test, bilinear sampling, foreground selection.
  while (work_.size() < cameras.size()) work_.push_back(std::make_unique<CameraWork>());
  parallel_for(cameras.size(), 1, [&](std::size_t begin, std::size_t end) {
    for (std::size_t k = begin; k < end; ++k) {
      process_camera(k, cameras[k], points_L, T_W_B, T_B_L);
    }
  });

  // 3. Eq. 2 (image probabilities), eq. 3 (detections), labels and source bits.
  combine(lidar_probabilities, cameras, result);
  result->cloud.points = points_L;

  stats.cameras.resize(cameras.size());
  for (std::size_t k = 0; k < cameras.size(); ++k) {
    const std::string& name = cameras[k].name;
    stats.cameras[k] = work_[k]->stats;
    stats.cameras[k].name = name;
  }
}

void CloudFusion::prepare_points(const PointCloud& points_L, const Trajectory& T_W_B,
                                 const Pose& T_B_L, CloudFusionStats* stats) {
  const std::size_t n = points_L.size();
  const bool has_time = points_L.has_time();
  const float min_r2 = config_.min_range_m * config_.min_range_m;
  const float max_r2 = config_.max_range_m * config_.max_range_m;
  point_bin_.resize(n);
  std::int32_t t_min = std::numeric_limits<std::int32_t>::max();
  std::int32_t t_max = std::numeric_limits<std::int32_t>::min();
  std::size_t non_finite = 0, out_of_range = 0;
  for (std::size_t i = 0; i < n; ++i) {
    const float x = points_L.x[i], y = points_L.y[i], z = points_L.z[i];
    const float r2 = x * x + y * y + z * z;
    if (!std::isfinite(r2)) {
      point_bin_[i] = kInvalidBin;
      ++non_finite;
      continue;
    }
    if (r2 < min_r2 || r2 > max_r2) {
      point_bin_[i] = kInvalidBin;
      ++out_of_range;
      continue;
    }
    point_bin_[i] = 0;
    if (has_time) {
      t_min = std::min(t_min, points_L.time_offset_ns[i]);
      t_max = std::max(t_max, points_L.time_offset_ns[i]);
    }
  }
  stats->skipped_non_finite = non_finite;
  stats->skipped_out_of_range = out_of_range;

  const bool timed = has_time && t_max > t_min;
  bins_ = timed ? config_.time_bins_per_scan : 1;
  const std::int64_t span = timed ? std::int64_t{t_max} - t_min + 1 : 1;
  bin_start_.assign(static_cast<std::size_t>(bins_) + 1, 0);
  bin_time_sum_.assign(static_cast<std::size_t>(bins_), 0);
  for (std::size_t i = 0; i < n; ++i) {
    if (point_bin_[i] == kInvalidBin) continue;
    std::int64_t t = 0;
    std::uint16_t b = 0;
    if (timed) {
      t = points_L.time_offset_ns[i];
      b = static_cast<std::uint16_t>((t - t_min) * bins_ / span);
    } else if (has_time) {
      t = points_L.time_offset_ns[i];
    }
    point_bin_[i] = b;
    ++bin_start_[b + 1];
    bin_time_sum_[b] += t;
  }

  // Mean capture time and pose of each bin.
  const bool need_poses = config_.motion_compensation || config_.ground_test;
  bin_stamp_.resize(static_cast<std::size_t>(bins_));
  bin_valid_.resize(static_cast<std::size_t>(bins_));
  bin_T_W_L_.resize(static_cast<std::size_t>(bins_));
  const Eigen::Isometry3d iso_B_L = T_B_L.isometry();
  std::size_t out_of_trajectory = 0;
  for (int b = 0; b < bins_; ++b) {
    const std::uint32_t count = bin_start_[b + 1];
    const Stamp offset =
        count > 0 ? static_cast<Stamp>(std::llround(static_cast<double>(bin_time_sum_[b]) / count))
                  : 0;
    bin_stamp_[b] = points_L.stamp + offset;
    bin_valid_[b] = 1;
    bin_T_W_L_[b] = iso_B_L;
    if (count == 0 || !need_poses) continue;
    if (const auto T = T_W_B.try_at(bin_stamp_[b])) {
      bin_T_W_L_[b] = T->isometry() * iso_B_L;
    } else if (config_.motion_compensation) {
      bin_valid_[b] = 0;
      out_of_trajectory += count;
    }
  }
  stats->skipped_out_of_trajectory = out_of_trajectory;

  // Counting sort of the valid points by bin (structure of arrays).
  for (int b = 0; b < bins_; ++b) bin_start_[b + 1] += bin_start_[b];
  const std::size_t valid = bin_start_[bins_];
  sx_.resize(valid);
  sy_.resize(valid);
  sz_.resize(valid);
  sidx_.resize(valid);
  bin_time_sum_.assign(bin_start_.begin(), bin_start_.end() - 1);  // reused as write cursors
  for (std::size_t i = 0; i < n; ++i) {
    const std::uint16_t b = point_bin_[i];
    if (b == kInvalidBin) continue;
    const auto j = static_cast<std::size_t>(bin_time_sum_[b]++);
    sx_[j] = points_L.x[i];
    sy_[j] = points_L.y[i];
    sz_[j] = points_L.z[i];
    sidx_[j] = static_cast<std::uint32_t>(i);
  }
}

void CloudFusion::process_camera(std::size_t k, const CameraObservation& cam,
                                 const PointCloud& points_L, const Trajectory& T_W_B,
                                 const Pose& T_B_L) {
  CameraWork& w = *work_[k];
  w.stats = CameraFusionStats{};
  w.hits.clear();
  w.sample_point.clear();
  w.samples.clear();
  w.records.clear();
  w.boxes.clear();
  const auto skip = [&](CameraSkip reason) { w.stats.skipped = reason; };

  // Input checks: a bad camera is skipped, the others go on.
  if (cam.camera.width() <= 0 || cam.camera.height() <= 0) return skip(CameraSkip::kBadCamera);
  const ProbabilityImage* image = cam.probabilities;
  if (image != nullptr) {
    if (image->classes() != classes_) return skip(CameraSkip::kWrongClassCount);
    if (image->width() <= 0 || image->height() <= 0 ||
        image->storage().size() != image->pixels() * image->classes()) {
      return skip(CameraSkip::kBadProbabilityImage);
    }
    if (config_.validate_probabilities &&
        !check_probabilities(image->data(), image->pixels(), image->classes()).ok()) {
      return skip(CameraSkip::kBadProbabilityImage);
    }
  }
  if (config_.fuse_detections && cam.detections != nullptr) {
    const std::vector<Detection>& dets = *cam.detections;
    for (std::size_t d = 0; d < dets.size(); ++d) {
      if (detection_usable(dets[d], classes_)) {
        w.boxes.push_back(static_cast<std::uint32_t>(d));
      } else {
        ++w.stats.detections_rejected;
      }
    }
  }
  if (image == nullptr && w.boxes.empty()) return skip(CameraSkip::kNoInput);
  if (config_.motion_compensation && !T_W_B.covers(cam.stamp)) {
    return skip(CameraSkip::kStampOutsideTrajectory);
  }

  // Eq. 1 per time bin: T_C_L = T_C_W(tc) · T_W_L(ts) = T_C_B · T_B(tc)_B(ts) · T_B_L.
  if (config_.motion_compensation) {
    const Eigen::Isometry3d T_C_W = (T_W_B.at(cam.stamp) * cam.T_B_C).inverse().isometry();
    w.T_C_L.resize(static_cast<std::size_t>(bins_));
    for (int b = 0; b < bins_; ++b) w.T_C_L[b] = to_matrix34f(T_C_W * bin_T_W_L_[b]);
  } else {
    w.T_C_L.assign(1, to_matrix34f((cam.T_B_C.inverse() * T_B_L).isometry()));
  }

  project_camera(w, cam, image == nullptr);
  w.stats.in_view = w.hits.size();
  if (config_.occlusion) apply_occlusion(w, cam);
  if (image != nullptr) sample_camera(w, *image, cam.camera);
  if (!w.boxes.empty()) select_detections(w, k, cam, points_L);
}

void CloudFusion::project_camera(CameraWork& w, const CameraObservation& cam, bool boxes_only) {
  const PinholeCamera& camera = cam.camera;
  // Normalised-plane bounds of the image with a margin: cheap rejection before distortion.
  const bool same_camera =
      w.bounds_set && w.bounds_camera.width() == camera.width() &&
      w.bounds_camera.height() == camera.height() && w.bounds_camera.fx() == camera.fx() &&
      w.bounds_camera.fy() == camera.fy() && w.bounds_camera.cx() == camera.cx() &&
      w.bounds_camera.cy() == camera.cy() &&
      std::memcmp(&w.bounds_camera.distortion(), &camera.distortion(), sizeof(Distortion)) == 0;
  if (!same_camera) {
    double x0 = 1e30, x1 = -1e30, y0 = 1e30, y1 = -1e30;
    bool ok = true;
    constexpr int kSteps = 32;
    const double W = camera.width() - 0.5, H = camera.height() - 0.5;
    for (int s = 0; s <= kSteps; ++s) {
      const double a = static_cast<double>(s) / kSteps;
      for (const Eigen::Vector2d& uv :
           {Eigen::Vector2d(-0.5 + a * (W + 0.5), -0.5), Eigen::Vector2d(-0.5 + a * (W + 0.5), H),
            Eigen::Vector2d(-0.5, -0.5 + a * (H + 0.5)),
            Eigen::Vector2d(W, -0.5 + a * (H + 0.5))}) {
        const Eigen::Vector2d xn = camera.undistort_normalized(uv);
        if (!xn.allFinite()) ok = false;
        x0 = std::min(x0, xn.x());
        x1 = std::max(x1, xn.x());
        y0 = std::min(y0, xn.y());
        y1 = std::max(y1, xn.y());
      }
    }
    if (!ok || camera.distortion().is_zero()) {
      // Without distortion the bounds are exact; with a failed inversion, no early rejection.
      x0 = ok ? x0 : -1e30;
      x1 = ok ? x1 : 1e30;
      y0 = ok ? y0 : -1e30;
      y1 = ok ? y1 : 1e30;
    }
    const double mx = 0.05 * (x1 - x0) + 1e-3, my = 0.05 * (y1 - y0) + 1e-3;
    w.xn_min = static_cast<float>(x0 - mx);
    w.xn_max = static_cast<float>(x1 + mx);
    w.yn_min = static_cast<float>(y0 - my);
    w.yn_max = static_cast<float>(y1 + my);
    w.bounds_camera = camera;
    w.bounds_set = true;
  }

  // A camera with boxes only needs the points in (the occlusion cells of) its boxes.
  float rx0 = -1e30f, ry0 = -1e30f, rx1 = 1e30f, ry1 = 1e30f;
  if (boxes_only) {
    rx0 = ry0 = 1e30f;
    rx1 = ry1 = -1e30f;
    for (const std::uint32_t d : w.boxes) {
      const Box2f& b = (*cam.detections)[d].box;
      rx0 = std::min(rx0, b.x0);
      ry0 = std::min(ry0, b.y0);
      rx1 = std::max(rx1, b.x1);
      ry1 = std::max(ry1, b.y1);
    }
    if (config_.occlusion) {
      const float cell = static_cast<float>(config_.occlusion_cell_px);
      rx0 = std::floor((rx0 + 0.5f) / cell) * cell - 0.5f;
      ry0 = std::floor((ry0 + 0.5f) / cell) * cell - 0.5f;
      rx1 = (std::floor((rx1 + 0.5f) / cell) + 1.f) * cell - 0.5f;
      ry1 = (std::floor((ry1 + 0.5f) / cell) + 1.f) * cell - 0.5f;
    }
  }

  const float min_depth = config_.min_depth_m;
  const float xn0 = w.xn_min, xn1 = w.xn_max, yn0 = w.yn_min, yn1 = w.yn_max;
  for (int b = 0; b < bins_; ++b) {
    if (!bin_valid_[b]) continue;
    const Matrix34f& M = w.T_C_L[config_.motion_compensation ? b : 0];
    const float r00 = M(0, 0), r01 = M(0, 1), r02 = M(0, 2), t0 = M(0, 3);
    const float r10 = M(1, 0), r11 = M(1, 1), r12 = M(1, 2), t1 = M(1, 3);
    const float r20 = M(2, 0), r21 = M(2, 1), r22 = M(2, 2), t2 = M(2, 3);
    const std::uint32_t end = bin_start_[b + 1];
    for (std::uint32_t j = bin_start_[b]; j < end; ++j) {
      const float x = sx_[j], y = sy_[j], z = sz_[j];
      const float zc = r20 * x + r21 * y + r22 * z + t2;
      if (!(zc > min_depth)) continue;
      const float xc = r00 * x + r01 * y + r02 * z + t0;
      const float yc = r10 * x + r11 * y + r12 * z + t1;
      const float inv_z = 1.f / zc;
      const float xn = xc * inv_z, yn = yc * inv_z;
      if (xn < xn0 || xn > xn1 || yn < yn0 || yn > yn1) continue;
      Eigen::Vector2f uv;
      if (!camera.project(Eigen::Vector3f(xc, yc, zc), &uv, min_depth)) continue;
      if (!camera.in_image(uv)) continue;
      if (uv.x() < rx0 || uv.x() >= rx1 || uv.y() < ry0 || uv.y() >= ry1) continue;
      w.hits.push_back({uv.x(), uv.y(), zc, sidx_[j], static_cast<std::uint16_t>(b), 0});
    }
  }
}

void CloudFusion::apply_occlusion(CameraWork& w, const CameraObservation& cam) {
  const int cell = config_.occlusion_cell_px;
  const int gw = (cam.camera.width() + cell - 1) / cell;
  const int gh = (cam.camera.height() + cell - 1) / cell;
  const float inv_cell = 1.f / static_cast<float>(cell);
  w.zbuf.assign(static_cast<std::size_t>(gw) * gh, std::numeric_limits<float>::infinity());
  const auto cell_of = [&](const Hit& h) {
    const int cx = std::clamp(static_cast<int>((h.u + 0.5f) * inv_cell), 0, gw - 1);
    const int cy = std::clamp(static_cast<int>((h.v + 0.5f) * inv_cell), 0, gh - 1);
    return static_cast<std::size_t>(cy) * gw + cx;
  };
  for (const Hit& h : w.hits) {
    float& zb = w.zbuf[cell_of(h)];
    zb = std::min(zb, h.z);
  }
  const float tol = config_.occlusion_tolerance_m, frac = config_.occlusion_tolerance_fraction;
  std::size_t occluded = 0;
  for (Hit& h : w.hits) {
    const float zb = w.zbuf[cell_of(h)];
    h.occluded = h.z > zb + tol + frac * zb;
    occluded += h.occluded;
  }
  w.stats.occluded = occluded;
}

void CloudFusion::sample_camera(CameraWork& w, const ProbabilityImage& image,
                                const PinholeCamera& camera) {
  const int W = image.width(), H = image.height();
  const std::size_t C = classes_;
  // Pixel centres at integers in both images: u' + ½ = s·(u + ½) (PinholeCamera::scaled).
  const float su = static_cast<float>(W) / camera.width();
  const float sv = static_cast<float>(H) / camera.height();
  const float u_max = static_cast<float>(W - 1), v_max = static_cast<float>(H - 1);

  // Counting sort of the visible hits by image row: the lookups then stream through the
  // image top to bottom instead of jumping between rows (the image is far larger than cache).
  const std::size_t n_hits = w.hits.size();
  w.uvp.resize(2 * n_hits);
  w.row_start.assign(static_cast<std::size_t>(H) + 1, 0);
  std::size_t visible = 0;
  for (std::size_t i = 0; i < n_hits; ++i) {
    const Hit& h = w.hits[i];
    if (h.occluded) continue;
    const float up = std::clamp((h.u + 0.5f) * su - 0.5f, 0.f, u_max);
    const float vp = std::clamp((h.v + 0.5f) * sv - 0.5f, 0.f, v_max);
    w.uvp[2 * i] = up;
    w.uvp[2 * i + 1] = vp;
    ++w.row_start[static_cast<std::size_t>(vp) + 1];
    ++visible;
  }
  for (int r = 0; r < H; ++r) w.row_start[r + 1] += w.row_start[r];
  w.order.resize(visible);
  for (std::size_t i = 0; i < n_hits; ++i) {
    if (w.hits[i].occluded) continue;
    w.order[w.row_start[static_cast<std::size_t>(w.uvp[2 * i + 1])]++] =
        static_cast<std::uint32_t>(i);
  }

  // Bilinear interpolation of the class probabilities at the sub-pixel location.
  w.sample_point.resize(visible);
  w.samples.resize(visible * C);
  const float* data = image.data();
  const auto stride = static_cast<std::size_t>(W) * C;
  constexpr std::size_t kAhead = 8;
  for (std::size_t s = 0; s < visible; ++s) {
    if (s + kAhead < visible) {
      const std::uint32_t ia = w.order[s + kAhead];
      const auto ua = static_cast<std::size_t>(w.uvp[2 * ia]);
      const auto va = static_cast<std::size_t>(w.uvp[2 * ia + 1]);
      const float* pa = data + va * stride + ua * C;
      __builtin_prefetch(pa);
      __builtin_prefetch(pa + 2 * C - 1);
      if (va + 1 < static_cast<std::size_t>(H)) {
        __builtin_prefetch(pa + stride);
        __builtin_prefetch(pa + stride + 2 * C - 1);
      }
    }
    const std::uint32_t i = w.order[s];
    const float up = w.uvp[2 * i], vp = w.uvp[2 * i + 1];
    const int u0 = static_cast<int>(up), v0 = static_cast<int>(vp);
    const float fu = up - static_cast<float>(u0), fv = vp - static_cast<float>(v0);
    const std::size_t du = u0 + 1 < W ? C : 0;
    const std::size_t dv = v0 + 1 < H ? stride : 0;
    const float* p00 =
        data + static_cast<std::size_t>(v0) * stride + static_cast<std::size_t>(u0) * C;
    const float* p01 = p00 + du;
    const float* p10 = p00 + dv;
    const float* p11 = p10 + du;
    const float w00 = (1.f - fu) * (1.f - fv), w01 = fu * (1.f - fv);
    const float w10 = (1.f - fu) * fv, w11 = fu * fv;
    float* out = w.samples.data() + s * C;
    for (std::size_t c = 0; c < C; ++c) {
      out[c] = w00 * p00[c] + w01 * p01[c] + w10 * p10[c] + w11 * p11[c];
    }
    w.sample_point[s] = w.hits[i].point;
  }
  w.stats.sampled = visible;
}

void CloudFusion::select_detections(CameraWork& w, std::size_t k, const CameraObservation& cam,
                                    const PointCloud& points_L) {
  const std::vector<Detection>& dets = *cam.detections;
  for (const std::uint32_t d : w.boxes) {
    const Detection& det = dets[d];
    // The box's visible points, by camera-frame depth.
    w.box_hits.clear();
    for (std::size_t i = 0; i < w.hits.size(); ++i) {
      const Hit& h = w.hits[i];
      if (!h.occluded && det.box.contains(h.u, h.v)) {
        w.box_hits.emplace_back(h.z, static_cast<std::uint32_t>(i));
      }
    }
    if (w.box_hits.empty()) continue;
    ++w.stats.detections_used;
    if (config_.ground_test) {
      // Heights in the world frame; drop everything near the lowest in-box point.
      w.box_depths.resize(w.box_hits.size());
      float h_min = std::numeric_limits<float>::infinity();
      for (std::size_t j = 0; j < w.box_hits.size(); ++j) {
        const Hit& h = w.hits[w.box_hits[j].second];
        const Eigen::Isometry3d& T = bin_T_W_L_[h.bin];
        const Eigen::Vector3d p(points_L.x[h.point], points_L.y[h.point], points_L.z[h.point]);
        w.box_depths[j] = static_cast<float>((T * p).z());
        h_min = std::min(h_min, w.box_depths[j]);
      }
      const float cut = h_min + config_.ground_margin_m;
      std::size_t kept = 0;
      for (std::size_t j = 0; j < w.box_hits.size(); ++j) {
        if (w.box_depths[j] >= cut) w.box_hits[kept++] = w.box_hits[j];
      }
      w.box_hits.resize(kept);
      if (kept == 0) continue;
    }
    std::size_t begin = 0, end = w.box_hits.size();
    if (config_.foreground_clustering) {
      std::sort(w.box_hits.begin(), w.box_hits.end());
      w.box_depths.resize(w.box_hits.size());
      for (std::size_t j = 0; j < w.box_hits.size(); ++j) w.box_depths[j] = w.box_hits[j].first;
      const DepthCluster cluster =
          foreground_cluster(w.box_depths, config_.foreground_quantile, config_.depth_gap_m);
      begin = cluster.begin;
      end = cluster.end;
    }
    for (std::size_t j = begin; j < end; ++j) {
      const Hit& h = w.hits[w.box_hits[j].second];
      const float weight = detection_weight(det, h.u, h.v);
      if (!(weight > 0.f)) continue;
      w.records.push_back({h.point, weight, static_cast<std::uint16_t>(k),
                           static_cast<std::uint16_t>(d), det.label});
    }
  }
  w.stats.detection_points = w.records.size();
}

void CloudFusion::combine(const ClassProbabilities* lidar,
                          std::span<const CameraObservation> cameras, CloudFusionResult* result) {
  const std::size_t n = point_bin_.size();
  const std::size_t C = classes_;
  const float wi = config_.w_img;
  const float uniform = 1.f / static_cast<float>(C);
  slot_.assign(n, -1);
  acc_.clear();
  acc_count_.clear();
  acc_bits_.clear();
  acc_point_.clear();
  const auto new_slot = [&](std::uint32_t p) {
    const auto s = static_cast<std::int32_t>(acc_point_.size());
    slot_[p] = s;
    acc_point_.push_back(p);
    acc_count_.push_back(0);
    acc_bits_.push_back(0);
    acc_.resize(acc_.size() + C);
    return s;
  };
  const auto base_row = [&](std::uint32_t p, float* row) {
    if (lidar != nullptr) {
      std::copy_n(lidar->row(p), C, row);
    } else {
      std::fill_n(row, C, uniform);
    }
  };

  // Eq. 2: c_fused = (1 − w_img)·c_lidar + w_img·c_img.
  const bool mean = config_.camera_combination == CameraCombination::kMean;
  for (std::size_t k = 0; k < cameras.size(); ++k) {
    const CameraWork& w = *work_[k];
    const std::uint16_t bit = camera_source_bit(static_cast<int>(k));
    for (std::size_t s = 0; s < w.sample_point.size(); ++s) {
      const std::uint32_t p = w.sample_point[s];
      const float* c_img = w.samples.data() + s * C;
      std::int32_t slot = slot_[p];
      const bool fresh = slot < 0;
      if (fresh) slot = new_slot(p);
      float* row = acc_.data() + static_cast<std::size_t>(slot) * C;
      if (mean) {
        for (std::size_t c = 0; c < C; ++c) row[c] += c_img[c];
      } else if (fresh && lidar == nullptr) {
        std::copy_n(c_img, C, row);
      } else {
        const float* prev = fresh ? lidar->row(p) : row;
        for (std::size_t c = 0; c < C; ++c) row[c] = (1.f - wi) * prev[c] + wi * c_img[c];
      }
      ++acc_count_[slot];
      acc_bits_[slot] |= bit;
    }
  }
  if (mean) {
    for (std::size_t s = 0; s < acc_point_.size(); ++s) {
      float* row = acc_.data() + s * C;
      const float inv = 1.f / static_cast<float>(acc_count_[s]);
      if (lidar == nullptr) {
        for (std::size_t c = 0; c < C; ++c) row[c] *= inv;
      } else {
        const float* cl = lidar->row(acc_point_[s]);
        for (std::size_t c = 0; c < C; ++c) row[c] = (1.f - wi) * cl[c] + wi * (row[c] * inv);
      }
    }
  }

  // Eq. 3, per point in order of increasing w_det: the most confident box has the last word,
  // whatever the camera order.
  records_.clear();
  for (std::size_t k = 0; k < cameras.size(); ++k) {
    records_.insert(records_.end(), work_[k]->records.begin(), work_[k]->records.end());
  }
  std::sort(records_.begin(), records_.end(),
            [](const DetectionRecord& a, const DetectionRecord& b) {
              return std::tie(a.point, a.weight, a.camera, a.box) <
                     std::tie(b.point, b.weight, b.camera, b.box);
            });
  for (const DetectionRecord& r : records_) {
    std::int32_t slot = slot_[r.point];
    if (slot < 0) {
      slot = new_slot(r.point);
      base_row(r.point, acc_.data() + static_cast<std::size_t>(slot) * C);
    }
    fuse_detection(acc_.data() + static_cast<std::size_t>(slot) * C, C, r.label, r.weight);
    acc_bits_[slot] |= camera_source_bit(r.camera);
  }

  // Output rows, labels and source bits.
  SemanticCloud& cloud = result->cloud;
  cloud.probabilities.resize(n, C);
  cloud.labels.resize(n);
  cloud.sources.resize(n);
  const std::uint16_t lidar_bit = lidar != nullptr ? kSourceLidar : 0;
  const int unobserved = config_.unobserved_label;
  parallel_for(n, 8192, [&](std::size_t begin, std::size_t end) {
    for (std::size_t i = begin; i < end; ++i) {
      float* out = cloud.probabilities.row(i);
      const std::int32_t slot = slot_[i];
      if (slot >= 0) {
        std::copy_n(acc_.data() + static_cast<std::size_t>(slot) * C, C, out);
        cloud.sources[i] = lidar_bit | acc_bits_[slot];
      } else {
        base_row(static_cast<std::uint32_t>(i), out);
        cloud.sources[i] = lidar_bit;
      }
      cloud.labels[i] = cloud.sources[i] == 0 && unobserved >= 0 ? static_cast<Label>(unobserved)
                                                                 : argmax(out, C);
    }
  });
  std::size_t seen = 0;
  for (const std::uint16_t bits : acc_bits_) seen += bits != 0;
  result->stats.seen_by_camera = seen;
}

}  // namespace semfuse
