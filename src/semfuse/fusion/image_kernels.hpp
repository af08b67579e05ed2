#pragma once
/// Row kernels of ImageFusion (implementation detail, included by image_fusion.cpp only).
/// Fused values of a row live in a padded buffer: `stride` = classes rounded up to 8 floats per
/// pixel, padding lanes 0, so that AVX2 handles up to 8·K classes with K registers per pixel.
/// Builds without AVX2 (or with more than 32 classes) use the portable scalar loops; both follow
/// the same arithmetic rules (round-to-nearest-even quantisation, first index on arg-max ties).

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <new>
#include <type_traits>

#include "semfuse/core/camera.hpp"
#include "semfuse/core/pose.hpp"
#include "semfuse/fusion/image_fusion.hpp"

#if defined(__AVX2__) && defined(__FMA__)
#include <immintrin.h>
#define SEMFUSE_IMAGE_AVX2 1
#endif

namespace semfuse::image_detail {

/// 64-byte aligned storage for the row buffers (aligned AVX loads / stores).
template <typename T>
struct AlignedAllocator {
  using value_type = T;
  AlignedAllocator() = default;
  template <typename U>
  explicit AlignedAllocator(const AlignedAllocator<U>&) {}
  [[nodiscard]] T* allocate(std::size_t n) {
    return static_cast<T*>(::operator new (n * sizeof(T), std::align_val_t{64}));
  }
  void deallocate(T* p, std::size_t) { ::operator delete (p, std::align_val_t{64}); }
  friend bool operator==(const AlignedAllocator&, const AlignedAllocator&) { return true; }
};

/// A rigid transform in single precision, row-major rotation.
struct RigidF {
  float r[9] = {1, 0, 0, 0, 1, 0, 0, 0, 1};
  float t[3] = {0, 0, 0};
  RigidF() = default;
  explicit RigidF(const Pose& pose) {
    const Eigen::Matrix3d R = pose.rotation_matrix();
    for (int i = 0; i < 3; ++i) {
      for (int j = 0; j < 3; ++j) r[3 * i + j] = static_cast<float>(R(i, j));
      t[i] = static_cast<float>(pose.translation()(i));
    }
  }
};

/// A pinhole camera in single precision for vectorised projection (same model as PinholeCamera).
struct CameraF {
  float fx = 1, fy = 1, cx = 0, cy = 0, k1 = 0, k2 = 0, p1 = 0, p2 = 0, k3 = 0;
  float max_r2 = 1e12f;
  int width = 0, height = 0;
  bool distorted = false;
  CameraF() = default;
  explicit CameraF(const PinholeCamera& c)
      : fx(static_cast<float>(c.fx())),
        fy(static_cast<float>(c.fy())),
        cx(static_cast<float>(c.cx())),
        cy(static_cast<float>(c.cy())),
        k1(static_cast<float>(c.distortion().k1)),
        k2(static_cast<float>(c.distortion().k2)),
        p1(static_cast<float>(c.distortion().p1)),
        p2(static_cast<float>(c.distortion().p2)),
        k3(static_cast<float>(c.distortion().k3)),
        max_r2(static_cast<float>(std::min(c.max_normalized_radius2(), 1e12))),
        width(c.width()),
        height(c.height()),
        distorted(!c.distortion().is_zero()) {}

