#include "semfuse/fusion/cloud_fusion.hpp"

#include "semfuse/core/scan_poses.hpp"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#if defined(__AVX2__)
#include <immintrin.h>
#endif

#include <algorithm>
#include <bit>
#include <chrono>
#include <cmath>
#include <limits>
#include <tuple>

#include "semfuse/core/error.hpp"
#include "semfuse/core/fork_join_edges.hpp"
#include "semfuse/core/scan_poses.hpp"
#include "semfuse/fusion/depth_cluster.hpp"
#include "semfuse/fusion/detection_weight.hpp"

namespace semfuse::fusion {

namespace {

constexpr std::uint16_t kInvalidBin = 0xFFFF;
constexpr std::size_t kMaxCameras = 14;  // sources bits 1..14 (semantic_cloud.hpp)

// The top 3×4 of T, row-major, in float.
void store_rows(const Eigen::Isometry3d& T, float* out) {
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 4; ++c) out[4 * r + c] = static_cast<float>(T.matrix()(r, c));
  }
}

/// Arg-max of a row (first maximum, as semfuse::argmax), 8 lanes at a time for C ≤ 16.
class RowArgmax {
 public:
  explicit RowArgmax(std::size_t classes) : classes_(classes) {
#if defined(__AVX2__)
    const __m256i lane = _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7);
    const auto c = static_cast<int>(classes);
    lo_ = _mm256_cmpgt_epi32(_mm256_set1_epi32(c), lane);
    hi_ = _mm256_cmpgt_epi32(_mm256_set1_epi32(c - 8), lane);
#endif
  }

  [[nodiscard]] Label operator()(const float* p) const {
#if defined(__AVX2__)
    if (classes_ <= 16) {
      const __m256 neg_inf = _mm256_set1_ps(-std::numeric_limits<float>::infinity());
      const __m256 a =
          _mm256_blendv_ps(neg_inf, _mm256_maskload_ps(p, lo_), _mm256_castsi256_ps(lo_));
      const __m256 b =
          _mm256_blendv_ps(neg_inf, _mm256_maskload_ps(p + 8, hi_), _mm256_castsi256_ps(hi_));
      __m256 m = _mm256_max_ps(a, b);
      m = _mm256_max_ps(m, _mm256_permute2f128_ps(m, m, 1));
      m = _mm256_max_ps(m, _mm256_permute_ps(m, 0b01001110));
      m = _mm256_max_ps(m, _mm256_permute_ps(m, 0b10110001));
      const auto bits =
          static_cast<unsigned>(_mm256_movemask_ps(_mm256_cmp_ps(a, m, _CMP_EQ_OQ)) |
                                (_mm256_movemask_ps(_mm256_cmp_ps(b, m, _CMP_EQ_OQ)) << 8));
      if (bits != 0) return static_cast<Label>(std::countr_zero(bits));
    }
#endif
    return argmax(p, classes_);  // C > 16, or NaN in the row
  }

 private:
  std::size_t classes_;
#if defined(__AVX2__)
  __m256i lo_, hi_;
#endif
};

constexpr std::size_t kStreamBufferFloats = 4096;

/// dst[0, count) = src[...]; the 32-byte-aligned part with non-temporal stores.
void stream_floats(float* dst, const float* src, std::size_t count) {
  std::size_t k = 0;
#if defined(__AVX2__)
  for (; k < count && (reinterpret_cast<std::uintptr_t>(dst + k) & 31) != 0; ++k) dst[k] = src[k];
  for (; k + 8 <= count; k += 8) _mm256_stream_ps(dst + k, _mm256_loadu_ps(src + k));
#endif
  for (; k < count; ++k) dst[k] = src[k];
}

/// Orders the non-temporal stores before anything that follows.
void stream_fence() {
#if defined(__AVX2__)
  _mm_sfence();
#endif
}

/// Finite, non-empty, overlapping the image (a box outside it is from another resolution or
/// camera), a taxonomy label and a score in [0, 1].
bool detection_usable(const Detection& d, std::size_t classes, const PinholeCamera& camera) {
  const Box2f& b = d.box;
  return std::isfinite(b.x0) && std::isfinite(b.y0) && std::isfinite(b.x1) && std::isfinite(b.y1) &&
         b.x1 > b.x0 && b.y1 > b.y0 && b.x1 > -0.5f && b.y1 > -0.5f &&
         b.x0 < static_cast<float>(camera.width()) - 0.5f &&
         b.y0 < static_cast<float>(camera.height()) - 0.5f && d.label < classes &&
         std::isfinite(d.score) && d.score >= 0.f && d.score <= 1.f;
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
  return T_B_C.inverse() * T_W_B.relative(t_camera, t_point) * T_B_L;  // eq. 1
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
  float T_C_R[12] = {};   ///< camera from the scan's reference frame, 3×4 row-major
  std::vector<Hit> hits;  ///< sorted by camera row after the occlusion test
  std::vector<Hit> sorted;
  std::vector<float> zbuf;
  std::vector<std::uint32_t> row_start;  ///< first hit of each camera row (height + 1)
  std::vector<std::uint32_t> cursor;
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
  ensure<InputError>(c.w_img_per_class.empty() || c.w_img_per_class.size() == num_classes,
                     "cloud fusion: w_img_per_class has {} values for {} classes",
                     c.w_img_per_class.size(), num_classes);
  for (std::size_t k = 0; k < c.w_img_per_class.size(); ++k) {
    ensure<InputError>(c.w_img_per_class[k] >= 0.f && c.w_img_per_class[k] <= 1.f,
                       "cloud fusion: the image weight of class {} must be in [0, 1], got {}", k,
                       c.w_img_per_class[k]);
  }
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
  ForkJoinEdges edges;
  edges.fork();
  arena_->arena.execute([&] {
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, n, grain),
                      [&](const tbb::blocked_range<std::size_t>& r) {
                        edges.enter();
                        f(r.begin(), r.end());
                        edges.leave();
                      });
  });
  edges.join();
}

