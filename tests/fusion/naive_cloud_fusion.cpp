#include "naive_cloud_fusion.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <tuple>
#include <vector>

namespace semfuse::fusion::testing {

namespace {

struct NaiveHit {
  std::size_t point;
  double u, v, z;
  bool occluded = false;
};

struct NaiveRecord {
  double weight;
  std::size_t camera, box;
  Label label;
};

}  // namespace

CloudFusionResult naive_cloud_fusion(const CloudFusionConfig& config, std::size_t num_classes,
                                     const PointCloud& points_L,
                                     const ClassProbabilities* lidar_probabilities,
                                     const Trajectory& T_W_B, const Pose& T_B_L,
                                     std::span<const CameraObservation> cameras) {
  const std::size_t n = points_L.size(), C = num_classes;
  CloudFusionResult result;
  result.stats.points = n;

  // Which points take part: finite, in range, capture time covered.
  std::vector<bool> usable(n, false);
  for (std::size_t i = 0; i < n; ++i) {
    const double x = points_L.x[i], y = points_L.y[i], z = points_L.z[i];
    const double r = std::sqrt(x * x + y * y + z * z);
    if (!std::isfinite(r)) {
      ++result.stats.skipped_non_finite;
    } else if (r < config.min_range_m || r > config.max_range_m) {
      ++result.stats.skipped_out_of_range;
    } else if (config.motion_compensation && !T_W_B.covers(points_L.point_stamp(i))) {
      ++result.stats.skipped_out_of_trajectory;
    } else {
      usable[i] = true;
    }
  }

  std::vector<std::vector<std::vector<double>>> samples(n);  // per point, per camera seen
  std::vector<std::vector<NaiveRecord>> records(n);
  std::vector<std::uint16_t> bits(n, 0);
  result.stats.cameras.resize(cameras.size());

  for (std::size_t k = 0; k < cameras.size(); ++k) {
    const CameraObservation& cam = cameras[k];
    CameraFusionStats& cs = result.stats.cameras[k];
    cs.name = cam.name;
    if (cam.camera.width() <= 0) {
      cs.skipped = CameraSkip::kBadCamera;
      continue;
    }
    const ProbabilityImage* image = cam.probabilities;
    if (image != nullptr && image->classes() != C) {
      cs.skipped = CameraSkip::kWrongClassCount;
      continue;
    }
    if (image != nullptr && (image->width() <= 0 || image->height() <= 0)) {
      cs.skipped = CameraSkip::kBadProbabilityImage;
      continue;
    }
    const CompactProbabilityImage* compact = image == nullptr ? cam.compact_probabilities : nullptr;
    if (compact != nullptr && compact->classes() != C) {
      cs.skipped = CameraSkip::kWrongClassCount;
      continue;
    }
    if (compact != nullptr && (compact->width() <= 0 || compact->height() <= 0)) {
      cs.skipped = CameraSkip::kBadProbabilityImage;
      continue;
    }
    const bool has_image = image != nullptr || compact != nullptr;
    const int image_w = image != nullptr ? image->width() : (compact ? compact->width() : 0);
    const int image_h = image != nullptr ? image->height() : (compact ? compact->height() : 0);
    // Probability of class j at pixel (u, v), dequantised for the 8-bit image.
    const auto value = [&](int u, int v, std::size_t j) -> double {
      return image != nullptr ? image->at(u, v)[j] : compact->at(u, v)[j] / 255.0;
    };
    std::vector<std::size_t> boxes;
    if (config.fuse_detections && cam.detections != nullptr) {
      for (std::size_t d = 0; d < cam.detections->size(); ++d) {
        const Detection& det = (*cam.detections)[d];
        const bool ok = std::isfinite(det.box.x0) && std::isfinite(det.box.x1) &&
                        std::isfinite(det.box.y0) && std::isfinite(det.box.y1) &&
                        det.box.x1 > det.box.x0 && det.box.y1 > det.box.y0 && det.label < C &&
                        det.score >= 0.f && det.score <= 1.f && det.box.x1 > -0.5f &&
                        det.box.y1 > -0.5f && det.box.x0 < cam.camera.width() - 0.5f &&
                        det.box.y0 < cam.camera.height() - 0.5f;
        if (ok) {
          boxes.push_back(d);
        } else {
          ++cs.detections_rejected;
        }
      }
    }
    if (!has_image && boxes.empty()) {
      cs.skipped = CameraSkip::kNoInput;
      continue;
    }
    if (config.motion_compensation && !T_W_B.covers(cam.stamp)) {
      cs.skipped = CameraSkip::kStampOutsideTrajectory;
      continue;
    }

    // Projection of every point with its own eq. 1 transform.
    std::vector<NaiveHit> hits;
    for (std::size_t i = 0; i < n; ++i) {
      if (!usable[i]) continue;
      const Pose T_C_L = config.motion_compensation
                             ? motion_compensated_T_C_L(T_W_B, cam.T_B_C, T_B_L, cam.stamp,
                                                        points_L.point_stamp(i))
                             : cam.T_B_C.inverse() * T_B_L;
      const Eigen::Vector3d p_C = T_C_L * points_L.point(i).cast<double>();
      Eigen::Vector2d uv;
      if (!(p_C.z() > config.min_depth_m)) continue;
      if (!cam.camera.project(p_C, &uv, static_cast<double>(config.min_depth_m))) continue;
      if (!cam.camera.in_image(uv)) continue;
      hits.push_back({i, uv.x(), uv.y(), p_C.z()});
    }
    cs.in_view = hits.size();

    // Z-buffer of the scan itself on cells of occlusion_cell_px pixels.
    if (config.occlusion) {
      const int cell = config.occlusion_cell_px;
      const int gw = (cam.camera.width() + cell - 1) / cell;
      const int gh = (cam.camera.height() + cell - 1) / cell;
      std::vector<double> zbuf(static_cast<std::size_t>(gw * gh),
                               std::numeric_limits<double>::infinity());
      const auto cell_of = [&](const NaiveHit& h) {
        const int cx = std::clamp(static_cast<int>(std::floor((h.u + 0.5) / cell)), 0, gw - 1);
        const int cy = std::clamp(static_cast<int>(std::floor((h.v + 0.5) / cell)), 0, gh - 1);
        return static_cast<std::size_t>(cy * gw + cx);
      };
      for (const NaiveHit& h : hits) zbuf[cell_of(h)] = std::min(zbuf[cell_of(h)], h.z);
      for (NaiveHit& h : hits) {
        const double zb = zbuf[cell_of(h)];
        h.occluded =
            h.z > zb + config.occlusion_tolerance_m + config.occlusion_tolerance_fraction * zb;
        cs.occluded += h.occluded;
      }
    }

    // Bilinear sampling in the probability image's own resolution.
    if (has_image) {
      const double su = static_cast<double>(image_w) / cam.camera.width();
      const double sv = static_cast<double>(image_h) / cam.camera.height();
      for (const NaiveHit& h : hits) {
        if (h.occluded) continue;
        const double up = std::clamp((h.u + 0.5) * su - 0.5, 0.0, image_w - 1.0);
        const double vp = std::clamp((h.v + 0.5) * sv - 0.5, 0.0, image_h - 1.0);
        const int u0 = static_cast<int>(std::floor(up)), v0 = static_cast<int>(std::floor(vp));
        const int u1 = std::min(u0 + 1, image_w - 1);
        const int v1 = std::min(v0 + 1, image_h - 1);
        const double fu = up - u0, fv = vp - v0;
        std::vector<double> c(C);
        double sum = 0;
        for (std::size_t j = 0; j < C; ++j) {
          c[j] = (1 - fu) * (1 - fv) * value(u0, v0, j) + fu * (1 - fv) * value(u1, v0, j) +
                 (1 - fu) * fv * value(u0, v1, j) + fu * fv * value(u1, v1, j);
          sum += c[j];
        }
        if (compact != nullptr) {
          for (double& x : c) x /= sum;  // the 8-bit rows are renormalised
        }
        samples[h.point].push_back(std::move(c));
        bits[h.point] |= camera_source_bit(static_cast<int>(k));
        ++cs.sampled;
      }
    }

    // Detections: visible in-box points, optional ground test, foreground depth cluster.
    for (const std::size_t d : boxes) {
      const Detection& det = (*cam.detections)[d];
      std::vector<const NaiveHit*> in_box;
      for (const NaiveHit& h : hits) {
        if (!h.occluded && det.box.contains(static_cast<float>(h.u), static_cast<float>(h.v))) {
          in_box.push_back(&h);
        }
      }
      if (in_box.empty()) continue;
      ++cs.detections_used;
      if (config.ground_test) {
        std::vector<double> height(in_box.size());
        for (std::size_t j = 0; j < in_box.size(); ++j) {
          const std::size_t i = in_box[j]->point;
          const auto T = T_W_B.try_at(points_L.point_stamp(i));
          const Pose T_W_L = T ? *T * T_B_L : T_B_L;
          height[j] = (T_W_L * points_L.point(i).cast<double>()).z();
        }
        const double cut = *std::min_element(height.begin(), height.end()) + config.ground_margin_m;
        std::vector<const NaiveHit*> kept;
        for (std::size_t j = 0; j < in_box.size(); ++j) {
          if (height[j] >= cut) kept.push_back(in_box[j]);
        }
        in_box = kept;
        if (in_box.empty()) continue;
      }
      std::size_t begin = 0, end = in_box.size();
      if (config.foreground_clustering) {
        std::sort(in_box.begin(), in_box.end(),
                  [](const NaiveHit* a, const NaiveHit* b) { return a->z < b->z; });
        const auto q = static_cast<std::size_t>(
            std::floor(static_cast<double>(config.foreground_quantile) * (in_box.size() - 1)));
        begin = q;
        end = q + 1;
        while (begin > 0 && in_box[begin]->z - in_box[begin - 1]->z <= config.depth_gap_m) --begin;
        while (end < in_box.size() && in_box[end]->z - in_box[end - 1]->z <= config.depth_gap_m) {
          ++end;
        }
      }
      for (std::size_t j = begin; j < end; ++j) {
        const NaiveHit& h = *in_box[j];
        const double su = 0.5 * det.box.width(), sv = 0.5 * det.box.height();
        const double du = (h.u - det.box.cx()) / su, dv = (h.v - det.box.cy()) / sv;
        const double weight = det.score * std::exp(-0.5 * (du * du + dv * dv));
        if (!(weight > 0)) continue;
        records[h.point].push_back({weight, k, d, det.label});
        bits[h.point] |= camera_source_bit(static_cast<int>(k));
        ++cs.detection_points;
      }
    }
  }

  // Eq. 2 and eq. 3 per point.
  SemanticCloud& cloud = result.cloud;
  cloud.points = points_L;
  cloud.probabilities.assign(n, C, 0.f);
  cloud.labels.resize(n);
  cloud.sources.resize(n);
  // Eq. 2 in double: linear, or log-linear (c ∝ c^(1 − w)·img^w, floored at 1e-6, normalised);
  // per-class weights (w_img_per_class) normalise the linear rows too.
  const bool per_class = !config.w_img_per_class.empty();
  const auto pool = [&](std::vector<double>& c, const std::vector<double>& img) {
    double sum = 0;
    for (std::size_t j = 0; j < C; ++j) {
      const double w = per_class ? config.w_img_per_class[j] : config.w_img;
      c[j] = config.pooling == Pooling::kLinear
                 ? (1 - w) * c[j] + w * img[j]
                 : std::pow(std::max(c[j], 1e-6), 1 - w) * std::pow(std::max(img[j], 1e-6), w);
      sum += c[j];
    }
    if (config.pooling == Pooling::kLogLinear || per_class) {
      for (double& v : c) v /= sum;
    }
  };
  for (std::size_t i = 0; i < n; ++i) {
    std::vector<double> c(C, 1.0 / static_cast<double>(C));
    if (lidar_probabilities != nullptr) {
      for (std::size_t j = 0; j < C; ++j) c[j] = (*lidar_probabilities)(i, j);
    }
    const auto& s = samples[i];
    if (!s.empty()) {
      if (config.camera_combination == CameraCombination::kMean) {
        std::vector<double> mean(C, 0.0);
        for (const auto& sample : s) {
          for (std::size_t j = 0; j < C; ++j) mean[j] += sample[j] / static_cast<double>(s.size());
        }
        if (lidar_probabilities != nullptr) {
          pool(c, mean);
        } else {
          c = mean;
        }
      } else {
        for (std::size_t m = 0; m < s.size(); ++m) {
          if (m == 0 && lidar_probabilities == nullptr) {
            c = s[m];
          } else {
            pool(c, s[m]);
          }
        }
      }
    }
    auto& recs = records[i];
    std::sort(recs.begin(), recs.end(), [](const NaiveRecord& a, const NaiveRecord& b) {
      return std::tie(a.weight, a.camera, a.box) < std::tie(b.weight, b.camera, b.box);
    });
    for (const NaiveRecord& r : recs) {
      for (std::size_t j = 0; j < C; ++j) c[j] *= 1 - r.weight;
      c[r.label] += r.weight;
    }
    for (std::size_t j = 0; j < C; ++j) cloud.probabilities(i, j) = static_cast<float>(c[j]);
    cloud.sources[i] = (lidar_probabilities != nullptr ? kSourceLidar : 0) | bits[i];
    result.stats.seen_by_camera += bits[i] != 0;
    cloud.labels[i] = cloud.sources[i] == 0 && config.unobserved_label >= 0
                          ? static_cast<Label>(config.unobserved_label)
                          : argmax(cloud.probabilities.row(i), C);
  }
  return result;
}

}  // namespace semfuse::fusion::testing