  /// Projects (x, y, z); false behind the camera or beyond the distortion model's radius.
  template <bool kDistorted>
  [[nodiscard]] bool project(float x, float y, float z, float* u, float* v) const {
    const bool front = z > 1e-3f;
    const float iz = 1.f / (front ? z : 1.f);
    float xn = x * iz, yn = y * iz;
    bool ok = front;
    if constexpr (kDistorted) {
      const float r2 = xn * xn + yn * yn;
      ok = ok & (r2 <= max_r2);
      const float radial = 1.f + r2 * (k1 + r2 * (k2 + r2 * k3));
      const float xd = xn * radial + 2.f * p1 * xn * yn + p2 * (r2 + 2.f * xn * xn);
      const float yd = yn * radial + p1 * (r2 + 2.f * yn * yn) + 2.f * p2 * xn * yn;
      xn = xd;
      yn = yd;
    }
    *u = fx * xn + cx;
    *v = fy * yn + cy;
    return ok;
  }
  /// Pixel centre inside the image (the valid range is [−0.5, size − 0.5)).
  [[nodiscard]] bool in_image(float u, float v) const {
    return (u >= -0.5f) & (v >= -0.5f) & (u < static_cast<float>(width) - 0.5f) &
           (v < static_cast<float>(height) - 0.5f);
  }
};

/// Parameters of the blend / finish kernels.
struct BlendParams {
  std::size_t classes = 0;
  std::size_t stride = 0;
  const float* alpha = nullptr;  ///< α_k, stride values (padding 0)
  const float* beta = nullptr;   ///< (1 − α_k) / state scale, stride values (padding 0)
  float scale = 1.f;             ///< state value = round(p · scale) (1 for float storage)
  float depth_tol = 0.1f;
};

/// Occlusion test of the backward warp: the previous frame saw the same surface (or, for a point
/// at infinity, also saw nothing within range).
[[nodiscard]] inline bool depth_consistent(float z_pred, float z_prev, float tol) {
  return z_pred == 0.f ? z_prev == 0.f
                       : (z_prev > 0.f && std::fabs(z_pred - z_prev) <= tol * z_pred);
}

/// One row of depth at the fused resolution; invalid → 0. Returns the number of valid pixels.
template <typename D>
std::size_t gather_depth_row(const D* src, const int* cols, int width, float scale, float zmin,
                             float zmax, float* z, bool contiguous) {
  std::size_t valid = 0;
  if (contiguous) {
    for (int u = 0; u < width; ++u) {
      const float d = static_cast<float>(src[u]) * scale;
      const bool ok = (d >= zmin) & (d <= zmax);  // false for NaN
      z[u] = ok ? d : 0.f;
      valid += ok;
    }
  } else {
    for (int u = 0; u < width; ++u) {
      const float d = static_cast<float>(src[cols[u]]) * scale;
      const bool ok = (d >= zmin) & (d <= zmax);
      z[u] = ok ? d : 0.f;
      valid += ok;
    }
  }
  return valid;
}

template <bool kDistorted>
void warp_row_t(const float* rx, const float* ry, const float* z, int width, const RigidF& T,
                const CameraF& cam, bool infinity, std::int32_t* src, float* z_pred) {
  for (int u = 0; u < width; ++u) {
    const float zu = z[u];
    const bool valid = zu > 0.f;
    const float d = valid ? zu : 1.f;
    const float tf = valid ? 1.f : 0.f;  // a point at infinity moves with the rotation only
    const float x = rx[u] * d, y = ry[u] * d;
    const float qx = T.r[0] * x + T.r[1] * y + T.r[2] * d + tf * T.t[0];
    const float qy = T.r[3] * x + T.r[4] * y + T.r[5] * d + tf * T.t[1];
    const float qz = T.r[6] * x + T.r[7] * y + T.r[8] * d + tf * T.t[2];
    float pu = 0.f, pv = 0.f;
    bool ok = cam.project<kDistorted>(qx, qy, qz, &pu, &pv);
    ok = ok & cam.in_image(pu, pv) & (valid | infinity);
    const int iu = static_cast<int>((ok ? pu : 0.f) + 0.5f);
    const int iv = static_cast<int>((ok ? pv : 0.f) + 0.5f);
    src[u] = ok ? iv * cam.width + iu : -1;
    z_pred[u] = valid ? qz : 0.f;
  }
}

/// Backward warp of one row: index of the previous-frame pixel each pixel maps to (−1: none) and
/// the depth it is predicted to have there (0: point at infinity).
inline void warp_row(const float* rx, const float* ry, const float* z, int width, const RigidF& T,
                     const CameraF& cam, bool infinity, std::int32_t* src, float* z_pred) {
  if (cam.distorted) {
    warp_row_t<true>(rx, ry, z, width, T, cam, infinity, src, z_pred);
  } else {
    warp_row_t<false>(rx, ry, z, width, T, cam, infinity, src, z_pred);
  }
}

template <bool kDistorted>
void project_row_t(const float* rx, const float* ry, const float* z, int width, const RigidF& T,
                   const CameraF& cam, float* tu, float* tv) {
  const float nan = std::numeric_limits<float>::quiet_NaN();
  for (int u = 0; u < width; ++u) {
    const float zu = z[u];
    const float x = rx[u] * zu, y = ry[u] * zu;
    const float qx = T.r[0] * x + T.r[1] * y + T.r[2] * zu + T.t[0];
    const float qy = T.r[3] * x + T.r[4] * y + T.r[5] * zu + T.t[1];
    const float qz = T.r[6] * x + T.r[7] * y + T.r[8] * zu + T.t[2];
    float pu = 0.f, pv = 0.f;
    const bool ok = cam.project<kDistorted>(qx, qy, qz, &pu, &pv) & (zu > 0.f);
    tu[u] = ok ? pu : nan;
    tv[u] = ok ? pv : nan;
  }
}

/// Pixels of one row (with depth) projected into another camera; NaN where there is no depth or
/// the point does not project.
inline void project_row(const float* rx, const float* ry, const float* z, int width,
                        const RigidF& T, const CameraF& cam, float* tu, float* tv) {
  if (cam.distorted) {
    project_row_t<true>(rx, ry, z, width, T, cam, tu, tv);
  } else {
    project_row_t<false>(rx, ry, z, width, T, cam, tu, tv);
  }
}

// ----- Scalar (portable) blend / finish -----

template <typename T>
[[nodiscard]] inline T encode_value(float p, float scale) {
  if constexpr (std::is_same_v<T, float>) {
    return p;
  } else {
    const float q = std::nearbyint(p * scale);  // nearest-even, like cvtps2dq
    return static_cast<T>(std::clamp(q, 0.f, static_cast<float>(std::numeric_limits<T>::max())));
  }
}

template <typename T>
std::size_t blend_row_scalar(const BlendParams& bp, const float* in, int width, const T* prev,
                             const std::int32_t* src, const float* z_pred, const float* prev_depth,
                             float* row) {
  const std::size_t C = bp.classes, S = bp.stride;
  std::size_t count = 0;
  for (int u = 0; u < width; ++u) {
    const float* c = in + static_cast<std::size_t>(u) * C;
    float* r = row + static_cast<std::size_t>(u) * S;
    std::int32_t s = prev != nullptr ? src[u] : -1;
    if (s >= 0 && prev_depth != nullptr &&
        !depth_consistent(z_pred[u], prev_depth[s], bp.depth_tol))
      s = -1;
    if (s >= 0) {
      const T* p = prev + static_cast<std::size_t>(s) * S;
      float sum = 0.f;
      for (std::size_t k = 0; k < C; ++k) {
        r[k] = bp.alpha[k] * c[k] + bp.beta[k] * static_cast<float>(p[k]);
        sum += r[k];
      }
      if (sum > 0.f) {
        const float inv = 1.f / sum;
        for (std::size_t k = 0; k < C; ++k) r[k] *= inv;
      } else {
        for (std::size_t k = 0; k < C; ++k) r[k] = 1.f / static_cast<float>(C);
      }
      ++count;
    } else {
      for (std::size_t k = 0; k < C; ++k) r[k] = c[k];
    }
    for (std::size_t k = C; k < S; ++k) r[k] = 0.f;
  }
  return count;
}

template <typename T>
void finish_row_scalar(const BlendParams& bp, const float* row, int width, T* state, Label* labels,
                       float* out) {
  const std::size_t C = bp.classes, S = bp.stride;
  for (int u = 0; u < width; ++u) {
    const float* r = row + static_cast<std::size_t>(u) * S;
    std::size_t best = 0;
    for (std::size_t k = 1; k < C; ++k) {
      if (r[k] > r[best]) best = k;
    }
    labels[u] = static_cast<Label>(best);
    T* q = state + static_cast<std::size_t>(u) * S;
    for (std::size_t k = 0; k < S; ++k) q[k] = encode_value<T>(r[k], bp.scale);
    if (out != nullptr) std::copy(r, r + C, out + static_cast<std::size_t>(u) * C);
  }
}

#ifdef SEMFUSE_IMAGE_AVX2
// ----- AVX2 blend / finish: K registers of 8 classes per pixel -----

inline __m256i tail_mask(int lanes) {
  return _mm256_cmpgt_epi32(_mm256_set1_epi32(lanes), _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7));
}