CloudFusionResult CloudFusion::fuse(const PointCloud& points_L,
                                    const ClassProbabilities* lidar_probabilities,
                                    const Trajectory& T_W_B, const Pose& T_B_L,
                                    std::span<const CameraObservation> cameras) {
  CloudFusionResult result;
  fuse_into(points_L, lidar_probabilities, T_W_B, T_B_L, cameras, &result);
  return result;
}

void CloudFusion::check_arguments(const PointCloud& points_L,
                                  const ClassProbabilities* lidar_probabilities,
                                  const Trajectory& T_W_B,
                                  std::span<const CameraObservation> cameras,
                                  const CloudFusionResult* result) const {
  // Anything wrong here makes the whole call meaningless.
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
}

void CloudFusion::fuse_into(const PointCloud& points_L,
                            const ClassProbabilities* lidar_probabilities, const Trajectory& T_W_B,
                            const Pose& T_B_L, std::span<const CameraObservation> cameras,
                            CloudFusionResult* result) {
  check_arguments(points_L, lidar_probabilities, T_W_B, cameras, result);
  run(points_L, lidar_probabilities, T_W_B, T_B_L, cameras, /*in_place=*/false, result);
}

void CloudFusion::fuse_in_place(PointCloud&& points_L, ClassProbabilities&& lidar_probabilities,
                                const Trajectory& T_W_B, const Pose& T_B_L,
                                std::span<const CameraObservation> cameras,
                                CloudFusionResult* result) {
  check_arguments(points_L, &lidar_probabilities, T_W_B, cameras, result);
  result->cloud.points = std::move(points_L);
  result->cloud.probabilities = std::move(lidar_probabilities);
  run(result->cloud.points, &result->cloud.probabilities, T_W_B, T_B_L, cameras,
      /*in_place=*/true, result);
  result->stats.timings.copy_ms = 0;
}

void CloudFusion::run(const PointCloud& points_L, const ClassProbabilities* lidar_probabilities,
                      const Trajectory& T_W_B, const Pose& T_B_L,
                      std::span<const CameraObservation> cameras, bool in_place,
                      CloudFusionResult* result) {
  CloudFusionStats& stats = result->stats;
  stats.points = points_L.size();
  stats.skipped_non_finite = stats.skipped_out_of_range = stats.skipped_out_of_trajectory = 0;
  stats.seen_by_camera = 0;

  using Clock = std::chrono::steady_clock;
  const auto ms_since = [](Clock::time_point t) {
    return std::chrono::duration<double, std::milli>(Clock::now() - t).count();
  };
  auto t = Clock::now();

  // 1. Valid points, capture-time bins, one pose per bin, points into the reference frame
  //    (eq. 1, the scan's half).
  prepare_points(points_L, T_W_B, T_B_L, &stats);
  stats.timings.prepare_ms = ms_since(t);
  t = Clock::now();

  // 2. Per camera: project (eq. 1), occlusion test, bilinear sampling, foreground selection.
  //    Copying the points into the result is one more task (it overlaps with threads > 1).
  while (work_.size() < cameras.size()) work_.push_back(std::make_unique<CameraWork>());
  double copy_ms = 0;
  const std::size_t tasks = cameras.size() + (in_place ? 0 : 1);
  parallel_for(tasks, 1, [&](std::size_t begin, std::size_t end) {
    for (std::size_t k = begin; k < end; ++k) {
      if (k < cameras.size()) {
        process_camera(k, cameras[k], points_L, T_W_B, T_B_L);
      } else {
        const auto t_copy = Clock::now();
        result->cloud.points = points_L;
        copy_ms = ms_since(t_copy);
      }
    }
  });
  stats.timings.cameras_ms = ms_since(t);  // includes the copy
  stats.timings.copy_ms = copy_ms;
  t = Clock::now();

  // 3. Eq. 2 (image probabilities), eq. 3 (detections), labels and source bits.
  combine(lidar_probabilities, cameras, in_place, result);
  stats.timings.combine_ms = ms_since(t);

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
  std::uint16_t* bin_of = point_bin_.data();
  const float *px = points_L.x.data(), *py = points_L.y.data(), *pz = points_L.z.data();
  const std::int32_t* pt = has_time ? points_L.time_offset_ns.data() : nullptr;

  // Time span of the scan (all points: one cheap vectorised pass).
  std::int32_t t_min = 0, t_max = 0;
  if (pt != nullptr && n > 0) {
    t_min = t_max = pt[0];
    for (std::size_t i = 1; i < n; ++i) {
      t_min = std::min(t_min, pt[i]);
      t_max = std::max(t_max, pt[i]);
    }
  }
  const bool timed = pt != nullptr && t_max > t_min;
  const TimeBins time_bins = timed ? TimeBins::over_range(t_min, t_max, config_.time_bins_per_scan)
                                   : TimeBins::over_range(0, 0, 1);
  bins_ = time_bins.bins();

  // Validity (finite, in range), time bin, count and time sum per bin. Chunks run in parallel
  // with their own counters.
  const std::size_t chunks =
      arena_ ? std::clamp<std::size_t>(n / 32768, 1, static_cast<std::size_t>(config_.threads)) : 1;
  const auto nb = static_cast<std::size_t>(bins_);
  chunk_count_.assign(chunks * nb, 0);
  chunk_time_sum_.assign(chunks * nb, 0);
  chunk_skipped_.assign(2 * chunks, 0);
  parallel_for(chunks, 1, [&](std::size_t c0, std::size_t c1) {
    for (std::size_t ch = c0; ch < c1; ++ch) {
      std::uint32_t* count = chunk_count_.data() + ch * nb;
      std::int64_t* sum = chunk_time_sum_.data() + ch * nb;
      std::size_t non_finite = 0, out_of_range = 0;
      for (std::size_t i = n * ch / chunks, end = n * (ch + 1) / chunks; i < end; ++i) {
        const float r2 = px[i] * px[i] + py[i] * py[i] + pz[i] * pz[i];
        const bool finite = std::isfinite(r2);
        if (!finite || r2 < min_r2 || r2 > max_r2) {
          bin_of[i] = kInvalidBin;
          non_finite += !finite;
          out_of_range += finite;
          continue;
        }
        const std::int32_t t = pt != nullptr ? pt[i] : 0;
        const int b = timed ? time_bins.of(t) : 0;
        bin_of[i] = static_cast<std::uint16_t>(b);
        ++count[b];
        sum[b] += t;
      }
      chunk_skipped_[2 * ch] = non_finite;
      chunk_skipped_[2 * ch + 1] = out_of_range;
    }
  });
  bin_count_.assign(chunk_count_.begin(), chunk_count_.begin() + static_cast<std::ptrdiff_t>(nb));
  bin_time_sum_.assign(chunk_time_sum_.begin(),
                       chunk_time_sum_.begin() + static_cast<std::ptrdiff_t>(nb));
  stats->skipped_non_finite = chunk_skipped_[0];
  stats->skipped_out_of_range = chunk_skipped_[1];
  for (std::size_t ch = 1; ch < chunks; ++ch) {
    for (std::size_t b = 0; b < nb; ++b) {
      bin_count_[b] += chunk_count_[ch * nb + b];
      bin_time_sum_[b] += chunk_time_sum_[ch * nb + b];
    }
    stats->skipped_non_finite += chunk_skipped_[2 * ch];
    stats->skipped_out_of_range += chunk_skipped_[2 * ch + 1];
  }

  bin_poses(points_L, T_W_B, T_B_L, time_bins, stats);
  points_to_reference(points_L);
}

