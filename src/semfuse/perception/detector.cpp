#include "semfuse/perception/detector.hpp"

#include <fmt/format.h>
#include <fmt/ranges.h>

#include <algorithm>
#include <cmath>
#include <map>
#include <opencv2/dnn.hpp>

#include "semfuse/core/error.hpp"

namespace semfuse::perception {

namespace {

/// Rows × columns view of an output blob whose last dimension is the per-row record.
struct Rows {
  const float* data = nullptr;
  int rows = 0;
  int cols = 0;
};

Rows as_rows(const cv::Mat& m) {
  Rows r;
  r.data = m.ptr<float>();
  r.cols = m.dims >= 2 ? m.size[m.dims - 1] : m.cols;
  r.rows = r.cols > 0 ? static_cast<int>(m.total() / static_cast<std::size_t>(r.cols)) : 0;
  return r;
}

Box2f to_image(float x0, float y0, float x1, float y1, const BlobGeometry& g) {
  const auto sx = static_cast<float>(g.scale_x), sy = static_cast<float>(g.scale_y);
  Box2f b{x0 * sx, y0 * sy, x1 * sx, y1 * sy};
  b.x0 = std::clamp(b.x0, 0.f, static_cast<float>(g.image_width));
  b.x1 = std::clamp(b.x1, 0.f, static_cast<float>(g.image_width));
  b.y0 = std::clamp(b.y0, 0.f, static_cast<float>(g.image_height));
  b.y1 = std::clamp(b.y1, 0.f, static_cast<float>(g.image_height));
  return b;
}

const char* head_name(DetectorHead h) {
  switch (h) {
    case DetectorHead::kYoloDarknet:
      return "yolo_darknet";
    case DetectorHead::kYoloFastestV2:
      return "yolo_fastestv2";
    case DetectorHead::kNanoDet:
      return "nanodet";
    case DetectorHead::kSsd:
      return "ssd";
    case DetectorHead::kBoxesScores:
      return "boxes_scores";
  }
  return "?";
}

int cells(int size, int stride) { return (size + stride - 1) / stride; }

}  // namespace

Detector::Detector(DetectorConfig config) : config_(std::move(config)) {
  const std::string& m = config_.files.manifest;
  ensure<InputError>(!config_.native_names.empty(), "{}: field 'classes': no native class names",
                     m);
  ensure<InputError>(config_.mapping.native_size() == config_.native_names.size(),
                     "{}: label mapping has {} native classes but the model declares {}", m,
                     config_.mapping.native_size(), config_.native_names.size());
  ensure<InputError>(config_.input.width > 0 && config_.input.height > 0,
                     "{}: field 'input' size {}x{} must be positive", m, config_.input.width,
                     config_.input.height);
  ensure<InputError>(config_.score_threshold > 0.f && config_.score_threshold < 1.f,
                     "{}: field 'score_threshold' = {} must be in (0, 1)", m,
                     config_.score_threshold);
  if (config_.head == DetectorHead::kYoloFastestV2) {
    ensure<InputError>(!config_.anchor_levels.empty(),
                       "{}: field 'anchors' is required for head yolo_fastestv2", m);
  }
  backend_ = std::make_unique<InferenceBackend>(config_.files);
  if (config_.check_on_load) {
    cv::Mat probe(config_.input.height, config_.input.width, CV_8UC3, cv::Scalar::all(0));
    run_input_ = config_.input;
    const BlobGeometry g = make_image_blob(probe, config_.input, &blob_);
    (void)g;
    check_outputs(backend_->forward(blob_));
  }
}

void Detector::set_input_size(int width, int height) {
  ensure<InputError>(config_.head == DetectorHead::kYoloDarknet,
                     "{}: the input size of a {} model is fixed by its graph ({}x{})",
                     backend_->describe(), head_name(config_.head), config_.input.width,
                     config_.input.height);
  ensure<InputError>(width > 0 && height > 0 && width % 32 == 0 && height % 32 == 0,
                     "input size {}x{}: width and height must be positive multiples of 32", width,
                     height);
  config_.input.width = width;
  config_.input.height = height;
  config_.adapt_input_to_aspect = false;  // an explicit size is used as given
}

void Detector::check_outputs(const std::vector<cv::Mat>& outputs) const {
  const std::string who = backend_->describe();
  const int C = static_cast<int>(config_.native_names.size());
  ensure<InputError>(!outputs.empty(), "{}: the network has no outputs", who);
  std::string shapes;
  for (const cv::Mat& o : outputs) shapes += (shapes.empty() ? "" : ", ") + shape_string(o);
  switch (config_.head) {
    case DetectorHead::kYoloDarknet:
      for (const cv::Mat& o : outputs) {
        ensure<InputError>(as_rows(o).cols == 5 + C,
                           "{}: head yolo_darknet expects rows of 5 + {} classes, got outputs {}",
                           who, C, shapes);
      }
      break;
    case DetectorHead::kYoloFastestV2: {
      ensure<InputError>(outputs.size() == 1, "{}: head yolo_fastestv2 expects 1 output, got {}",
                         who, shapes);
      const Rows r = as_rows(outputs[0]);
      int expected_rows = 0;
      std::size_t na = config_.anchor_levels.front().anchors_px.size();
      for (const AnchorLevel& l : config_.anchor_levels) {
        expected_rows +=
            cells(config_.input.width, l.stride) * cells(config_.input.height, l.stride);
        ensure<InputError>(l.anchors_px.size() == na,
                           "{}: every anchor level needs the same number of anchors", who);
      }
      const int expected_cols = static_cast<int>(na) * 5 + C;
      ensure<InputError>(r.rows == expected_rows && r.cols == expected_cols,
                         "{}: head yolo_fastestv2 with {} classes, {} anchors and input {}x{} "
                         "expects a {}x{} output, got {}",
                         who, C, na, config_.input.width, config_.input.height, expected_rows,
                         expected_cols, shapes);
      break;
    }
    case DetectorHead::kNanoDet: {
      ensure<InputError>(outputs.size() == 2 * config_.strides.size(),
                         "{}: head nanodet with strides {} expects {} outputs, got {}", who,
                         fmt::join(config_.strides, "/"), 2 * config_.strides.size(), shapes);
      const int box_cols = 4 * (config_.reg_max + 1);
      for (int s : config_.strides) {
        const int n = cells(config_.input.width, s) * cells(config_.input.height, s);
        int found = 0;
        for (const cv::Mat& o : outputs) {
          const Rows r = as_rows(o);
          if (r.rows == n && (r.cols == C || r.cols == box_cols)) ++found;
        }
        ensure<InputError>(found == 2,
                           "{}: head nanodet expects a ({}, {}) score and a ({}, {}) box output "
                           "for stride {}, got {}",
                           who, n, C, n, box_cols, s, shapes);
      }
      break;
    }
    case DetectorHead::kSsd: {
      const Rows r = as_rows(outputs[0]);
      ensure<InputError>(outputs.size() == 1 && r.cols == 7,
                         "{}: head ssd expects one (1, 1, N, 7) output, got {}", who, shapes);
      break;
    }
    case DetectorHead::kBoxesScores: {
      ensure<InputError>(outputs.size() == 2, "{}: head boxes_scores expects 2 outputs, got {}",
                         who, shapes);
      const Rows a = as_rows(outputs[0]), b = as_rows(outputs[1]);
      const bool ok = (a.cols == 4 && b.cols == C && a.rows == b.rows) ||
                      (b.cols == 4 && a.cols == C && a.rows == b.rows);
      ensure<InputError>(ok,
                         "{}: head boxes_scores expects (N, 4) boxes and (N, {}) scores, got {}",
                         who, C, shapes);
      break;
    }
  }
}

namespace {

/// Collects the raw boxes of one forward pass: input pixels → image pixels, boxes with a side
/// below min_box_side_px dropped; mapped() tells whether a native class has a taxonomy label.
struct BoxSink {
  const DetectorConfig& config;
  const BlobGeometry& g;
  std::vector<RawDetection>& raw;
  [[nodiscard]] auto mapped(int c) const {
    return config.mapping.target(static_cast<std::size_t>(c));
  }
  void push(float x0, float y0, float x1, float y1, int c, float score) const {
    if (x1 - x0 < config.min_box_side_px || y1 - y0 < config.min_box_side_px) return;
    raw.push_back({to_image(x0, y0, x1, y1, g), c, score});
  }
};

/// Darknet YOLO: rows of (cx, cy, w, h) relative to the input, objectness, class scores.
void decode_yolo_darknet(const std::vector<cv::Mat>& outputs, int C, float thr, float W, float H,
                         const BoxSink& sink) {
  // OpenCV's region layer already multiplies class scores by objectness.
  for (const cv::Mat& o : outputs) {
    const Rows r = as_rows(o);
    for (int i = 0; i < r.rows; ++i) {
      const float* row = r.data + static_cast<std::size_t>(i) * r.cols;
      if (row[4] < thr) continue;
      const float cx = row[0] * W, cy = row[1] * H, w = row[2] * W, h = row[3] * H;
      for (int c = 0; c < C; ++c) {
        if (row[5 + c] >= thr && sink.mapped(c)) {
          sink.push(cx - 0.5f * w, cy - 0.5f * h, cx + 0.5f * w, cy + 0.5f * h, c, row[5 + c]);
        }
      }
    }
  }
}

/// YOLO-FastestV2: per grid cell, anchors × (tx, ty, tw, th), objectness per anchor, classes.
void decode_yolo_fastestv2(const std::vector<cv::Mat>& outputs, const DetectorConfig& config,
                           const ImageInputSpec& input, int C, float thr, const BoxSink& sink) {
  const Rows r = as_rows(outputs[0]);
  const int na = static_cast<int>(config.anchor_levels.front().anchors_px.size());
  int row_index = 0;
  for (const AnchorLevel& level : config.anchor_levels) {
    const int gw = cells(input.width, level.stride);
    const int gh = cells(input.height, level.stride);
    const auto s = static_cast<float>(level.stride);
    for (int gy = 0; gy < gh; ++gy) {
      for (int gx = 0; gx < gw; ++gx, ++row_index) {
        const float* row = r.data + static_cast<std::size_t>(row_index) * r.cols;
        const float* cls = row + 5 * na;
        for (int a = 0; a < na; ++a) {
          const float obj = row[4 * na + a];
          if (obj < thr) continue;
          const float* t = row + 4 * a;
          const float cx = (t[0] * 2.f - 0.5f + static_cast<float>(gx)) * s;
          const float cy = (t[1] * 2.f - 0.5f + static_cast<float>(gy)) * s;
          const float w = (t[2] * 2.f) * (t[2] * 2.f) * level.anchors_px[a][0];
          const float h = (t[3] * 2.f) * (t[3] * 2.f) * level.anchors_px[a][1];
          for (int c = 0; c < C; ++c) {
            const float score = obj * cls[c];
            if (score >= thr && sink.mapped(c)) {
              sink.push(cx - 0.5f * w, cy - 0.5f * h, cx + 0.5f * w, cy + 0.5f * h, c, score);
            }
          }
        }
      }
    }
  }
}

/// NanoDet: per stride a (cells, C) score output and a (cells, 4 · bins) GFL box output.
void decode_nanodet(const std::vector<cv::Mat>& outputs, const DetectorConfig& config,
                    const ImageInputSpec& input, int C, float thr, const BoxSink& sink) {
  const int bins = config.reg_max + 1;
  std::vector<float> dist(static_cast<std::size_t>(bins));
  for (int s : config.strides) {
    const int gw = cells(input.width, s), gh = cells(input.height, s);
    const int n = gw * gh;
    Rows scores, boxes;
    for (const cv::Mat& o : outputs) {
      const Rows r = as_rows(o);
      if (r.rows != n) continue;
      if (r.cols == C)
        scores = r;
      else if (r.cols == 4 * bins)
        boxes = r;
    }
    for (int i = 0; i < n; ++i) {
      const float* sc = scores.data + static_cast<std::size_t>(i) * C;
      const float best = *std::max_element(sc, sc + C);
      if (best < thr) continue;
      // GFL: each side is a softmax over `bins` distances, expectation × stride.
      const float* bx = boxes.data + static_cast<std::size_t>(i) * 4 * bins;
      float side[4];
      for (int k = 0; k < 4; ++k) {
        const float* logits = bx + k * bins;
        const float mx = *std::max_element(logits, logits + bins);
        float sum = 0.f, expect = 0.f;
        for (int b = 0; b < bins; ++b) {
          const float e = std::exp(logits[b] - mx);
          sum += e;
          expect += e * static_cast<float>(b);
        }
        side[k] = expect / sum * static_cast<float>(s);
      }
      const float cx = static_cast<float>(i % gw * s) + 0.5f * static_cast<float>(s - 1);
      const float cy = static_cast<float>(i / gw * s) + 0.5f * static_cast<float>(s - 1);
      for (int c = 0; c < C; ++c) {
        if (sc[c] >= thr && sink.mapped(c)) {
          sink.push(cx - side[0], cy - side[1], cx + side[2], cy + side[3], c, sc[c]);
        }
      }
    }
  }
}

/// SSD: rows of (image, class, score, x0, y0, x1, y1) relative to the input.
void decode_ssd(const std::vector<cv::Mat>& outputs, const DetectorConfig& config, int C, float thr,
                float W, float H, const BoxSink& sink) {
  const Rows r = as_rows(outputs[0]);
  for (int i = 0; i < r.rows; ++i) {
    const float* row = r.data + static_cast<std::size_t>(i) * 7;
    const int c = static_cast<int>(row[1]) - (config.background_class == 0 ? 1 : 0);
    if (row[2] < thr || c < 0 || c >= C || !sink.mapped(c)) continue;
    sink.push(row[3] * W, row[4] * H, row[5] * W, row[6] * H, c, row[2]);
  }
}

/// Boxes + scores: an (N, 4) box output relative to the input and an (N, C) score output.
void decode_boxes_scores(const std::vector<cv::Mat>& outputs, const DetectorConfig& config, int C,
                         float thr, float W, float H, const BoxSink& sink) {
  const bool boxes_first = as_rows(outputs[0]).cols == 4 && as_rows(outputs[1]).cols == C;
  const Rows boxes = as_rows(outputs[boxes_first ? 0 : 1]);
  const Rows scores = as_rows(outputs[boxes_first ? 1 : 0]);
  for (int i = 0; i < boxes.rows; ++i) {
    const float* b = boxes.data + static_cast<std::size_t>(i) * 4;
    const float* sc = scores.data + static_cast<std::size_t>(i) * C;
    for (int c = 0; c < C; ++c) {
      if (c == config.background_class || sc[c] < thr || !sink.mapped(c)) continue;
      sink.push(b[0] * W, b[1] * H, b[2] * W, b[3] * H, c, sc[c]);
    }
  }
}

}  // namespace

std::vector<RawDetection> decode_detections(const std::vector<cv::Mat>& outputs,
                                            const DetectorConfig& config,
                                            const ImageInputSpec& input, const BlobGeometry& g) {
  std::vector<RawDetection> raw;
  const int C = static_cast<int>(config.native_names.size());
  const float thr = config.score_threshold;
  const float W = static_cast<float>(input.width);
  const float H = static_cast<float>(input.height);
  const BoxSink sink{config, g, raw};
  switch (config.head) {
    case DetectorHead::kYoloDarknet:
      decode_yolo_darknet(outputs, C, thr, W, H, sink);
      break;
    case DetectorHead::kYoloFastestV2:
      decode_yolo_fastestv2(outputs, config, input, C, thr, sink);
      break;
    case DetectorHead::kNanoDet:
      decode_nanodet(outputs, config, input, C, thr, sink);
      break;
    case DetectorHead::kSsd:
      decode_ssd(outputs, config, C, thr, W, H, sink);
      break;
    case DetectorHead::kBoxesScores:
      decode_boxes_scores(outputs, config, C, thr, W, H, sink);
      break;
  }
  return raw;
}

std::vector<Detection> nms_by_label(const std::vector<RawDetection>& raw,
                                    const DetectorConfig& config) {
  std::map<Label, std::vector<std::size_t>> by_label;
  for (std::size_t i = 0; i < raw.size(); ++i) {
    const auto t = config.mapping.target(static_cast<std::size_t>(raw[i].native_class));
    if (t) by_label[*t].push_back(i);
  }
  std::vector<Detection> out;
  std::vector<cv::Rect2d> boxes;
  std::vector<float> scores;
  std::vector<int> keep;
  for (const auto& [label, idx] : by_label) {
    boxes.clear();
    scores.clear();
    for (std::size_t i : idx) {
      const Box2f& b = raw[i].box;
      boxes.emplace_back(b.x0, b.y0, b.width(), b.height());
      scores.push_back(raw[i].score);
    }
    cv::dnn::NMSBoxes(boxes, scores, config.score_threshold, config.nms_iou_threshold, keep);
    for (int k : keep) {
      const RawDetection& r = raw[idx[static_cast<std::size_t>(k)]];
      Detection d;
      d.box = r.box;
      d.label = label;
      d.score = r.score;
      d.native_class = r.native_class;
      d.native_name = config.native_names[static_cast<std::size_t>(r.native_class)];
      out.push_back(std::move(d));
    }
  }
  std::stable_sort(out.begin(), out.end(),
                   [](const Detection& a, const Detection& b) { return a.score > b.score; });
  if (out.size() > static_cast<std::size_t>(std::max(0, config.max_detections))) {
    out.resize(static_cast<std::size_t>(std::max(0, config.max_detections)));
  }
  return out;
}

std::vector<cv::Rect> detection_tiles(int image_width, int image_height, double tile_aspect,
                                      const DetectorConfig& c) {
  const double aspect = static_cast<double>(image_width) / image_height;
  const double ratio = aspect > tile_aspect ? aspect / tile_aspect : tile_aspect / aspect;
  if (!c.tile_wide_images || ratio < c.tile_min_aspect_ratio || c.max_tiles <= 1) {
    return {cv::Rect(0, 0, image_width, image_height)};
  }
  const bool horizontal = aspect > tile_aspect;
  const int length = horizontal ? image_width : image_height;
  const int across = horizontal ? image_height : image_width;
  // Tile side along the long axis: the input's aspect ratio, or longer when max_tiles caps it.
  const double overlap = std::clamp(static_cast<double>(c.tile_overlap), 0.0, 0.9);
  int side =
      static_cast<int>(std::lround(horizontal ? across * tile_aspect : across / tile_aspect));
  int n = 1 + static_cast<int>(std::ceil((length - side) / (side * (1.0 - overlap))));
  if (n > c.max_tiles) {
    n = c.max_tiles;
    side = static_cast<int>(std::ceil(length / (n - (n - 1) * overlap)));
  }
  side = std::min(side, length);
  std::vector<cv::Rect> tiles;
  for (int i = 0; i < n; ++i) {
    const int start =
        n == 1 ? 0
               : static_cast<int>(std::lround(static_cast<double>(length - side) * i / (n - 1)));
    tiles.push_back(horizontal ? cv::Rect(start, 0, side, across)
                               : cv::Rect(0, start, across, side));
  }
  return tiles;
}

cv::Size Detector::input_size_for(int image_width, int image_height) const {
  if (!config_.adapt_input_to_aspect || config_.head != DetectorHead::kYoloDarknet) {
    return {config_.input.width, config_.input.height};
  }
  const double pixels = static_cast<double>(config_.input.width) * config_.input.height;
  const double aspect = static_cast<double>(image_width) / image_height;
  const auto round32 = [](double v) {
    return std::max(32, static_cast<int>(std::lround(v / 32.0)) * 32);
  };
  return {round32(std::sqrt(pixels * aspect)), round32(std::sqrt(pixels / aspect))};
}

void Detector::detect_region(const cv::Mat& bgr, const cv::Rect& region,
                             std::vector<RawDetection>* raw) {
  const BlobGeometry g = make_image_blob(bgr(region), run_input_, &blob_);
  const std::vector<cv::Mat>& outputs = backend_->forward(blob_);
  std::vector<RawDetection> part = decode_detections(outputs, config_, run_input_, g);
  for (RawDetection& r : part) {
    r.box.x0 += static_cast<float>(region.x);
    r.box.x1 += static_cast<float>(region.x);
    r.box.y0 += static_cast<float>(region.y);
    r.box.y1 += static_cast<float>(region.y);
    raw->push_back(r);
  }
}

std::vector<Detection> Detector::detect(const cv::Mat& image) {
  // Preprocess: gray thermal images are replicated to 3 channels; the input size follows the
  // image's aspect ratio (fully convolutional heads) or the image is tiled (fixed-size heads).
  const cv::Mat bgr = to_bgr8(image, "detector input image");
  run_input_ = config_.input;
  const cv::Size in = input_size_for(bgr.cols, bgr.rows);
  run_input_.width = in.width;
  run_input_.height = in.height;
  const std::vector<cv::Rect> tiles =
      config_.head == DetectorHead::kYoloDarknet && config_.adapt_input_to_aspect
          ? std::vector<cv::Rect>{cv::Rect(0, 0, bgr.cols, bgr.rows)}
          : detection_tiles(bgr.cols, bgr.rows, static_cast<double>(in.width) / in.height, config_);
  // Network and decode per tile (network-input pixels → image pixels)
  std::vector<RawDetection> raw;
  for (const cv::Rect& t : tiles) detect_region(bgr, t, &raw);
  // Class-aware NMS in taxonomy space, over all tiles
  return nms_by_label(raw, config_);
}

}  // namespace semfuse::perception