inline float hsum(__m256 v) {
  __m128 s = _mm_add_ps(_mm256_castps256_ps128(v), _mm256_extractf128_ps(v, 1));
  s = _mm_add_ps(s, _mm_movehl_ps(s, s));
  s = _mm_add_ss(s, _mm_movehdup_ps(s));
  return _mm_cvtss_f32(s);
}

inline __m256 hmax_broadcast(__m256 v) {
  v = _mm256_max_ps(v, _mm256_permute2f128_ps(v, v, 1));
  v = _mm256_max_ps(v, _mm256_permute_ps(v, _MM_SHUFFLE(1, 0, 3, 2)));
  return _mm256_max_ps(v, _mm256_permute_ps(v, _MM_SHUFFLE(2, 3, 0, 1)));
}

template <typename T>
inline __m256 decode8(const T* p) {
  if constexpr (std::is_same_v<T, std::uint8_t>) {
    return _mm256_cvtepi32_ps(
        _mm256_cvtepu8_epi32(_mm_loadl_epi64(reinterpret_cast<const __m128i*>(p))));
  } else if constexpr (std::is_same_v<T, std::uint16_t>) {
    return _mm256_cvtepi32_ps(
        _mm256_cvtepu16_epi32(_mm_loadu_si128(reinterpret_cast<const __m128i*>(p))));
  } else {
    return _mm256_loadu_ps(p);
  }
}

