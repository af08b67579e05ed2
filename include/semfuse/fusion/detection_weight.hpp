#pragma once
/// The Gaussian detection weight shared by cloud fusion (paper eq. 3) and image fusion (eq. 5).

#include <cmath>

#include "semfuse/core/detection.hpp"

namespace semfuse::fusion {

/// w_det = score · exp(−½((u−u0)²/σu² + (v−v0)²/σv²)), with (u0, v0) the box centre and
/// σu, σv half the box width / height. Zero outside the box or for a degenerate box.
[[nodiscard]] inline float detection_weight(const Detection& d, float u, float v) {
  if (!d.box.contains(u, v)) return 0.f;
  const float su = 0.5f * d.box.width(), sv = 0.5f * d.box.height();
  if (!(su > 0.f) || !(sv > 0.f)) return 0.f;
  const float du = (u - d.box.cx()) / su, dv = (v - d.box.cy()) / sv;
  return d.score * std::exp(-0.5f * (du * du + dv * dv));
}

/// Eq. 3 / 5 in place: c = (1 − w)·c + w·onehot(label).
inline void fuse_detection(float* c, std::size_t classes, Label label, float w) {
  for (std::size_t k = 0; k < classes; ++k) c[k] *= (1.f - w);
  c[label] += w;
}

}  // namespace semfuse::fusion