void CloudFusion::bin_poses(const PointCloud& points_L, const Trajectory& T_W_B, const Pose& T_B_L,
                            const TimeBins& time_bins, CloudFusionStats* stats) {
  const std::size_t n = points_L.size();
  std::uint16_t* bin_of = point_bin_.data();
  // Mean capture time and pose T_W_L of each bin (eq. 1, the scan's half: the one deskew).
  const bool need_poses = config_.motion_compensation || config_.ground_test;
  scan_poses_.compute_from_counts(points_L.stamp, time_bins, ScanPoses::BinTime::kMean, bin_count_,
                                  bin_time_sum_, T_W_B, need_poses);
  bin_stamp_.resize(static_cast<std::size_t>(bins_));
  bin_valid_.resize(static_cast<std::size_t>(bins_));
  bin_T_W_L_.resize(static_cast<std::size_t>(bins_));
  const Eigen::Isometry3d iso_B_L = T_B_L.isometry();
  std::size_t out_of_trajectory = 0;
  for (int b = 0; b < bins_; ++b) {
    const std::uint32_t count = bin_count_[b];
    bin_stamp_[b] = scan_poses_.stamp(b);
    bin_valid_[b] = 1;
    bin_T_W_L_[b] = iso_B_L;
    if (count == 0 || !need_poses) continue;
    if (const auto& T = scan_poses_.T_W_B(b)) {
      bin_T_W_L_[b] = T->isometry() * iso_B_L;
    } else if (config_.motion_compensation) {
      bin_valid_[b] = 0;
      out_of_trajectory += count;
    }
  }
  stats->skipped_out_of_trajectory = out_of_trajectory;
  if (out_of_trajectory > 0) {
    for (std::size_t i = 0; i < n; ++i) {
      if (bin_of[i] != kInvalidBin && !bin_valid_[bin_of[i]]) bin_of[i] = kInvalidBin;
    }
  }
}