template <typename T>
inline void encode8(T* q, __m256 x, __m256 scale) {
  if constexpr (std::is_same_v<T, float>) {
    _mm256_storeu_ps(q, x);
  } else {
    const __m256i i = _mm256_cvtps_epi32(_mm256_mul_ps(x, scale));
    const __m128i w = _mm_packus_epi32(_mm256_castsi256_si128(i), _mm256_extracti128_si256(i, 1));
    if constexpr (std::is_same_v<T, std::uint8_t>) {
      _mm_storel_epi64(reinterpret_cast<__m128i*>(q), _mm_packus_epi16(w, w));
    } else {
      _mm_storeu_si128(reinterpret_cast<__m128i*>(q), w);
    }
  }
}

template <int K, typename T>
std::size_t blend_row_avx(const BlendParams& bp, const float* in, int width, const T* prev,
                          const std::int32_t* src, const float* z_pred, const float* prev_depth,
                          float* row) {
  constexpr int S = 8 * K;
  const int C = static_cast<int>(bp.classes);
  const __m256i tail = tail_mask(C - 8 * (K - 1));
  __m256 a[K], b[K];
  for (int k = 0; k < K; ++k) {
    a[k] = _mm256_load_ps(bp.alpha + 8 * k);
    b[k] = _mm256_load_ps(bp.beta + 8 * k);
  }
  const __m256 uniform =
      _mm256_blendv_ps(_mm256_setzero_ps(), _mm256_set1_ps(1.f / C), _mm256_castsi256_ps(tail));
  std::size_t count = 0;
  for (int u = 0; u < width; ++u) {
    const float* c = in + static_cast<std::size_t>(u) * C;
    __m256 x[K];
    for (int k = 0; k + 1 < K; ++k) x[k] = _mm256_loadu_ps(c + 8 * k);
    x[K - 1] = _mm256_maskload_ps(c + 8 * (K - 1), tail);
    std::int32_t s = prev != nullptr ? src[u] : -1;
    if (s >= 0 && prev_depth != nullptr &&
        !depth_consistent(z_pred[u], prev_depth[s], bp.depth_tol))
      s = -1;
    if (s >= 0) {
      const T* p = prev + static_cast<std::size_t>(s) * S;
      for (int k = 0; k < K; ++k)
        x[k] = _mm256_fmadd_ps(a[k], x[k], _mm256_mul_ps(b[k], decode8(p + 8 * k)));
      __m256 sum = x[0];
      for (int k = 1; k < K; ++k) sum = _mm256_add_ps(sum, x[k]);
      const float total = hsum(sum);
      if (total > 0.f) {
        const __m256 inv = _mm256_set1_ps(1.f / total);
        for (int k = 0; k < K; ++k) x[k] = _mm256_mul_ps(x[k], inv);
      } else {
        for (int k = 0; k < K; ++k) x[k] = k + 1 < K ? _mm256_set1_ps(1.f / C) : uniform;
      }
      ++count;
    }
    float* r = row + static_cast<std::size_t>(u) * S;
    for (int k = 0; k < K; ++k) _mm256_store_ps(r + 8 * k, x[k]);
  }
  return count;
}

