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
#include "semfuse/core/detection.hpp"
#include "semfuse/core/pose.hpp"
#include "semfuse/fusion/image_fusion.hpp"

#if defined(__AVX2__) && defined(__FMA__)
#include <immintrin.h>
#define SEMFUSE_IMAGE_AVX2 1
#endif

namespace semfuse::fusion::simd {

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
};

/// Occlusion test of the backward warp: the previous frame saw the same surface (or, for a point
/// at infinity, also saw nothing within range).
[[nodiscard]] inline bool depth_consistent(float z_pred, float z_prev, float tol) {
  return z_pred == 0.f ? z_prev == 0.f
                       : (z_prev > 0.f && std::fabs(z_pred - z_prev) <= tol * z_pred);
}

/// One row of depth at the fused resolution; invalid → 0. Returns the number of valid pixels.
template <typename D>
std::size_t gather_depth_row(const D* __restrict src, const int* __restrict cols, int width,
                             float scale, float zmin, float zmax, float* __restrict z,
                             bool contiguous) {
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
void warp_row_t(const float* __restrict rx, const float* __restrict ry, const float* __restrict z,
                int width, const RigidF& T, const CameraF& camera, bool infinity,
                std::int32_t* __restrict src, float* __restrict z_pred) {
  // Locals, so that the compiler knows the stores below cannot change them (vectorisation).
  const RigidF t = T;
  const CameraF cam = camera;
  const int cam_width = cam.width;
  for (int u = 0; u < width; ++u) {
    const float zu = z[u];
    const bool valid = zu > 0.f;
    const float d = valid ? zu : 1.f;
    const float tf = valid ? 1.f : 0.f;  // a point at infinity moves with the rotation only
    const float x = rx[u] * d, y = ry[u] * d;
    const float qx = t.r[0] * x + t.r[1] * y + t.r[2] * d + tf * t.t[0];
    const float qy = t.r[3] * x + t.r[4] * y + t.r[5] * d + tf * t.t[1];
    const float qz = t.r[6] * x + t.r[7] * y + t.r[8] * d + tf * t.t[2];
    float pu = 0.f, pv = 0.f;
    bool ok = cam.project<kDistorted>(qx, qy, qz, &pu, &pv);
    ok = ok & cam.in_image(pu, pv) & (valid | infinity);
    const int iu = static_cast<int>((ok ? pu : 0.f) + 0.5f);
    const int iv = static_cast<int>((ok ? pv : 0.f) + 0.5f);
    src[u] = ok ? iv * cam_width + iu : -1;
    z_pred[u] = valid ? qz : 0.f;
  }
}

#ifdef SEMFUSE_IMAGE_AVX2
/// 8 points (x, y, z) → pixels with the camera model of CameraF::project; `ok` lanes all-ones.
template <bool kDistorted>
inline void project8(const CameraF& cam, __m256 qx, __m256 qy, __m256 qz, __m256* pu, __m256* pv,
                     __m256* ok) {
  const __m256 one = _mm256_set1_ps(1.f);
  const __m256 front = _mm256_cmp_ps(qz, _mm256_set1_ps(1e-3f), _CMP_GT_OQ);
  const __m256 iz = _mm256_div_ps(one, _mm256_blendv_ps(one, qz, front));
  __m256 xn = _mm256_mul_ps(qx, iz), yn = _mm256_mul_ps(qy, iz);
  *ok = front;
  if constexpr (kDistorted) {
    const __m256 r2 = _mm256_fmadd_ps(xn, xn, _mm256_mul_ps(yn, yn));
    *ok = _mm256_and_ps(*ok, _mm256_cmp_ps(r2, _mm256_set1_ps(cam.max_r2), _CMP_LE_OQ));
    const __m256 radial = _mm256_fmadd_ps(
        r2,
        _mm256_fmadd_ps(r2, _mm256_fmadd_ps(r2, _mm256_set1_ps(cam.k3), _mm256_set1_ps(cam.k2)),
                        _mm256_set1_ps(cam.k1)),
        one);
    const __m256 xy = _mm256_mul_ps(xn, yn);
    const __m256 two_p1 = _mm256_set1_ps(2.f * cam.p1), two_p2 = _mm256_set1_ps(2.f * cam.p2);
    const __m256 two = _mm256_set1_ps(2.f);
    const __m256 xd = _mm256_fmadd_ps(
        xn, radial,
        _mm256_fmadd_ps(two_p1, xy,
                        _mm256_mul_ps(_mm256_set1_ps(cam.p2),
                                      _mm256_fmadd_ps(two, _mm256_mul_ps(xn, xn), r2))));
    const __m256 yd = _mm256_fmadd_ps(
        yn, radial,
        _mm256_fmadd_ps(_mm256_set1_ps(cam.p1), _mm256_fmadd_ps(two, _mm256_mul_ps(yn, yn), r2),
                        _mm256_mul_ps(two_p2, xy)));
    xn = xd;
    yn = yd;
  }
  *pu = _mm256_fmadd_ps(_mm256_set1_ps(cam.fx), xn, _mm256_set1_ps(cam.cx));
  *pv = _mm256_fmadd_ps(_mm256_set1_ps(cam.fy), yn, _mm256_set1_ps(cam.cy));
}

/// q = R·(x, y, z) + tf·t for 8 points.
inline void transform8(const RigidF& T, __m256 x, __m256 y, __m256 z, __m256 tf, __m256* qx,
                       __m256* qy, __m256* qz) {
  __m256* q[3] = {qx, qy, qz};
  for (int i = 0; i < 3; ++i) {
    *q[i] = _mm256_fmadd_ps(
        _mm256_set1_ps(T.r[3 * i]), x,
        _mm256_fmadd_ps(_mm256_set1_ps(T.r[3 * i + 1]), y,
                        _mm256_fmadd_ps(_mm256_set1_ps(T.r[3 * i + 2]), z,
                                        _mm256_mul_ps(tf, _mm256_set1_ps(T.t[i])))));
  }
}

/// warp_row_t for the first width − width % 8 pixels; returns how many it did.
template <bool kDistorted>
int warp_row_avx(const float* rx, const float* ry, const float* z, int width, const RigidF& T,
                 const CameraF& cam, bool infinity, std::int32_t* src, float* z_pred) {
  const __m256 zero = _mm256_setzero_ps(), one = _mm256_set1_ps(1.f), half = _mm256_set1_ps(0.5f);
  const __m256 lo = _mm256_set1_ps(-0.5f);
  const __m256 u_hi = _mm256_set1_ps(static_cast<float>(cam.width) - 0.5f);
  const __m256 v_hi = _mm256_set1_ps(static_cast<float>(cam.height) - 0.5f);
  const __m256i stride = _mm256_set1_epi32(cam.width), none = _mm256_set1_epi32(-1);
  int u = 0;
  for (; u + 8 <= width; u += 8) {
    const __m256 zu = _mm256_loadu_ps(z + u);
    const __m256 valid = _mm256_cmp_ps(zu, zero, _CMP_GT_OQ);
    const __m256 d = _mm256_blendv_ps(one, zu, valid);
    const __m256 tf = _mm256_and_ps(valid, one);  // a point at infinity only rotates
    __m256 qx, qy, qz, pu, pv, ok;
    transform8(T, _mm256_mul_ps(_mm256_loadu_ps(rx + u), d),
               _mm256_mul_ps(_mm256_loadu_ps(ry + u), d), d, tf, &qx, &qy, &qz);
    project8<kDistorted>(cam, qx, qy, qz, &pu, &pv, &ok);
    ok = _mm256_and_ps(
        ok, _mm256_and_ps(_mm256_cmp_ps(pu, lo, _CMP_GE_OQ), _mm256_cmp_ps(pv, lo, _CMP_GE_OQ)));
    ok = _mm256_and_ps(ok, _mm256_and_ps(_mm256_cmp_ps(pu, u_hi, _CMP_LT_OQ),
                                         _mm256_cmp_ps(pv, v_hi, _CMP_LT_OQ)));
    if (!infinity) ok = _mm256_and_ps(ok, valid);
    const __m256i iu = _mm256_cvttps_epi32(_mm256_add_ps(_mm256_and_ps(ok, pu), half));
    const __m256i iv = _mm256_cvttps_epi32(_mm256_add_ps(_mm256_and_ps(ok, pv), half));
    const __m256i idx = _mm256_add_epi32(_mm256_mullo_epi32(iv, stride), iu);
    _mm256_storeu_si256(reinterpret_cast<__m256i*>(src + u),
                        _mm256_blendv_epi8(none, idx, _mm256_castps_si256(ok)));
    _mm256_storeu_ps(z_pred + u, _mm256_and_ps(valid, qz));
  }
  return u;
}

/// project_row_t for the first width − width % 8 pixels; returns how many it did.
template <bool kDistorted>
int project_row_avx(const float* rx, const float* ry, const float* z, int width, const RigidF& T,
                    const CameraF& cam, float* tu, float* tv) {
  const __m256 zero = _mm256_setzero_ps(), one = _mm256_set1_ps(1.f);
  const __m256 nan = _mm256_set1_ps(std::numeric_limits<float>::quiet_NaN());
  int u = 0;
  for (; u + 8 <= width; u += 8) {
    const __m256 zu = _mm256_loadu_ps(z + u);
    __m256 qx, qy, qz, pu, pv, ok;
    transform8(T, _mm256_mul_ps(_mm256_loadu_ps(rx + u), zu),
               _mm256_mul_ps(_mm256_loadu_ps(ry + u), zu), zu, one, &qx, &qy, &qz);
    project8<kDistorted>(cam, qx, qy, qz, &pu, &pv, &ok);
    ok = _mm256_and_ps(ok, _mm256_cmp_ps(zu, zero, _CMP_GT_OQ));
    _mm256_storeu_ps(tu + u, _mm256_blendv_ps(nan, pu, ok));
    _mm256_storeu_ps(tv + u, _mm256_blendv_ps(nan, pv, ok));
  }
  return u;
}
#endif

/// Occlusion test for a row of warp targets: src[u] becomes −1 where the previous frame's depth
/// at the target disagrees with the predicted depth (see depth_consistent()).
inline void occlusion_test_row(const float* __restrict prev_depth, const float* __restrict z_pred,
                               int width, float tol, std::int32_t* __restrict src) {
  int u = 0;
#ifdef SEMFUSE_IMAGE_AVX2
  const __m256 zero = _mm256_setzero_ps(), vtol = _mm256_set1_ps(tol);
  const __m256 abs_mask = _mm256_castsi256_ps(_mm256_set1_epi32(0x7fffffff));
  const __m256i none = _mm256_set1_epi32(-1);
  for (; u + 8 <= width; u += 8) {
    const __m256i idx = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(src + u));
    const __m256i has = _mm256_cmpgt_epi32(idx, none);
    const __m256 zp = _mm256_mask_i32gather_ps(zero, prev_depth, _mm256_and_si256(idx, has),
                                               _mm256_castsi256_ps(has), 4);
    const __m256 zq = _mm256_loadu_ps(z_pred + u);
    const __m256 at_inf =
        _mm256_and_ps(_mm256_cmp_ps(zq, zero, _CMP_EQ_OQ), _mm256_cmp_ps(zp, zero, _CMP_EQ_OQ));
    const __m256 close = _mm256_and_ps(
        _mm256_and_ps(_mm256_cmp_ps(zq, zero, _CMP_GT_OQ), _mm256_cmp_ps(zp, zero, _CMP_GT_OQ)),
        _mm256_cmp_ps(_mm256_and_ps(_mm256_sub_ps(zq, zp), abs_mask), _mm256_mul_ps(vtol, zq),
                      _CMP_LE_OQ));
    const __m256i keep = _mm256_and_si256(has, _mm256_castps_si256(_mm256_or_ps(at_inf, close)));
    _mm256_storeu_si256(reinterpret_cast<__m256i*>(src + u), _mm256_blendv_epi8(none, idx, keep));
  }
#endif
  for (; u < width; ++u) {
    if (src[u] >= 0 && !depth_consistent(z_pred[u], prev_depth[src[u]], tol)) src[u] = -1;
  }
}

