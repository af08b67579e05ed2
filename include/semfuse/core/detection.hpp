#pragma once
/// 2D detections in image pixels.

#include <string>
#include <vector>

#include "semfuse/core/probabilities.hpp"
#include "semfuse/core/stamp.hpp"

namespace semfuse {

/// Axis-aligned box in pixels, [x0, x1) × [y0, y1), x right, y down.
struct Box2f {
  float x0 = 0, y0 = 0, x1 = 0, y1 = 0;
  [[nodiscard]] float width() const { return x1 - x0; }
  [[nodiscard]] float height() const { return y1 - y0; }
  [[nodiscard]] float area() const {
    return width() > 0 && height() > 0 ? width() * height() : 0.f;
  }
  [[nodiscard]] float cx() const { return 0.5f * (x0 + x1); }
  [[nodiscard]] float cy() const { return 0.5f * (y0 + y1); }
  [[nodiscard]] bool contains(float u, float v) const {
    return u >= x0 && u < x1 && v >= y0 && v < y1;
  }
};

/// Intersection over union of two boxes.
[[nodiscard]] float iou(const Box2f& a, const Box2f& b);

/// Which kind of sensor produced something.
enum class SensorKind { kLidar, kRgb, kDepth, kThermal };

/// One detected object.
struct Detection {
  Box2f box;
  Label label = 0;        ///< taxonomy class
  float score = 0.f;      ///< detector confidence in [0, 1]
  int native_class = -1;  ///< the model's own class index (-1 when not from a model)
  std::string native_name;
};

/// The detections of one image.
struct DetectionList {
  Stamp stamp = 0;
  std::string camera;  ///< camera name (e.g. "rgb0", "thermal")
  int image_width = 0, image_height = 0;
  std::vector<Detection> detections;
};

}  // namespace semfuse
