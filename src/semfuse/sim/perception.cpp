#include "semfuse/sim/perception.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>

#include "semfuse/core/error.hpp"
#include "semfuse/sim/random.hpp"

namespace semfuse::sim {

namespace {

/// C × C cumulative confusion table: row t = P(predicted ≤ k | true t).
std::vector<float> build_cdf(const std::vector<ClassErrorModel>& models, float default_accuracy,
                             const Taxonomy& taxonomy, const char* what,
                             const std::vector<float>* base = nullptr,
                             float accuracy_factor = 1.f) {
  const std::size_t C = taxonomy.size();
  std::vector<float> prob(C * C, 0.f);
  // Start from the base table (upper FoV inherits the lower one) or from default_accuracy.
  for (std::size_t t = 0; t < C; ++t) {
    if (base) {
      float prev = 0.f;
      for (std::size_t k = 0; k < C; ++k) {
        prob[t * C + k] = (*base)[t * C + k] - prev;
        prev = (*base)[t * C + k];
      }
    } else {
      const float rest = C > 1 ? (1.f - default_accuracy) / static_cast<float>(C - 1) : 0.f;
      for (std::size_t k = 0; k < C; ++k) prob[t * C + k] = k == t ? default_accuracy : rest;
    }
  }
  for (const ClassErrorModel& m : models) {
    const auto t = taxonomy.find(m.true_class);
    ensure<InputError>(t.has_value(), "{}: unknown class '{}' (taxonomy has: {})", what,
                       m.true_class, taxonomy.names_joined());
    float sum = m.accuracy;
    ensure<InputError>(m.accuracy >= 0 && m.accuracy <= 1,
                       "{}: class '{}': accuracy {} not in [0, 1]", what, m.true_class, m.accuracy);
    std::vector<float> row(C, 0.f);
    row[*t] = m.accuracy;
    for (const Confusion& c : m.confusions) {
      const auto k = taxonomy.find(c.predicted);
      ensure<InputError>(k.has_value(), "{}: class '{}': unknown confused class '{}'", what,
                         m.true_class, c.predicted);
      ensure<InputError>(c.probability >= 0, "{}: class '{}': negative probability for '{}'", what,
                         m.true_class, c.predicted);
      row[*k] += c.probability;
      sum += c.probability;
    }
    ensure<InputError>(sum <= 1.0001f, "{}: class '{}': accuracy + confusions = {} > 1", what,
                       m.true_class, sum);
    // The remaining mass goes evenly to all classes not named.
    std::size_t unnamed = 0;
    for (std::size_t k = 0; k < C; ++k) unnamed += (row[k] == 0.f && k != *t) ? 1 : 0;
    const float rest = unnamed ? std::max(0.f, 1.f - sum) / static_cast<float>(unnamed) : 0.f;
    for (std::size_t k = 0; k < C; ++k) {
      if (row[k] == 0.f && k != *t) row[k] = rest;
    }
    for (std::size_t k = 0; k < C; ++k) prob[*t * C + k] = row[k];
  }
  if (accuracy_factor != 1.f) {  // move a share of each diagonal evenly to the others
    for (std::size_t t = 0; t < C; ++t) {
      const float moved = prob[t * C + t] * (1.f - accuracy_factor);
      prob[t * C + t] -= moved;
      for (std::size_t k = 0; k < C; ++k) {
        if (k != t) prob[t * C + k] += moved / static_cast<float>(C - 1);
      }
    }
  }
  std::vector<float> cdf(C * C);
  for (std::size_t t = 0; t < C; ++t) {
    float acc = 0.f, total = 0.f;
    for (std::size_t k = 0; k < C; ++k) total += prob[t * C + k];
    for (std::size_t k = 0; k < C; ++k) {
      acc += prob[t * C + k] / std::max(total, 1e-9f);
      cdf[t * C + k] = acc;
    }
    cdf[t * C + C - 1] = 1.f;
  }
  return cdf;
}

Label sample(const float* cdf_row, std::size_t C, float u) {
  for (std::size_t k = 0; k < C; ++k) {
    if (u < cdf_row[k]) return static_cast<Label>(k);
  }
  return static_cast<Label>(C - 1);
}

/// Fills one probability row: `predicted` gets `confidence`, `truth` (if different) a share of
/// the rest, the remainder spread with small noise. Sums to 1.
void fill_row(float* p, std::size_t C, Label predicted, Label truth, float confidence,
              std::uint64_t h) {
  float rest = 1.f - confidence;
  float second = 0.f;
  if (truth != predicted && truth < C) {
    second = rest * (0.3f + 0.4f * unit_float(h));
    rest -= second;
  }
  const std::size_t others = C - 1 - (truth != predicted && truth < C ? 1 : 0);
  float sum = 0.f;
  std::uint64_t g = h;
  for (std::size_t k = 0; k < C; ++k) {
    if (k == predicted) {
      p[k] = confidence;
    } else if (k == truth) {
      p[k] = second;
    } else {
      g = mix64(g);
      p[k] = others ? rest / static_cast<float>(others) * (0.5f + unit_float(g)) : 0.f;
    }
    sum += p[k];
  }
  const float inv = 1.f / sum;
  for (std::size_t k = 0; k < C; ++k) p[k] *= inv;
}

}  // namespace

// ---------------------------------------------------------------------------------------------

SimulatedLidarSegmenter::SimulatedLidarSegmenter(SimulatedLidarSegmenterConfig config,
                                                 const Taxonomy& taxonomy)
    : config_(std::move(config)), classes_(taxonomy.size()) {
  ensure<InputError>(config_.blob_rings >= 1 && config_.blob_columns >= 1,
                     "simulated LiDAR segmenter: blob_rings / blob_columns must be >= 1");
  ensure<InputError>(config_.confidence_min > 0 &&
                         config_.confidence_min <= config_.confidence_max &&
                         config_.confidence_max <= 1,
                     "simulated LiDAR segmenter: need 0 < confidence_min <= confidence_max <= 1");
  cdf_ =
      build_cdf(config_.classes, config_.default_accuracy, taxonomy, "simulated LiDAR segmenter");
  if (config_.adapted_normalisation) {
    cdf_upper_ = build_cdf({}, 0.f, taxonomy, "simulated LiDAR segmenter (upper FoV)", &cdf_,
                           config_.upper_fov_accuracy_factor_adapted);
  } else {
    // Unadapted: the named classes follow upper_fov_unadapted, the others keep their behaviour.
    cdf_upper_ = build_cdf(config_.classes, config_.default_accuracy, taxonomy,
                           "simulated LiDAR segmenter (upper FoV)");
    const std::vector<float> over = build_cdf(config_.upper_fov_unadapted, config_.default_accuracy,
                                              taxonomy, "simulated LiDAR segmenter (upper FoV)");
    for (const ClassErrorModel& m : config_.upper_fov_unadapted) {
      const Label t = taxonomy.index_of(m.true_class);
      std::copy_n(over.begin() + static_cast<std::ptrdiff_t>(t * classes_), classes_,
                  cdf_upper_.begin() + static_cast<std::ptrdiff_t>(t * classes_));
    }
  }
}

ClassProbabilities SimulatedLidarSegmenter::segment(const PointCloud& cloud,
                                                    std::span<const Label> gt) const {
  ensure<InputError>(gt.size() == cloud.size(),
                     "simulated LiDAR segmenter: {} GT labels for {} points", gt.size(),
                     cloud.size());
  const std::size_t C = classes_, N = cloud.size();
  ClassProbabilities out(N, C);
  const std::uint64_t key = hash2(config_.seed, static_cast<std::uint64_t>(cloud.stamp));
  const float tan_upper =
      std::tan(config_.upper_fov_elevation_deg * std::numbers::pi_v<float> / 180.f);
  const bool has_grid = cloud.has_ring() && cloud.has_column();
  const float span = config_.confidence_max - config_.confidence_min;
  for (std::size_t i = 0; i < N; ++i) {
    const float x = cloud.x[i], y = cloud.y[i], z = cloud.z[i];
    const float horiz = std::sqrt(x * x + y * y);
    const bool upper = z > tan_upper * horiz;
    std::uint64_t cell;
    if (has_grid) {
      cell = (static_cast<std::uint64_t>(cloud.ring[i] / config_.blob_rings) << 32) |
             static_cast<std::uint64_t>(cloud.column[i] / config_.blob_columns);
    } else {  // bin by angle: 0.7° × 5.6° cells, about an OS0 4 × 16 block
      const auto el = static_cast<std::int64_t>(std::floor(std::atan2(z, horiz) * 80.f));
      const auto az = static_cast<std::int64_t>(std::floor(std::atan2(y, x) * 10.f));
      cell = (static_cast<std::uint64_t>(el) << 32) ^ static_cast<std::uint64_t>(az);
    }
    const Label t = gt[i] < C ? gt[i] : static_cast<Label>(C - 1);
    const std::uint64_t hp = hash2(key, i);
    const std::uint64_t hc = hash3(key, cell, t);
    // A uniform decision variable that is shared by the cell with probability blob_weight.
    const float u = unit_float(mix64(hp)) < config_.blob_weight ? unit_float(hc) : unit_float(hp);
    const float* row = (upper ? cdf_upper_ : cdf_).data() + t * C;
    const Label pred = sample(row, C, u);
    const float conf = config_.confidence_min + span * unit_float(mix64(hc ^ hp));
    fill_row(out.row(i), C, pred, t, conf, mix64(mix64(hp)));
  }
  return out;
}

// ---------------------------------------------------------------------------------------------

SimulatedImageSegmenter::SimulatedImageSegmenter(SimulatedImageSegmenterConfig config,
                                                 const Taxonomy& taxonomy)
    : config_(std::move(config)), classes_(taxonomy.size()) {
  ensure<InputError>(config_.blob_px >= 1, "simulated image segmenter: blob_px must be >= 1");
  ensure<InputError>(config_.output_width >= 0 && config_.output_height >= 0,
                     "simulated image segmenter: output size must be >= 0");
  ensure<InputError>(config_.confidence_min > 0 &&
                         config_.confidence_min <= config_.confidence_max &&
                         config_.confidence_max <= 1,
                     "simulated image segmenter: need 0 < confidence_min <= confidence_max <= 1");
  cdf_ =
      build_cdf(config_.classes, config_.default_accuracy, taxonomy, "simulated image segmenter");
}

ProbabilityImage SimulatedImageSegmenter::segment(const cv::Mat& gt, Stamp stamp) const {
  ensure<InputError>(!gt.empty() && gt.type() == CV_8UC1,
                     "simulated image segmenter: GT labels must be a non-empty CV_8UC1 image");
  const int W = config_.output_width > 0 ? config_.output_width : gt.cols;
  const int H = config_.output_height > 0 ? config_.output_height : gt.rows;
  const std::size_t C = classes_;
  ProbabilityImage out(W, H, C);
  const std::uint64_t key = hash2(config_.seed, static_cast<std::uint64_t>(stamp));
  const float sx = static_cast<float>(gt.cols) / W, sy = static_cast<float>(gt.rows) / H;
  const float jitter = config_.boundary_jitter_px;
  const float span = config_.confidence_max - config_.confidence_min;
  const int blob = config_.blob_px;
  for (int v = 0; v < H; ++v) {
    for (int u = 0; u < W; ++u) {
      const std::uint64_t hp = hash2(key, static_cast<std::uint64_t>(v) * W + u);
      // Sample GT slightly off the pixel centre: ragged, imprecise boundaries.
      const float ju = jitter * (2.f * unit_float(hp) - 1.f);
      const float jv = jitter * (2.f * unit_float(mix64(hp)) - 1.f);
      const int gu =
          std::clamp(static_cast<int>((static_cast<float>(u) + 0.5f) * sx + ju), 0, gt.cols - 1);
      const int gv =
          std::clamp(static_cast<int>((static_cast<float>(v) + 0.5f) * sy + jv), 0, gt.rows - 1);
      const Label raw = gt.at<std::uint8_t>(gv, gu);
      const Label t = raw < C ? raw : static_cast<Label>(C - 1);
      const std::uint64_t cell =
          (static_cast<std::uint64_t>(v / blob) << 32) | static_cast<std::uint64_t>(u / blob);
      const std::uint64_t hc = hash3(key, cell, t);
      const std::uint64_t h2 = mix64(mix64(hp));
      const float d = unit_float(h2) < config_.blob_weight ? unit_float(hc) : unit_float(mix64(h2));
      const Label pred = sample(cdf_.data() + t * C, C, d);
      const float conf = config_.confidence_min + span * unit_float(mix64(hc ^ h2));
      fill_row(out.at(u, v), C, pred, t, conf, mix64(h2 ^ 0x5eed));
    }
  }
  return out;
}

// ---------------------------------------------------------------------------------------------

SimulatedDetector::SimulatedDetector(SimulatedDetectorConfig config, const Taxonomy& taxonomy)
    : config_(std::move(config)), class_of_label_(256, -1) {
  for (std::size_t k = 0; k < config_.classes.size(); ++k) {
    const auto l = taxonomy.find(config_.classes[k].class_name);
    ensure<InputError>(l.has_value(), "simulated detector: unknown class '{}' (taxonomy has: {})",
                       config_.classes[k].class_name, taxonomy.names_joined());
    class_of_label_[*l] = static_cast<int>(k);
    labels_.push_back(*l);
  }
  ensure<InputError>(config_.lighting >= 0 && config_.lighting <= 1,
                     "simulated detector: lighting must be in [0, 1], got {}", config_.lighting);
  ensure<InputError>(config_.size_half_px > 0, "simulated detector: size_half_px must be > 0");
}

DetectionList SimulatedDetector::detect(const std::vector<data::GtBox>& gt, int width, int height,
                                        Stamp stamp, const std::string& camera) const {
  DetectionList out;
  out.stamp = stamp;
  out.camera = camera;
  out.image_width = width;
  out.image_height = height;
  std::uint64_t cam_hash = 0xcbf29ce484222325ULL;
  for (char ch : camera) cam_hash = (cam_hash ^ static_cast<unsigned char>(ch)) * 0x100000001b3ULL;
  const std::uint64_t key = hash3(config_.seed, static_cast<std::uint64_t>(stamp), cam_hash);
  const float light = 1.f - config_.lighting_sensitivity * (1.f - config_.lighting);
  const float h2 = config_.size_half_px * config_.size_half_px;
  auto clampbox = [&](Box2f b) {
    b.x0 = std::clamp(b.x0, 0.f, static_cast<float>(width));
    b.x1 = std::clamp(b.x1, 0.f, static_cast<float>(width));
    b.y0 = std::clamp(b.y0, 0.f, static_cast<float>(height));
    b.y1 = std::clamp(b.y1, 0.f, static_cast<float>(height));
    return b;
  };
  for (const data::GtBox& g : gt) {
    const int k = class_of_label_[g.label];
    if (k < 0) continue;
    const DetectorClassModel& m = config_.classes[static_cast<std::size_t>(k)];
    const float area = g.box.area();
    const float size = std::sqrt(area);
    if (size < config_.min_size_px) continue;
    if (area > 0 && static_cast<float>(g.visible_pixels) / area < config_.min_visible_fraction)
      continue;
    // Instance-stable randomness per frame: the same object is judged independently per frame.
    const std::uint64_t h = hash2(key, g.instance_id * 256ULL + g.label);
    const float gsize = area / (area + h2);  // 0 (tiny) … 1 (large)
    const float p = m.detection_probability * (0.3f + 0.7f * gsize) * light;
    if (unit_float(h) >= p) continue;
    const float score = std::clamp(
        m.score_max * (0.45f + 0.55f * gsize) * (0.85f + 0.15f * unit_float(mix64(h))), 0.f, 1.f);
    if (score < config_.min_score) continue;
    Detection d;
    const float w = g.box.width(), hh = g.box.height(), j = config_.box_jitter;
    std::uint64_t r = mix64(mix64(h));
    auto jit = [&](float s) {
      r = mix64(r);
      return j * s * normal_float(r);
    };
    d.box =
        clampbox({g.box.x0 + jit(w), g.box.y0 + jit(hh), g.box.x1 + jit(w), g.box.y1 + jit(hh)});
    if (d.box.area() <= 0) continue;
    d.label = g.label;
    d.score = score;
    d.native_class = k;
    d.native_name = m.class_name;
    out.detections.push_back(d);
  }
  // False positives: Poisson count (Knuth), random boxes of random classes, low scores.
  if (!config_.classes.empty() && config_.false_positives_per_image > 0) {
    std::uint64_t r = hash2(key, 0xfa15e);
    const float limit = std::exp(-config_.false_positives_per_image);
    float prod = 1.f;
    for (int n = 0; n < 20; ++n) {
      r = mix64(r);
      prod *= unit_float(r);
      if (prod <= limit) break;
      const std::size_t k = static_cast<std::size_t>(mix64(r) % config_.classes.size());
      const float bw = 10.f + 90.f * unit_float(mix64(r ^ 1)),
                  bh = bw * (0.6f + 1.6f * unit_float(mix64(r ^ 2)));
      const float x0 = unit_float(mix64(r ^ 3)) * std::max(1.f, static_cast<float>(width) - bw);
      const float y0 = unit_float(mix64(r ^ 4)) * std::max(1.f, static_cast<float>(height) - bh);
      const float score =
          config_.min_score +
          (config_.false_positive_score_max - config_.min_score) * unit_float(mix64(r ^ 5));
      if (score < config_.min_score) continue;
      Detection d;
      d.box = clampbox({x0, y0, x0 + bw, y0 + bh});
      if (d.box.area() <= 0) continue;
      d.label = labels_[k];
      d.score = score;
      d.native_class = static_cast<int>(k);
      d.native_name = config_.classes[k].class_name;
      out.detections.push_back(d);
    }
  }
  return out;
}

}  // namespace semfuse::sim