/// warp_row() without the occlusion test.
inline void warp_targets_row(const float* rx, const float* ry, const float* z, int width,
                             const RigidF& T, const CameraF& cam, bool infinity, std::int32_t* src,
                             float* z_pred) {
  int done = 0;
#ifdef SEMFUSE_IMAGE_AVX2
  done = cam.distorted ? warp_row_avx<true>(rx, ry, z, width, T, cam, infinity, src, z_pred)
                       : warp_row_avx<false>(rx, ry, z, width, T, cam, infinity, src, z_pred);
#endif
  if (cam.distorted) {
    warp_row_t<true>(rx + done, ry + done, z + done, width - done, T, cam, infinity, src + done,
                     z_pred + done);
  } else {
    warp_row_t<false>(rx + done, ry + done, z + done, width - done, T, cam, infinity, src + done,
                      z_pred + done);
  }
}

/// Backward warp of one row: index of the previous-frame pixel each pixel maps to (−1: none),
/// with the occlusion test against the previous depth when `prev_depth` is set. `z_pred` gets the
/// depth each pixel is predicted to have in the previous frame (0: point at infinity).
inline void warp_row(const float* rx, const float* ry, const float* z, int width, const RigidF& T,
                     const CameraF& cam, bool infinity, const float* prev_depth, float tol,
                     std::int32_t* src, float* z_pred) {
  warp_targets_row(rx, ry, z, width, T, cam, infinity, src, z_pred);
  if (prev_depth != nullptr) occlusion_test_row(prev_depth, z_pred, width, tol, src);
}