void CloudFusion::points_to_reference(const PointCloud& points_L) {
  // Motion compensation, scan side: every point into one reference frame R = L(t_first valid
  // bin) with its bin's T_R_L = T_W_R⁻¹ · T_W_L(ts). Each camera then needs one transform
  // T_C_R (process_camera), so its loop runs 8 points at a time.
  const std::size_t n = points_L.size();
  const std::uint16_t* bin_of = point_bin_.data();
  const float *px = points_L.x.data(), *py = points_L.y.data(), *pz = points_L.z.data();
  int ref = 0;
  while (ref + 1 < bins_ && !(bin_valid_[ref] && bin_count_[ref] > 0)) ++ref;
  T_W_R_ = config_.motion_compensation ? bin_T_W_L_[ref] : Eigen::Isometry3d::Identity();
  bin_T_R_L_.resize(static_cast<std::size_t>(bins_) * 12);
  const Eigen::Isometry3d T_R_W = T_W_R_.inverse();
  for (int b = 0; b < bins_; ++b) {
    // Eq. 1, the scan's half: T_R_L(ts) = T_W_R⁻¹ · T_W_B(ts) · T_B_L.
    store_rows(config_.motion_compensation ? Eigen::Isometry3d(T_R_W * bin_T_W_L_[b])
                                           : Eigen::Isometry3d::Identity(),
               bin_T_R_L_.data() + 12 * b);
  }
  rx_.resize(n);
  ry_.resize(n);
  rz_.resize(n);
  const float nan = std::numeric_limits<float>::quiet_NaN();
  const float* T = bin_T_R_L_.data();
  float *qx = rx_.data(), *qy = ry_.data(), *qz = rz_.data();
  parallel_for(n, 16384, [&](std::size_t begin, std::size_t end) {
    for (std::size_t i = begin; i < end; ++i) {
      const std::uint16_t b = bin_of[i];
      if (b == kInvalidBin) {
        qx[i] = qy[i] = qz[i] = nan;
        continue;
      }
      const float* M = T + 12 * b;
      const float x = px[i], y = py[i], z = pz[i];
      // Eq. 1 (scan half): p_R = T_R_L(ts) · p_L.
      qx[i] = M[0] * x + M[1] * y + M[2] * z + M[3];
      qy[i] = M[4] * x + M[5] * y + M[6] * z + M[7];
      qz[i] = M[8] * x + M[9] * y + M[10] * z + M[11];
    }
  });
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
  // Input checks: a bad camera is skipped, the others go on.
  w.stats.skipped = check_camera(w, cam, T_W_B);
  if (w.stats.skipped != CameraSkip::kNone) return;
  const ProbabilityImage* image = cam.probabilities;
  const CompactProbabilityImage* compact = image == nullptr ? cam.compact_probabilities : nullptr;
  camera_from_reference(w, cam, T_W_B, T_B_L);
  project_camera(w, cam, image == nullptr && compact == nullptr);
  w.stats.in_view = w.hits.size();
  if (config_.occlusion) apply_occlusion(w, cam);
  sort_hits_by_row(w, cam.camera.height());
  if (image != nullptr) sample_camera(w, *image, cam.camera);
  if (compact != nullptr) sample_camera(w, *compact, cam.camera);
  if (!w.boxes.empty()) select_detections(w, k, cam, points_L);
}

CameraSkip CloudFusion::check_camera(CameraWork& w, const CameraObservation& cam,
                                     const Trajectory& T_W_B) {
  // Usable input, and the usable boxes into w.boxes (the others are counted as rejected).
  if (cam.camera.width() <= 0 || cam.camera.height() <= 0) return CameraSkip::kBadCamera;
  const ProbabilityImage* image = cam.probabilities;
  if (image != nullptr) {
    if (image->classes() != classes_) return CameraSkip::kWrongClassCount;
    if (image->width() <= 0 || image->height() <= 0 ||
        image->storage().size() != image->pixels() * image->classes()) {
      return CameraSkip::kBadProbabilityImage;
    }
    if (config_.validate_probabilities &&
        !check_probabilities(image->data(), image->pixels(), image->classes()).ok()) {
      return CameraSkip::kBadProbabilityImage;
    }
  }
  if (config_.fuse_detections && cam.detections != nullptr) {
    const std::vector<Detection>& dets = *cam.detections;
    for (std::size_t d = 0; d < dets.size(); ++d) {
      if (detection_usable(dets[d], classes_, cam.camera)) {
        w.boxes.push_back(static_cast<std::uint32_t>(d));
      } else {
        ++w.stats.detections_rejected;
      }
    }
  }
  const CompactProbabilityImage* compact = image == nullptr ? cam.compact_probabilities : nullptr;
  if (compact != nullptr) {
    if (compact->classes() != classes_) return CameraSkip::kWrongClassCount;
    if (compact->width() <= 0 || compact->height() <= 0 || compact->stride() < classes_ ||
        compact->storage().size() != compact->pixels() * compact->stride()) {
      return CameraSkip::kBadProbabilityImage;
    }
  }
  if (image == nullptr && compact == nullptr && w.boxes.empty()) return CameraSkip::kNoInput;
  if (config_.motion_compensation && !T_W_B.covers(cam.stamp)) {
    return CameraSkip::kStampOutsideTrajectory;
  }
  return CameraSkip::kNone;
}

void CloudFusion::camera_from_reference(CameraWork& w, const CameraObservation& cam,
                                        const Trajectory& T_W_B, const Pose& T_B_L) const {
  // Eq. 1: T_C_L(ts) = T_C_W(tc) · T_W_L(ts) = T_C_B · T_B(tc)_B(ts) · T_B_L. The points are
  // already in R = L(t_ref) with T_R_L(ts) per time bin (prepare_points); this is T_C_R.
  if (config_.motion_compensation) {
    const Eigen::Isometry3d T_C_W = (T_W_B.at(cam.stamp) * cam.T_B_C).inverse().isometry();
    store_rows(T_C_W * T_W_R_, w.T_C_R);
  } else {
    store_rows((cam.T_B_C.inverse() * T_B_L).isometry(), w.T_C_R);
  }
}

/// Pixel rectangle [x0, x1) × [y0, y1) that a camera's hits must fall in.
struct CloudFusion::Region {
  float x0 = -1e30f, y0 = -1e30f, x1 = 1e30f, y1 = 1e30f;
};

void CloudFusion::project_camera(CameraWork& w, const CameraObservation& cam, bool boxes_only) {
  update_image_bounds(w, cam.camera);
  project_points(w, cam.camera, boxes_only ? box_region(w, cam) : Region{});
}