template <int K, typename T>
void finish_row_avx(const BlendParams& bp, const float* row, int width, T* state, Label* labels,
                    float* out) {
  constexpr int S = 8 * K;
  const int C = static_cast<int>(bp.classes);
  const __m256i tail = tail_mask(C - 8 * (K - 1));
  const __m256 scale = _mm256_set1_ps(bp.scale);
  for (int u = 0; u < width; ++u) {
    const float* r = row + static_cast<std::size_t>(u) * S;
    __m256 x[K];
    for (int k = 0; k < K; ++k) x[k] = _mm256_load_ps(r + 8 * k);
    // Arg-max: first lane equal to the maximum (padding lanes are 0 < max).
    __m256 mx = x[0];
    for (int k = 1; k < K; ++k) mx = _mm256_max_ps(mx, x[k]);
    mx = hmax_broadcast(mx);
    std::uint32_t bits = 0;
    for (int k = 0; k < K; ++k) {
      bits |= static_cast<std::uint32_t>(_mm256_movemask_ps(_mm256_cmp_ps(x[k], mx, _CMP_EQ_OQ)))
              << (8 * k);
    }
    labels[u] = static_cast<Label>(bits != 0 ? __builtin_ctz(bits) : 0);
    T* q = state + static_cast<std::size_t>(u) * S;
    for (int k = 0; k < K; ++k) encode8(q + 8 * k, x[k], scale);
    if (out != nullptr) {
      float* o = out + static_cast<std::size_t>(u) * C;
      for (int k = 0; k + 1 < K; ++k) _mm256_storeu_ps(o + 8 * k, x[k]);
      // A full store spills into the next pixel, which is written next; not past the row end.
      if ((width - u) * C >= 8 * K) {
        _mm256_storeu_ps(o + 8 * (K - 1), x[K - 1]);
      } else {
        _mm256_maskstore_ps(o + 8 * (K - 1), tail, x[K - 1]);
      }
    }
  }
}
#endif

template <typename T>
std::size_t blend_row_typed(const BlendParams& bp, const float* in, int width, const void* prev,
                            const std::int32_t* src, const float* z_pred, const float* prev_depth,
                            float* row) {
  const T* p = static_cast<const T*>(prev);
#ifdef SEMFUSE_IMAGE_AVX2
  switch (bp.stride / 8) {
    case 1:
      return blend_row_avx<1, T>(bp, in, width, p, src, z_pred, prev_depth, row);
    case 2:
      return blend_row_avx<2, T>(bp, in, width, p, src, z_pred, prev_depth, row);
    case 3:
      return blend_row_avx<3, T>(bp, in, width, p, src, z_pred, prev_depth, row);
    case 4:
      return blend_row_avx<4, T>(bp, in, width, p, src, z_pred, prev_depth, row);
    default:
      break;
  }
#endif
  return blend_row_scalar<T>(bp, in, width, p, src, z_pred, prev_depth, row);
}

template <typename T>
void finish_row_typed(const BlendParams& bp, const float* row, int width, void* state,
                      Label* labels, float* out) {
  T* q = static_cast<T*>(state);
#ifdef SEMFUSE_IMAGE_AVX2
  switch (bp.stride / 8) {
    case 1:
      return finish_row_avx<1, T>(bp, row, width, q, labels, out);
    case 2:
      return finish_row_avx<2, T>(bp, row, width, q, labels, out);
    case 3:
      return finish_row_avx<3, T>(bp, row, width, q, labels, out);
    case 4:
      return finish_row_avx<4, T>(bp, row, width, q, labels, out);
    default:
      break;
  }
#endif
  finish_row_scalar<T>(bp, row, width, q, labels, out);
}

/// Eq. 4 for one row into the padded row buffer; `prev` null = no history. Returns how many
/// pixels were blended with history.
inline std::size_t blend_row(ImageStateStorage storage, const BlendParams& bp, const float* in,
                             int width, const void* prev, const std::int32_t* src,
                             const float* z_pred, const float* prev_depth, float* row) {
  switch (storage) {
    case ImageStateStorage::kUint8:
      return blend_row_typed<std::uint8_t>(bp, in, width, prev, src, z_pred, prev_depth, row);
    case ImageStateStorage::kUint16:
      return blend_row_typed<std::uint16_t>(bp, in, width, prev, src, z_pred, prev_depth, row);
    case ImageStateStorage::kFloat32:
      break;
  }
  return blend_row_typed<float>(bp, in, width, prev, src, z_pred, prev_depth, row);
}

/// Labels, compact state and (when `out` is set) the float output of one finished row.
inline void finish_row(ImageStateStorage storage, const BlendParams& bp, const float* row,
                       int width, void* state, Label* labels, float* out) {
  switch (storage) {
    case ImageStateStorage::kUint8:
      return finish_row_typed<std::uint8_t>(bp, row, width, state, labels, out);
    case ImageStateStorage::kUint16:
      return finish_row_typed<std::uint16_t>(bp, row, width, state, labels, out);
    case ImageStateStorage::kFloat32:
      break;
  }
  finish_row_typed<float>(bp, row, width, state, labels, out);
}

}  // namespace semfuse::image_detail