template <bool kDistorted>
void project_row_t(const float* __restrict rx, const float* __restrict ry,
                   const float* __restrict z, int width, const RigidF& T, const CameraF& camera,
                   float* __restrict tu, float* __restrict tv) {
  const RigidF t = T;
  const CameraF cam = camera;
  const float nan = std::numeric_limits<float>::quiet_NaN();
  for (int u = 0; u < width; ++u) {
    const float zu = z[u];
    const float x = rx[u] * zu, y = ry[u] * zu;
    const float qx = t.r[0] * x + t.r[1] * y + t.r[2] * zu + t.t[0];
    const float qy = t.r[3] * x + t.r[4] * y + t.r[5] * zu + t.t[1];
    const float qz = t.r[6] * x + t.r[7] * y + t.r[8] * zu + t.t[2];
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
  int done = 0;
#ifdef SEMFUSE_IMAGE_AVX2
  done = cam.distorted ? project_row_avx<true>(rx, ry, z, width, T, cam, tu, tv)
                       : project_row_avx<false>(rx, ry, z, width, T, cam, tu, tv);
#endif
  if (cam.distorted) {
    project_row_t<true>(rx + done, ry + done, z + done, width - done, T, cam, tu + done, tv + done);
  } else {
    project_row_t<false>(rx + done, ry + done, z + done, width - done, T, cam, tu + done,
                         tv + done);
  }
}

/// Indices u of a row whose (tu, tv) lies in `box` (NaN never does); returns how many.
inline int select_in_box_row(const float* __restrict tu, const float* __restrict tv, int width,
                             const Box2f& box, int* __restrict selected) {
  int n = 0, u = 0;
#ifdef SEMFUSE_IMAGE_AVX2
  const __m256 x0 = _mm256_set1_ps(box.x0), x1 = _mm256_set1_ps(box.x1);
  const __m256 y0 = _mm256_set1_ps(box.y0), y1 = _mm256_set1_ps(box.y1);
  for (; u + 8 <= width; u += 8) {
    const __m256 a = _mm256_loadu_ps(tu + u), b = _mm256_loadu_ps(tv + u);
    const __m256 in = _mm256_and_ps(
        _mm256_and_ps(_mm256_cmp_ps(a, x0, _CMP_GE_OQ), _mm256_cmp_ps(a, x1, _CMP_LT_OQ)),
        _mm256_and_ps(_mm256_cmp_ps(b, y0, _CMP_GE_OQ), _mm256_cmp_ps(b, y1, _CMP_LT_OQ)));
    for (unsigned bits = static_cast<unsigned>(_mm256_movemask_ps(in)); bits != 0;
         bits &= bits - 1) {
      selected[n++] = u + __builtin_ctz(bits);
    }
  }
#endif
  for (; u < width; ++u) {
    if (box.contains(tu[u], tv[u])) selected[n++] = u;
  }
  return n;
}

/// Adds one box (label, weight w) to a pixel's composed eq. 5 terms; `first` starts them.
inline void compose_detection(float* __restrict add, float* __restrict scale, bool first,
                              std::size_t stride, Label label, float w) {
  const float keep = 1.f - w;
  if (first) {  // add = w·onehot(label), scale = 1 − w
#ifdef SEMFUSE_IMAGE_AVX2
    for (std::size_t c = 0; c < stride; c += 8) _mm256_store_ps(add + c, _mm256_setzero_ps());
#else
    std::fill(add, add + stride, 0.f);
#endif
    add[label] = w;
    *scale = keep;
    return;
  }
#ifdef SEMFUSE_IMAGE_AVX2
  const __m256 k = _mm256_set1_ps(keep);
  for (std::size_t c = 0; c < stride; c += 8) {
    _mm256_store_ps(add + c, _mm256_mul_ps(_mm256_load_ps(add + c), k));
  }
#else
  for (std::size_t c = 0; c < stride; ++c) add[c] *= keep;
#endif
  add[label] += w;
  *scale *= keep;
}

// ----- Per-row fusion: eq. 4 blend, eq. 5 boxes, labels, state, float output -----

/// The detections of one row, composed per pixel: applying eq. 5 for boxes (w_1, l_1) ...
/// (w_m, l_m) in order is c ← scale·c + add with scale = Π(1 − w_i) and add the composed one-hot
/// terms, so that the main loop needs one multiply-add per touched pixel.
struct RowDetections {
  const std::uint8_t* flags = nullptr;  ///< non-zero: the pixel has detections
  const float* scale = nullptr;         ///< per pixel
  const float* add = nullptr;           ///< per pixel, stride values
};

/// Everything fuse_row() reads and writes for one row.
struct RowIo {
  const float* in = nullptr;  ///< current probabilities, stride `classes` per pixel
  int width = 0;
  const void* prev = nullptr;         ///< previous state (null: no history)
  const std::int32_t* src = nullptr;  ///< previous-frame pixel per pixel
  RowDetections det;
  void* state = nullptr;  ///< this row of the new state
  Label* labels = nullptr;
  float* out = nullptr;  ///< float output, stride `classes` (null: none)
};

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
std::size_t fuse_row_scalar(const BlendParams& bp, const RowIo& io) {
  const std::size_t C = bp.classes, S = bp.stride;
  const T* prev = static_cast<const T*>(io.prev);
  T* state = static_cast<T*>(io.state);
  std::size_t count = 0;
  float r[256];
  for (int u = 0; u < io.width; ++u) {
    const float* c = io.in + static_cast<std::size_t>(u) * C;
    const std::int32_t s = prev != nullptr ? io.src[u] : -1;
    if (s >= 0) {  // eq. 4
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
    if (io.det.flags[u] != 0) {  // eq. 5
      const float sc = io.det.scale[u];
      const float* a = io.det.add + static_cast<std::size_t>(u) * S;
      for (std::size_t k = 0; k < C; ++k) r[k] = r[k] * sc + a[k];
    }
    std::size_t best = 0;
    for (std::size_t k = 1; k < C; ++k) {
      if (r[k] > r[best]) best = k;
    }
    io.labels[u] = static_cast<Label>(best);
    T* q = state + static_cast<std::size_t>(u) * S;
    for (std::size_t k = 0; k < C; ++k) q[k] = encode_value<T>(r[k], bp.scale);
    for (std::size_t k = C; k < S; ++k) q[k] = T(0);
    if (io.out != nullptr) std::copy(r, r + C, io.out + static_cast<std::size_t>(u) * C);
  }
  return count;
}

#ifdef SEMFUSE_IMAGE_AVX2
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

/// Stores K registers of probabilities as K·8 state values.
template <int K, typename T>
inline void encode_state(T* q, const __m256* x, __m256 scale) {
  if constexpr (std::is_same_v<T, float>) {
    for (int k = 0; k < K; ++k) _mm256_storeu_ps(q + 8 * k, x[k]);
  } else {
    __m128i w[K];
    for (int k = 0; k < K; ++k) {
      const __m256i i = _mm256_cvtps_epi32(_mm256_mul_ps(x[k], scale));
      w[k] = _mm_packus_epi32(_mm256_castsi256_si128(i), _mm256_extracti128_si256(i, 1));
    }
    if constexpr (std::is_same_v<T, std::uint16_t>) {
      for (int k = 0; k < K; ++k) _mm_storeu_si128(reinterpret_cast<__m128i*>(q + 8 * k), w[k]);
    } else {
      int k = 0;
      for (; k + 2 <= K; k += 2) {  // two registers → one 16-byte store
        _mm_storeu_si128(reinterpret_cast<__m128i*>(q + 8 * k), _mm_packus_epi16(w[k], w[k + 1]));
      }
      if (k < K) {
        _mm_storel_epi64(reinterpret_cast<__m128i*>(q + 8 * k), _mm_packus_epi16(w[k], w[k]));
      }
    }
  }
}

template <int K, typename T>
std::size_t fuse_row_avx(const BlendParams& bp, const RowIo& io) {
  constexpr int S = 8 * K;
  const int C = static_cast<int>(bp.classes);
  const int W = io.width;
  // Locals: the label stores (bytes) could alias any field of io for the compiler.
  const float* __restrict in = io.in;
  const T* __restrict prev = static_cast<const T*>(io.prev);
  const std::int32_t* __restrict src = io.src;
  const std::uint8_t* __restrict det_flags = io.det.flags;
  const float* __restrict det_scale = io.det.scale;
  const float* __restrict det_add = io.det.add;
  T* __restrict state = static_cast<T*>(io.state);
  Label* __restrict labels = io.labels;
  float* __restrict out = io.out;
  const __m256i tail = tail_mask(C - 8 * (K - 1));
  const __m256 tail_ps = _mm256_castsi256_ps(tail);
  __m256 a[K], b[K];
  for (int k = 0; k < K; ++k) {
    a[k] = _mm256_load_ps(bp.alpha + 8 * k);
    b[k] = _mm256_load_ps(bp.beta + 8 * k);
  }
  const __m256 scale = _mm256_set1_ps(bp.scale);
  const __m256 uniform = _mm256_set1_ps(1.f / static_cast<float>(C));
  std::size_t count = 0;
  for (int u = 0; u < W; ++u) {
    // A full load / store of the last register reaches into the next pixel: fine inside the
    // row (masked on load, overwritten on store), masked at its end.
    const bool full = (W - u) * C >= S;
    const float* c = in + static_cast<std::size_t>(u) * C;
    __m256 x[K];
    for (int k = 0; k + 1 < K; ++k) x[k] = _mm256_loadu_ps(c + 8 * k);
    x[K - 1] = full ? _mm256_and_ps(_mm256_loadu_ps(c + 8 * (K - 1)), tail_ps)
                    : _mm256_maskload_ps(c + 8 * (K - 1), tail);
    const std::int32_t s = prev != nullptr ? src[u] : -1;
    if (s >= 0) {  // eq. 4, renormalised (per-class α does not keep the sum)
      const T* p = prev + static_cast<std::size_t>(s) * S;
      for (int k = 0; k < K; ++k) {
        x[k] = _mm256_fmadd_ps(a[k], x[k], _mm256_mul_ps(b[k], decode8(p + 8 * k)));
      }
      __m256 sum = x[0];
      for (int k = 1; k < K; ++k) sum = _mm256_add_ps(sum, x[k]);
      const float total = hsum(sum);
      if (total > 0.f) {
        const __m256 inv = _mm256_set1_ps(1.f / total);
        for (int k = 0; k < K; ++k) x[k] = _mm256_mul_ps(x[k], inv);
      } else {
        for (int k = 0; k < K; ++k) x[k] = _mm256_and_ps(uniform, k + 1 < K ? uniform : tail_ps);
      }
      ++count;
    }
    if (det_flags[u] != 0) {  // eq. 5, composed
      const __m256 sc = _mm256_set1_ps(det_scale[u]);
      const float* add = det_add + static_cast<std::size_t>(u) * S;
      for (int k = 0; k < K; ++k) x[k] = _mm256_fmadd_ps(x[k], sc, _mm256_load_ps(add + 8 * k));
    }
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
    encode_state<K, T>(state + static_cast<std::size_t>(u) * S, x, scale);
    if (out != nullptr) {
      float* o = out + static_cast<std::size_t>(u) * C;
      for (int k = 0; k + 1 < K; ++k) _mm256_storeu_ps(o + 8 * k, x[k]);
      if (full) {
        _mm256_storeu_ps(o + 8 * (K - 1), x[K - 1]);
      } else {
        _mm256_maskstore_ps(o + 8 * (K - 1), tail, x[K - 1]);
      }
    }
  }
  return count;
}
#endif

#ifdef SEMFUSE_IMAGE_AVX2
/// Per-128-bit-lane reduction of 4 vectors with `op`, then across the two lanes: the 4 results
/// (one per vector) in an xmm. Shared by the sums (renormalisation) and the maxima (arg-max).
template <typename Op>
inline __m128 reduce4(__m256 v0, __m256 v1, __m256 v2, __m256 v3, Op op) {
  const __m256 a = op(_mm256_unpacklo_ps(v0, v1), _mm256_unpackhi_ps(v0, v1));
  const __m256 b = op(_mm256_unpacklo_ps(v2, v3), _mm256_unpackhi_ps(v2, v3));
  const __m256 c =
      op(_mm256_castpd_ps(_mm256_unpacklo_pd(_mm256_castps_pd(a), _mm256_castps_pd(b))),
         _mm256_castpd_ps(_mm256_unpackhi_pd(_mm256_castps_pd(a), _mm256_castps_pd(b))));
  return _mm256_castps256_ps128(
      op(c, _mm256_castps128_ps256(_mm256_extractf128_ps(c, 1))));  // upper half unused
}

/// fuse_row_avx<2, T> (9–16 classes, the common case) on batches of 4 pixels, so that the
/// horizontal sums and maxima of 4 pixels share one reduction tree.
template <typename T>
std::size_t fuse_row_avx2_batched(const BlendParams& bp, const RowIo& io) {
  constexpr int S = 16;
  const int C = static_cast<int>(bp.classes);
  const int W = io.width;
  const float* __restrict in = io.in;
  const T* __restrict prev = static_cast<const T*>(io.prev);
  const std::int32_t* __restrict src = io.src;
  const std::uint8_t* __restrict det_flags = io.det.flags;
  const float* __restrict det_scale = io.det.scale;
  const float* __restrict det_add = io.det.add;
  T* __restrict state = static_cast<T*>(io.state);
  Label* __restrict labels = io.labels;
  float* __restrict out = io.out;
  const __m256 tail_ps = _mm256_castsi256_ps(tail_mask(C - 8));
  const __m256 a0 = _mm256_load_ps(bp.alpha), a1 = _mm256_load_ps(bp.alpha + 8);
  const __m256 b0 = _mm256_load_ps(bp.beta), b1 = _mm256_load_ps(bp.beta + 8);
  const __m256 scale = _mm256_set1_ps(bp.scale);
  const __m256 uniform = _mm256_set1_ps(1.f / static_cast<float>(C));
  const __m128 one = _mm_set1_ps(1.f);
  const __m128i lane_bit = _mm_setr_epi32(1, 2, 4, 8);
  const auto add = [](__m256 x, __m256 y) { return _mm256_add_ps(x, y); };
  const auto max = [](__m256 x, __m256 y) { return _mm256_max_ps(x, y); };
  const auto lane = [](__m128 v, int p) {
    return _mm256_permutevar8x32_ps(_mm256_castps128_ps256(v), _mm256_set1_epi32(p));
  };
  const int tail_px = (S + C - 1) / C;  // pixels at the row end whose full loads would overrun
  std::size_t count = 0;
  int u = 0;
  for (; u + 3 + tail_px <= W; u += 4) {
    __m256 x0[4], x1[4];
    int hist = 0;
    for (int p = 0; p < 4; ++p) {
      const float* c = in + static_cast<std::size_t>(u + p) * C;
      x0[p] = _mm256_loadu_ps(c);
      x1[p] = _mm256_and_ps(_mm256_loadu_ps(c + 8), tail_ps);
      const std::int32_t s = prev != nullptr ? src[u + p] : -1;
      if (s >= 0) {  // eq. 4
        const T* q = prev + static_cast<std::size_t>(s) * S;
        x0[p] = _mm256_fmadd_ps(a0, x0[p], _mm256_mul_ps(b0, decode8(q)));
        x1[p] = _mm256_fmadd_ps(a1, x1[p], _mm256_mul_ps(b1, decode8(q + 8)));
        hist |= 1 << p;
      }
    }
    if (hist != 0) {  // renormalise the blended pixels (per-class α does not keep the sum)
      const __m128 total =
          reduce4(add(x0[0], x1[0]), add(x0[1], x1[1]), add(x0[2], x1[2]), add(x0[3], x1[3]), add);
      const __m128 has = _mm_castsi128_ps(
          _mm_cmpeq_epi32(_mm_and_si128(_mm_set1_epi32(hist), lane_bit), lane_bit));
      const __m128 inv = _mm_blendv_ps(one, _mm_div_ps(one, total), has);
      for (int p = 0; p < 4; ++p) {
        const __m256 f = lane(inv, p);
        x0[p] = _mm256_mul_ps(x0[p], f);
        x1[p] = _mm256_mul_ps(x1[p], f);
      }
      const int bad = _mm_movemask_ps(_mm_andnot_ps(_mm_cmpgt_ps(total, _mm_setzero_ps()), has));
      for (int p = 0; p < 4; ++p) {
        if ((bad >> p) & 1) {  // sum ≤ 0 or not finite: uniform, as in normalize()
          x0[p] = uniform;
          x1[p] = _mm256_and_ps(uniform, tail_ps);
        }
      }
      count += static_cast<std::size_t>(__builtin_popcount(static_cast<unsigned>(hist)));
    }
    for (int p = 0; p < 4; ++p) {
      if (det_flags[u + p] != 0) {  // eq. 5, composed
        const __m256 sc = _mm256_set1_ps(det_scale[u + p]);
        const float* d = det_add + static_cast<std::size_t>(u + p) * S;
        x0[p] = _mm256_fmadd_ps(x0[p], sc, _mm256_load_ps(d));
        x1[p] = _mm256_fmadd_ps(x1[p], sc, _mm256_load_ps(d + 8));
      }
    }
    const __m128 best =
        reduce4(max(x0[0], x1[0]), max(x0[1], x1[1]), max(x0[2], x1[2]), max(x0[3], x1[3]), max);
    for (int p = 0; p < 4; ++p) {
      const __m256 m = lane(best, p);
      const unsigned bits =
          static_cast<unsigned>(_mm256_movemask_ps(_mm256_cmp_ps(x0[p], m, _CMP_EQ_OQ))) |
          (static_cast<unsigned>(_mm256_movemask_ps(_mm256_cmp_ps(x1[p], m, _CMP_EQ_OQ))) << 8);
      labels[u + p] = static_cast<Label>(bits != 0 ? __builtin_ctz(bits) : 0);
      const __m256 xs[2] = {x0[p], x1[p]};
      encode_state<2, T>(state + static_cast<std::size_t>(u + p) * S, xs, scale);
      if (out != nullptr) {
        float* o = out + static_cast<std::size_t>(u + p) * C;
        _mm256_storeu_ps(o, x0[p]);
        _mm256_storeu_ps(o + 8, x1[p]);  // spills into the next pixel, written next
      }
    }
  }
  // The last pixels of the row, one at a time (masked loads / stores at the row end).
  RowIo rest = io;
  rest.width = W - u;
  rest.in = in + static_cast<std::size_t>(u) * C;
  rest.src = src != nullptr ? src + u : nullptr;
  rest.det = {det_flags + u, det_scale + u, det_add + static_cast<std::size_t>(u) * S};
  rest.state = state + static_cast<std::size_t>(u) * S;
  rest.labels = labels + u;
  rest.out = out != nullptr ? out + static_cast<std::size_t>(u) * C : nullptr;
  return count + fuse_row_avx<2, T>(bp, rest);
}

#endif

template <typename T>
std::size_t fuse_row_typed(const BlendParams& bp, const RowIo& io) {
#ifdef SEMFUSE_IMAGE_AVX2
  switch (bp.stride / 8) {
    case 1:
      return fuse_row_avx<1, T>(bp, io);
    case 2:
      return fuse_row_avx2_batched<T>(bp, io);
    case 3:
      return fuse_row_avx<3, T>(bp, io);
    case 4:
      return fuse_row_avx<4, T>(bp, io);
    default:
      break;
  }
#endif
  return fuse_row_scalar<T>(bp, io);
}

/// One row: eq. 4 with the warped history, eq. 5 with the composed detections, arg-max labels,
/// the new state and (when io.out is set) the float output. Returns how many pixels had history.
inline std::size_t fuse_row(ImageStateStorage storage, const BlendParams& bp, const RowIo& io) {
  switch (storage) {
    case ImageStateStorage::kUint8:
      return fuse_row_typed<std::uint8_t>(bp, io);
    case ImageStateStorage::kUint16:
      return fuse_row_typed<std::uint16_t>(bp, io);
    case ImageStateStorage::kFloat32:
      break;
  }
  return fuse_row_typed<float>(bp, io);
}

/// Copies n floats with non-temporal stores where possible: the 24 MB float output of a frame is
/// written once and not read back by this stage, so skipping the read-for-ownership and the cache
/// saves about a third of the memory traffic of the float output. Call stream_fence() after.
inline void stream_copy(float* __restrict dst, const float* __restrict src, std::size_t n) {
  std::size_t i = 0;
#ifdef SEMFUSE_IMAGE_AVX2
  for (; i < n && (reinterpret_cast<std::uintptr_t>(dst + i) & 31u) != 0; ++i) dst[i] = src[i];
  for (; i + 8 <= n; i += 8) _mm256_stream_ps(dst + i, _mm256_loadu_ps(src + i));
#endif
  for (; i < n; ++i) dst[i] = src[i];
}

/// Orders the non-temporal stores of stream_copy() before later loads / stores of other threads.
inline void stream_fence() {
#ifdef SEMFUSE_IMAGE_AVX2
  _mm_sfence();
#endif
}

}  // namespace semfuse::fusion::simd