void CloudFusion::update_image_bounds(CameraWork& w, const PinholeCamera& camera) {
  // Normalised-plane bounds of the image with a margin: cheap rejection before distortion.
  if (!w.bounds_set || !(w.bounds_camera == camera)) {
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
}

CloudFusion::Region CloudFusion::box_region(const CameraWork& w,
                                            const CameraObservation& cam) const {
  // A camera with boxes only needs the points in (the occlusion cells of) its boxes.
  float rx0 = 1e30f, ry0 = 1e30f, rx1 = -1e30f, ry1 = -1e30f;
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
  return {rx0, ry0, rx1, ry1};
}

void CloudFusion::project_points(CameraWork& w, const PinholeCamera& camera, const Region& region) {
  // Eq. 1, the camera's half: p_C = T_C_R · p_R, then the pinhole projection.
  const float rx0 = region.x0, ry0 = region.y0, rx1 = region.x1, ry1 = region.y1;
  const float min_depth = config_.min_depth_m;
  const std::size_t n = point_bin_.size();
  const float *px = rx_.data(), *py = ry_.data(), *pz = rz_.data();
  const float* M = w.T_C_R;
  // Full projection of a point that passed the frustum test on the normalised plane.
  const auto project = [&](std::size_t i, float xc, float yc, float zc) {
    Eigen::Vector2f uv;
    if (!camera.project(Eigen::Vector3f(xc, yc, zc), &uv, min_depth)) return;
    if (!camera.in_image(uv)) return;
    if (uv.x() < rx0 || uv.x() >= rx1 || uv.y() < ry0 || uv.y() >= ry1) return;
    w.hits.push_back({uv.x(), uv.y(), zc, static_cast<std::uint32_t>(i), point_bin_[i], 0});
  };
  // Frustum test without division: z > min_depth and xn_min·z ≤ x ≤ xn_max·z (same for y).
  // Skipped points are NaN in rx_/ry_/rz_ and fail every comparison.
  std::size_t i = 0;
#if defined(__AVX2__)
  {
    const __m256 r00 = _mm256_set1_ps(M[0]), r01 = _mm256_set1_ps(M[1]), r02 = _mm256_set1_ps(M[2]),
                 t0 = _mm256_set1_ps(M[3]);
    const __m256 r10 = _mm256_set1_ps(M[4]), r11 = _mm256_set1_ps(M[5]), r12 = _mm256_set1_ps(M[6]),
                 t1 = _mm256_set1_ps(M[7]);
    const __m256 r20 = _mm256_set1_ps(M[8]), r21 = _mm256_set1_ps(M[9]),
                 r22 = _mm256_set1_ps(M[10]), t2 = _mm256_set1_ps(M[11]);
    const __m256 zmin = _mm256_set1_ps(min_depth);
    const __m256 x0 = _mm256_set1_ps(w.xn_min), x1 = _mm256_set1_ps(w.xn_max);
    const __m256 y0 = _mm256_set1_ps(w.yn_min), y1 = _mm256_set1_ps(w.yn_max);
    alignas(32) float xs[8], ys[8], zs[8];
    for (; i + 8 <= n; i += 8) {
      const __m256 x = _mm256_loadu_ps(px + i), y = _mm256_loadu_ps(py + i),
                   z = _mm256_loadu_ps(pz + i);
      const __m256 zc =
          _mm256_fmadd_ps(r20, x, _mm256_fmadd_ps(r21, y, _mm256_fmadd_ps(r22, z, t2)));
      __m256 m = _mm256_cmp_ps(zc, zmin, _CMP_GT_OQ);
      if (_mm256_movemask_ps(m) == 0) continue;
      const __m256 xc =
          _mm256_fmadd_ps(r00, x, _mm256_fmadd_ps(r01, y, _mm256_fmadd_ps(r02, z, t0)));
      const __m256 yc =
          _mm256_fmadd_ps(r10, x, _mm256_fmadd_ps(r11, y, _mm256_fmadd_ps(r12, z, t1)));
      m = _mm256_and_ps(m, _mm256_cmp_ps(xc, _mm256_mul_ps(x0, zc), _CMP_GE_OQ));
      m = _mm256_and_ps(m, _mm256_cmp_ps(xc, _mm256_mul_ps(x1, zc), _CMP_LE_OQ));
      m = _mm256_and_ps(m, _mm256_cmp_ps(yc, _mm256_mul_ps(y0, zc), _CMP_GE_OQ));
      m = _mm256_and_ps(m, _mm256_cmp_ps(yc, _mm256_mul_ps(y1, zc), _CMP_LE_OQ));
      auto bits = static_cast<unsigned>(_mm256_movemask_ps(m));
      if (bits == 0) continue;
      _mm256_store_ps(xs, xc);
      _mm256_store_ps(ys, yc);
      _mm256_store_ps(zs, zc);
      for (; bits != 0; bits &= bits - 1) {
        const int j = std::countr_zero(bits);
        project(i + j, xs[j], ys[j], zs[j]);
      }
    }
  }
#endif
  for (; i < n; ++i) {
    const float x = px[i], y = py[i], z = pz[i];
    const float zc = M[8] * x + M[9] * y + M[10] * z + M[11];  // eq. 1: p_C = T_C_R · p_R
    if (!(zc > min_depth)) continue;
    const float xc = M[0] * x + M[1] * y + M[2] * z + M[3];
    const float yc = M[4] * x + M[5] * y + M[6] * z + M[7];
    if (xc >= w.xn_min * zc && xc <= w.xn_max * zc && yc >= w.yn_min * zc && yc <= w.yn_max * zc) {
      project(i, xc, yc, zc);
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

void CloudFusion::sort_hits_by_row(CameraWork& w, int height) {
  // Counting sort by camera row: the probability lookups then stream through the image top to
  // bottom instead of jumping between rows (the image is far larger than the caches), and a
  // box finds its points in a contiguous range of rows.
  w.row_start.assign(static_cast<std::size_t>(height) + 1, 0);
  const auto row_of = [height](const Hit& h) {
    return std::clamp(static_cast<int>(h.v + 0.5f), 0, height - 1);
  };
  for (const Hit& h : w.hits) ++w.row_start[row_of(h) + 1];
  for (int r = 0; r < height; ++r) w.row_start[r + 1] += w.row_start[r];
  w.sorted.resize(w.hits.size());
  w.cursor.assign(w.row_start.begin(), w.row_start.end() - 1);
  for (const Hit& h : w.hits) w.sorted[w.cursor[row_of(h)]++] = h;
  w.hits.swap(w.sorted);
}

namespace {

/// Bilinear sampling of the visible hits (sorted by row) in an interleaved image whose pixel
/// (u, v) starts at data + v·row_stride + u·pixel_stride; `tap(out, w00, p00, ...)` combines.
template <typename T, typename Hit, typename Tap>
std::size_t sample_bilinear(const std::vector<Hit>& hits, const T* data, int W, int H,
                            std::size_t pixel_stride, const PinholeCamera& camera,
                            std::size_t classes, float* samples, std::uint32_t* sample_point,
                            Tap&& tap) {
  // Pixel centres at integers in both images: u' + ½ = s·(u + ½) (PinholeCamera::scaled).
  const float su = static_cast<float>(W) / camera.width();
  const float sv = static_cast<float>(H) / camera.height();
  const float u_max = static_cast<float>(W - 1), v_max = static_cast<float>(H - 1);
  const auto image_pixel = [&](const Hit& h) {
    return std::pair{std::clamp((h.u + 0.5f) * su - 0.5f, 0.f, u_max),
                     std::clamp((h.v + 0.5f) * sv - 0.5f, 0.f, v_max)};
  };
  const std::size_t row_stride = static_cast<std::size_t>(W) * pixel_stride;
  const std::size_t pixel_bytes = pixel_stride * sizeof(T);
  constexpr std::size_t kAhead = 16;  // prefetch distance in hits (≈ a DRAM latency of work)
  const std::size_t n_hits = hits.size();
  std::size_t s = 0;
  for (std::size_t i = 0; i < n_hits; ++i) {
    if (i + kAhead < n_hits) {
      const auto [ua, va] = image_pixel(hits[i + kAhead]);
      const auto* pa =
          reinterpret_cast<const char*>(data + static_cast<std::size_t>(va) * row_stride +
                                        static_cast<std::size_t>(ua) * pixel_stride);
      __builtin_prefetch(pa);
      __builtin_prefetch(pa + 2 * pixel_bytes - 1);
      if (static_cast<int>(va) + 1 < H) {
        __builtin_prefetch(pa + row_stride * sizeof(T));
        __builtin_prefetch(pa + row_stride * sizeof(T) + 2 * pixel_bytes - 1);
      }
    }
    const Hit& h = hits[i];
    if (h.occluded) continue;
    const auto [up, vp] = image_pixel(h);
    const int u0 = static_cast<int>(up), v0 = static_cast<int>(vp);
    const float fu = up - static_cast<float>(u0), fv = vp - static_cast<float>(v0);
    const std::size_t du = u0 + 1 < W ? pixel_stride : 0;
    const std::size_t dv = v0 + 1 < H ? row_stride : 0;
    const T* p00 = data + static_cast<std::size_t>(v0) * row_stride +
                   static_cast<std::size_t>(u0) * pixel_stride;
    tap(samples + s * classes, (1.f - fu) * (1.f - fv), p00, fu * (1.f - fv), p00 + du,
        (1.f - fu) * fv, p00 + dv, fu * fv, p00 + dv + du);
    sample_point[s++] = h.point;
  }
  return s;
}

}  // namespace

void CloudFusion::sample_camera(CameraWork& w, const ProbabilityImage& image,
                                const PinholeCamera& camera) {
  const std::size_t C = classes_;
  const std::size_t visible = w.hits.size() - w.stats.occluded;
  w.sample_point.resize(visible);
  w.samples.resize(visible * C);
  // Bilinear interpolation of the class probabilities at the sub-pixel location.
  w.stats.sampled =
      sample_bilinear(w.hits, image.data(), image.width(), image.height(), C, camera, C,
                      w.samples.data(), w.sample_point.data(),
                      [C](float* out, float w00, const float* p00, float w01, const float* p01,
                          float w10, const float* p10, float w11, const float* p11) {
                        for (std::size_t c = 0; c < C; ++c) {
                          out[c] = w00 * p00[c] + w01 * p01[c] + w10 * p10[c] + w11 * p11[c];
                        }
                      });
}

void CloudFusion::sample_camera(CameraWork& w, const CompactProbabilityImage& image,
                                const PinholeCamera& camera) {
  const std::size_t C = classes_;
  const std::size_t visible = w.hits.size() - w.stats.occluded;
  w.sample_point.resize(visible);
  w.samples.resize(visible * C);
  // As above on the 8-bit values; the row is renormalised (the quantisation leaves its sum
  // within C/510 of 1).
  w.stats.sampled = sample_bilinear(
      w.hits, image.storage().data(), image.width(), image.height(), image.stride(), camera, C,
      w.samples.data(), w.sample_point.data(),
      [C](float* out, float w00, const std::uint8_t* p00, float w01, const std::uint8_t* p01,
          float w10, const std::uint8_t* p10, float w11, const std::uint8_t* p11) {
        float sum = 0.f;
        for (std::size_t c = 0; c < C; ++c) {
          out[c] = w00 * static_cast<float>(p00[c]) + w01 * static_cast<float>(p01[c]) +
                   w10 * static_cast<float>(p10[c]) + w11 * static_cast<float>(p11[c]);
          sum += out[c];
        }
        const float inv = sum > 0.f ? 1.f / sum : 0.f;
        for (std::size_t c = 0; c < C; ++c) {
          out[c] = sum > 0.f ? out[c] * inv : 1.f / static_cast<float>(C);
        }
      });
}

void CloudFusion::select_detections(CameraWork& w, std::size_t k, const CameraObservation& cam,
                                    const PointCloud& points_L) {
  const std::vector<Detection>& dets = *cam.detections;
  for (const std::uint32_t d : w.boxes) {
    const Detection& det = dets[d];
    // The box's visible points, by camera-frame depth.
    w.box_hits.clear();
    const int height = static_cast<int>(w.row_start.size()) - 1;
    const int r0 = std::clamp(static_cast<int>(std::floor(det.box.y0 + 0.5f)), 0, height - 1);
    const int r1 = std::clamp(static_cast<int>(std::floor(det.box.y1 + 0.5f)), 0, height - 1);
    for (std::size_t i = w.row_start[r0]; i < w.row_start[r1 + 1]; ++i) {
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
      const float weight = detection_weight(det, h.u, h.v);  // w_det of eq. 3
      if (!(weight > 0.f)) continue;
      w.records.push_back({h.point, weight, static_cast<std::uint16_t>(k),
                           static_cast<std::uint16_t>(d), det.label});
    }
  }
  w.stats.detection_points = w.records.size();
}

void CloudFusion::combine(const ClassProbabilities* lidar,
                          std::span<const CameraObservation> cameras, bool in_place,
                          CloudFusionResult* result) {
  reset_slots();
  fuse_camera_rows(lidar, cameras);        // eq. 2
  fuse_detection_records(lidar, cameras);  // eq. 3
  if (in_place) {
    write_rows_in_place(lidar, result);
  } else {
    write_rows(lidar, result);
  }
  std::size_t seen = 0;
  for (const std::uint16_t bits : acc_bits_) seen += bits != 0;
  result->stats.seen_by_camera = seen;
}

void CloudFusion::reset_slots() {
  // slot_ is −1 everywhere but at the points of the previous call: reset only those.
  for (const std::uint32_t p : acc_point_) {
    if (p < slot_.size()) slot_[p] = -1;
  }
  slot_.resize(point_bin_.size(), -1);
  acc_count_.clear();
  acc_bits_.clear();
  acc_point_.clear();
}

std::int32_t CloudFusion::new_slot(std::uint32_t p) {
  const std::size_t C = classes_;
  const auto s = static_cast<std::int32_t>(acc_point_.size());
  slot_[p] = s;
  acc_point_.push_back(p);
  acc_count_.push_back(0);
  acc_bits_.push_back(0);
  // Rows are overwritten before use: grow (zeroing) only past the high-water mark.
  if (acc_.size() < (acc_point_.size()) * C) acc_.resize(acc_point_.size() * C);
  return s;
}

namespace {

/// Eq. 2 into `out` (which may be `lidar` or `image`): linear, or its log-linear variant
/// c ∝ c_lidar^(1 − w)·c_img^w (probabilities floored at 1e-6 so that one zero does not veto a
/// class outright, then normalised). With per-class weights (w_class, else w for every class)
/// the linear rows no longer sum to 1 and are normalised too.
void pool_rows(const float* lidar, const float* image, float w, const float* w_class,
               Pooling pooling, std::size_t C, float* out) {
  if (pooling == Pooling::kLinear && w_class == nullptr) {
    for (std::size_t c = 0; c < C; ++c) out[c] = (1.f - w) * lidar[c] + w * image[c];
    return;
  }
  constexpr float kFloor = 1e-6f;
  float sum = 0.f;
  for (std::size_t c = 0; c < C; ++c) {
    const float wc = w_class != nullptr ? w_class[c] : w;
    out[c] = pooling == Pooling::kLinear
                 ? (1.f - wc) * lidar[c] + wc * image[c]
                 : std::exp((1.f - wc) * std::log(std::max(lidar[c], kFloor)) +
                            wc * std::log(std::max(image[c], kFloor)));
    sum += out[c];
  }
  const float inv = 1.f / sum;
  for (std::size_t c = 0; c < C; ++c) out[c] *= inv;
}

}  // namespace

void CloudFusion::fuse_camera_rows(const ClassProbabilities* lidar,
                                   std::span<const CameraObservation> cameras) {
  // Eq. 2: c_fused = (1 − w_img)·c_lidar + w_img·c_img (or log-linear: pool_rows).
  const std::size_t C = classes_;
  const float wi = config_.w_img;
  const float* w_class = config_.w_img_per_class.empty() ? nullptr : config_.w_img_per_class.data();
  const Pooling pooling = config_.pooling;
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
      if (mean && fresh) {
        for (std::size_t c = 0; c < C; ++c) row[c] = c_img[c];
      } else if (mean) {
        for (std::size_t c = 0; c < C; ++c) row[c] += c_img[c];
      } else if (fresh && lidar == nullptr) {
        std::copy_n(c_img, C, row);
      } else {
        const float* prev = fresh ? lidar->row(p) : row;
        pool_rows(prev, c_img, wi, w_class, pooling, C, row);  // eq. 2
      }
      ++acc_count_[slot];
      acc_bits_[slot] |= bit;
    }
  }
  if (mean) {
    for (std::size_t s = 0; s < acc_point_.size(); ++s) {
      float* row = acc_.data() + s * C;
      const float inv = 1.f / static_cast<float>(acc_count_[s]);
      for (std::size_t c = 0; c < C; ++c) row[c] *= inv;  // mean over the cameras
      if (lidar != nullptr)
        pool_rows(lidar->row(acc_point_[s]), row, wi, w_class, pooling, C, row);  // eq. 2
    }
  }
}

void CloudFusion::fuse_detection_records(const ClassProbabilities* lidar,
                                         std::span<const CameraObservation> cameras) {
  // Eq. 3, per point in order of increasing w_det: the most confident box has the last word,
  // whatever the camera order.
  // Records are bucketed by slot (counting sort), then each point's few records ordered.
  const std::size_t C = classes_;
  const float uniform = 1.f / static_cast<float>(C);
  const auto base_row = [&](std::uint32_t p, float* row) {
    if (lidar != nullptr) {
      std::copy_n(lidar->row(p), C, row);
    } else {
      std::fill_n(row, C, uniform);
    }
  };
  const auto before = [](const DetectionRecord& a, const DetectionRecord& b) {
    return std::tie(a.weight, a.camera, a.box) < std::tie(b.weight, b.camera, b.box);
  };
  std::size_t total = 0;
  for (std::size_t k = 0; k < cameras.size(); ++k) {
    for (const DetectionRecord& r : work_[k]->records) {
      if (slot_[r.point] < 0) {
        const std::int32_t slot = new_slot(r.point);
        base_row(r.point, acc_.data() + static_cast<std::size_t>(slot) * C);
      }
    }
    total += work_[k]->records.size();
  }
  record_start_.assign(acc_point_.size() + 1, 0);
  for (std::size_t k = 0; k < cameras.size(); ++k) {
    for (const DetectionRecord& r : work_[k]->records) ++record_start_[slot_[r.point] + 1];
  }
  for (std::size_t s = 0; s < acc_point_.size(); ++s) record_start_[s + 1] += record_start_[s];
  records_.resize(total);
  record_cursor_.assign(record_start_.begin(), record_start_.end() - 1);
  for (std::size_t k = 0; k < cameras.size(); ++k) {
    for (const DetectionRecord& r : work_[k]->records)
      records_[record_cursor_[slot_[r.point]]++] = r;
  }
  for (std::size_t s = 0; s < acc_point_.size(); ++s) {
    const auto first = records_.begin() + record_start_[s],
               last = records_.begin() + record_start_[s + 1];
    if (last - first > 1) std::sort(first, last, before);
    float* row = acc_.data() + s * C;
    for (auto r = first; r != last; ++r) {
      // Eq. 3: c_fused_det = (1 − w_det)·c_fused + w_det·c_det.
      fuse_detection(row, C, r->label, r->weight);
      acc_bits_[s] |= camera_source_bit(r->camera);
    }
  }
}

void CloudFusion::write_rows_in_place(const ClassProbabilities* lidar, CloudFusionResult* result) {
  // The rows are the LiDAR rows already: rewrite the fused ones, label all.
  const std::size_t n = point_bin_.size();
  const std::size_t C = classes_;
  SemanticCloud& cloud = result->cloud;
  cloud.labels.resize(n);
  cloud.sources.resize(n);
  const std::uint16_t lidar_bit = lidar != nullptr ? kSourceLidar : 0;
  const RowArgmax row_argmax(C);
  parallel_for(n, 8192, [&](std::size_t begin, std::size_t end) {
    for (std::size_t i = begin; i < end; ++i) {
      float* row = cloud.probabilities.row(i);
      const std::int32_t slot = slot_[i];
      std::uint16_t bits = lidar_bit;
      Label label = 0;
      if (slot >= 0) {
        const float* src = acc_.data() + static_cast<std::size_t>(slot) * C;
        for (std::size_t c = 0; c < C; ++c) row[c] = src[c];
        label = row_argmax(src);
        bits |= acc_bits_[slot];
      } else {
        label = row_argmax(row);
      }
      cloud.sources[i] = bits;
      cloud.labels[i] = label;
    }
  });
}

void CloudFusion::write_rows(const ClassProbabilities* lidar, CloudFusionResult* result) {
  // Output rows, labels and source bits. Rows are assembled in a small buffer and streamed out
  // with non-temporal stores: the output (N×C floats) is much larger than the caches, and this
  // saves reading it in before writing.
  const std::size_t n = point_bin_.size();
  const std::size_t C = classes_;
  const float uniform = 1.f / static_cast<float>(C);
  SemanticCloud& cloud = result->cloud;
  cloud.probabilities.resize(n, C);
  cloud.labels.resize(n);
  cloud.sources.resize(n);
  const std::uint16_t lidar_bit = lidar != nullptr ? kSourceLidar : 0;
  const int unobserved = config_.unobserved_label;
  const RowArgmax row_argmax(C);
  const float* lidar_data = lidar != nullptr ? lidar->data() : nullptr;
  const std::size_t block_rows = std::max<std::size_t>(1, kStreamBufferFloats / C);
  parallel_for(n, 8192, [&](std::size_t begin, std::size_t end) {
    float buffer[kStreamBufferFloats];
    for (std::size_t b0 = begin; b0 < end; b0 += block_rows) {
      const std::size_t b1 = std::min(end, b0 + block_rows);
      float* out = buffer;
      for (std::size_t i = b0; i < b1; ++i, out += C) {
        const std::int32_t slot = slot_[i];
        const float* src = slot >= 0 ? acc_.data() + static_cast<std::size_t>(slot) * C
                                     : (lidar_data != nullptr ? lidar_data + i * C : nullptr);
        std::uint16_t bits = lidar_bit;
        Label label = 0;  // arg-max of a uniform row
        if (src != nullptr) {
          for (std::size_t c = 0; c < C; ++c) out[c] = src[c];
          label = row_argmax(src);  // from the source: loading just-stored values would stall
        } else {
          for (std::size_t c = 0; c < C; ++c) out[c] = uniform;
        }
        if (slot >= 0) bits |= acc_bits_[slot];
        cloud.sources[i] = bits;
        cloud.labels[i] = bits == 0 && unobserved >= 0 ? static_cast<Label>(unobserved) : label;
      }
      stream_floats(cloud.probabilities.row(b0), buffer, (b1 - b0) * C);
    }
    stream_fence();
  });
}

}  // namespace semfuse::fusion
