#include "semfuse/perception/bilinear_resize.hpp"

#include <algorithm>
#include <array>
#include <cmath>

#include "semfuse/core/error.hpp"

namespace semfuse::perception {

namespace {

/// cv::resize's INTER_LINEAR coordinates: f = (d + 0.5) · scale − 0.5, first tap floor(f) with
/// weight 1 − frac; outside [0, n − 1] the edge pixel alone.
std::vector<BilinearTap> taps(int src_n, int dst_n) {
  const double scale = 1.0 / (static_cast<double>(dst_n) / src_n);  // as OpenCV forms it
  std::vector<BilinearTap> t(static_cast<std::size_t>(dst_n));
  for (int d = 0; d < dst_n; ++d) {
    float f = static_cast<float>((d + 0.5) * scale - 0.5);
    int s = static_cast<int>(std::floor(f));
    f -= static_cast<float>(s);
    if (s < 0) s = 0, f = 0.f;
    if (s >= src_n - 1) s = src_n - 1, f = 0.f;
    t[static_cast<std::size_t>(d)] = {s, std::min(s + 1, src_n - 1), 1.f - f, f};
  }
  return t;
}

/// out[x · n + c] = a[x0 · n + c] · w0 + a[x1 · n + c] · w1 for one source row.
void horizontal(const float* src, int n, const std::vector<BilinearTap>& xt, float* out) {
  const auto un = static_cast<std::size_t>(n);
  for (std::size_t x = 0; x < xt.size(); ++x) {
    const BilinearTap& t = xt[x];
    const float* a = src + static_cast<std::size_t>(t.i0) * un;
    const float* b = src + static_cast<std::size_t>(t.i1) * un;
    float* o = out + x * un;
    if (n < 8) {
      for (std::size_t c = 0; c < un; ++c) o[c] = a[c] * t.w0 + b[c] * t.w1;
      continue;
    }
    // Blocks of 8 values (vector multiply-adds); the last block ends at the last channel and may
    // overlap the one before: overlapping lanes compute the same values.
    for (std::size_t c0 = 0; c0 < un; c0 += 8) {
      const std::size_t k = std::min(c0, un - 8);
      std::array<float, 8> v;
      for (std::size_t c = 0; c < 8; ++c) v[c] = a[k + c] * t.w0 + b[k + c] * t.w1;
      std::copy(v.begin(), v.end(), o + k);
    }
  }
}

}  // namespace

void resize_bilinear(const cv::Mat& src, cv::Mat& dst, BilinearResizeScratch* scratch) {
  ensure(src.depth() == CV_32F && dst.type() == src.type() && !src.empty() && !dst.empty() &&
             src.dims == 2 && dst.dims == 2,
         "resize_bilinear: float images of the same channel count expected ({} and {})", src.type(),
         dst.type());
  const int n = src.channels();
  BilinearResizeScratch& sc = *scratch;
  if (sc.src_cols != src.cols || sc.xt.size() != static_cast<std::size_t>(dst.cols)) {
    sc.xt = taps(src.cols, dst.cols);
    sc.src_cols = src.cols;
  }
  if (sc.src_rows != src.rows || sc.yt.size() != static_cast<std::size_t>(dst.rows)) {
    sc.yt = taps(src.rows, dst.rows);
    sc.src_rows = src.rows;
  }
  const std::vector<BilinearTap>&xt = sc.xt, &yt = sc.yt;
  const std::size_t row_len = static_cast<std::size_t>(dst.cols) * static_cast<std::size_t>(n);
  sc.rows.resize(2 * row_len);
  float* buf[2] = {sc.rows.data(), sc.rows.data() + row_len};
  int held[2] = {-1, -1};  // source row held in buf[k] (horizontally resized)
  // Source row s, resized; the buffer replaced is never `keep` (the other tap of the row).
  const auto row = [&](int s, const float* keep) -> const float* {
    for (int k = 0; k < 2; ++k) {
      if (held[k] == s) return buf[k];
    }
    const int k = buf[0] == keep ? 1 : buf[1] == keep ? 0 : (held[0] < held[1] ? 0 : 1);
    horizontal(src.ptr<float>(s), n, xt, buf[k]);
    held[k] = s;
    return buf[k];
  };
  for (int y = 0; y < dst.rows; ++y) {
    const BilinearTap& t = yt[static_cast<std::size_t>(y)];
    const float* r0 = row(t.i0, nullptr);
    const float* r1 = row(t.i1, r0);
    float* o = dst.ptr<float>(y);
    for (std::size_t i = 0; i < row_len; ++i) o[i] = r0[i] * t.w0 + r1[i] * t.w1;
  }
}

}  // namespace semfuse::perception
