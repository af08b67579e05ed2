#pragma once
/// Hot loops of the map over padded class rows (cp = class count rounded up to 8): AVX2 when
/// the build targets it (the release preset does: x86-64-v3), plain loops otherwise. Lanes at
/// index >= classes are masked out everywhere.

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>

#include "semfuse/map/detail/map_store.hpp"

#if defined(__AVX2__) && defined(__FMA__)
#include <immintrin.h>
#define SEMFUSE_MAP_AVX2 1
#endif

namespace semfuse::map::detail {

#ifdef SEMFUSE_MAP_AVX2
/// log(x) for 8 positive normal floats (same algorithm as fast_log).
inline __m256 log8(__m256 x) {
  const __m256i bits = _mm256_castps_si256(x);
  const __m256i e = _mm256_srai_epi32(_mm256_sub_epi32(bits, _mm256_set1_epi32(0x3f400000)), 23);
  const __m256 m = _mm256_castsi256_ps(_mm256_sub_epi32(bits, _mm256_slli_epi32(e, 23)));
  const __m256 one = _mm256_set1_ps(1.f);
  const __m256 t = _mm256_div_ps(_mm256_sub_ps(m, one), _mm256_add_ps(m, one));
  const __m256 t2 = _mm256_mul_ps(t, t);
  __m256 p = _mm256_set1_ps(1.f / 9);
  p = _mm256_fmadd_ps(p, t2, _mm256_set1_ps(1.f / 7));
  p = _mm256_fmadd_ps(p, t2, _mm256_set1_ps(1.f / 5));
  p = _mm256_fmadd_ps(p, t2, _mm256_set1_ps(1.f / 3));
  p = _mm256_fmadd_ps(p, t2, one);
  p = _mm256_mul_ps(_mm256_mul_ps(p, t), _mm256_set1_ps(2.f));
  return _mm256_fmadd_ps(_mm256_cvtepi32_ps(e), _mm256_set1_ps(0.693147180559945f), p);
}

/// e^x for 8 floats x <= 0 (same algorithm as fast_exp_neg).
inline __m256 exp8_neg(__m256 x) {
  x = _mm256_max_ps(x, _mm256_set1_ps(-87.f));
  const __m256 n = _mm256_round_ps(_mm256_mul_ps(x, _mm256_set1_ps(1.44269504088896f)),
                                   _MM_FROUND_TO_NEAREST_INT | _MM_FROUND_NO_EXC);
  const __m256 r = _mm256_fnmadd_ps(n, _mm256_set1_ps(0.693147180559945f), x);
  __m256 p = _mm256_set1_ps(1.f / 720);
  p = _mm256_fmadd_ps(p, r, _mm256_set1_ps(1.f / 120));
  p = _mm256_fmadd_ps(p, r, _mm256_set1_ps(1.f / 24));
  p = _mm256_fmadd_ps(p, r, _mm256_set1_ps(1.f / 6));
  p = _mm256_fmadd_ps(p, r, _mm256_set1_ps(0.5f));
  p = _mm256_fmadd_ps(p, r, _mm256_set1_ps(1.f));
  p = _mm256_fmadd_ps(p, r, _mm256_set1_ps(1.f));
  const __m256i scaled =
      _mm256_add_epi32(_mm256_castps_si256(p), _mm256_slli_epi32(_mm256_cvtps_epi32(n), 23));
  return _mm256_castsi256_ps(scaled);
}

inline float hsum8(__m256 v) {
  __m128 s = _mm_add_ps(_mm256_castps256_ps128(v), _mm256_extractf128_ps(v, 1));
  s = _mm_add_ps(s, _mm_movehl_ps(s, s));
  s = _mm_add_ss(s, _mm_movehdup_ps(s));
  return _mm_cvtss_f32(s);
}

inline std::int32_t hmin8(__m256i v) {
  __m128i s = _mm_min_epi32(_mm256_castsi256_si128(v), _mm256_extracti128_si256(v, 1));
  s = _mm_min_epi32(s, _mm_shuffle_epi32(s, 0x4e));
  s = _mm_min_epi32(s, _mm_shuffle_epi32(s, 0xb1));
  return _mm_cvtsi128_si32(s);
}

/// All-ones in lanes j..j+7 that are < classes.
inline __m256i lane_mask(std::uint32_t j, std::uint32_t classes) {
  const __m256i idx = _mm256_add_epi32(_mm256_set1_epi32(static_cast<int>(j)),
                                       _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7));
  return _mm256_cmpgt_epi32(_mm256_set1_epi32(static_cast<int>(classes)), idx);
}
#endif

/// True if row (readable for cp values) has classes values in [0, 1 + tol] summing to 1 ± tol.
inline bool row_ok(const float* row, std::uint32_t classes, std::uint32_t cp, float tol) {
#ifdef SEMFUSE_MAP_AVX2
  __m256 sum = _mm256_setzero_ps();
  __m256i bad = _mm256_setzero_si256();
  const __m256 lo = _mm256_setzero_ps();
  const __m256 hi = _mm256_set1_ps(1.f + tol);
  for (std::uint32_t j = 0; j < cp; j += 8) {
    const __m256i on = lane_mask(j, classes);
    const __m256 v = _mm256_and_ps(_mm256_loadu_ps(row + j), _mm256_castsi256_ps(on));
    // Ordered compares are false for NaN, so NaN counts as bad.
    const __m256 good =
        _mm256_and_ps(_mm256_cmp_ps(v, lo, _CMP_GE_OQ), _mm256_cmp_ps(v, hi, _CMP_LE_OQ));
    bad = _mm256_or_si256(bad, _mm256_andnot_si256(_mm256_castps_si256(good), on));
    sum = _mm256_add_ps(sum, v);
  }
  if (!_mm256_testz_si256(bad, bad)) return false;
  return std::fabs(hsum8(sum) - 1.f) <= tol;
#else
  (void)cp;
  float sum = 0.f;
  for (std::uint32_t c = 0; c < classes; ++c) {
    if (!(row[c] >= 0.f && row[c] <= 1.f + tol)) return false;
    sum += row[c];
  }
  return std::fabs(sum - 1.f) <= tol;
#endif
}

/// acc[0..cp) += row (lanes >= classes add 0).
inline void accumulate_row(float* acc, const float* row, std::uint32_t classes, std::uint32_t cp) {
#ifdef SEMFUSE_MAP_AVX2
  for (std::uint32_t j = 0; j < cp; j += 8) {
    const __m256 v =
        _mm256_and_ps(_mm256_loadu_ps(row + j), _mm256_castsi256_ps(lane_mask(j, classes)));
    _mm256_storeu_ps(acc + j, _mm256_add_ps(_mm256_loadu_ps(acc + j), v));
  }
#else
  (void)cp;
  for (std::uint32_t c = 0; c < classes; ++c) acc[c] += row[c];
#endif
}

/// o = max(round(−log(max(p · inv_k, floor_p)) · units), 0) for cp lanes.
inline void observation_row(const float* p, float inv_k, float floor_p, float units,
                            std::int32_t* o, std::uint32_t cp) {
#ifdef SEMFUSE_MAP_AVX2
  const __m256 k = _mm256_set1_ps(inv_k);
  const __m256 f = _mm256_set1_ps(floor_p);
  const __m256 u = _mm256_set1_ps(-units);
  const __m256 half = _mm256_set1_ps(0.5f);
  for (std::uint32_t j = 0; j < cp; j += 8) {
    const __m256 v = _mm256_max_ps(_mm256_mul_ps(_mm256_loadu_ps(p + j), k), f);
    const __m256i q = _mm256_cvttps_epi32(_mm256_fmadd_ps(log8(v), u, half));  // eq. 8
    _mm256_storeu_si256(reinterpret_cast<__m256i*>(o + j),
                        _mm256_max_epi32(q, _mm256_setzero_si256()));
  }
#else
  for (std::uint32_t c = 0; c < cp; ++c) {
    const float v = std::max(p[c] * inv_k, floor_p);
    o[c] = std::max(static_cast<std::int32_t>(-fast_log(v) * units + 0.5f), 0);  // eq. 8
  }
#endif
}

/// Eq. 9–12 in fixed point (1/128 nat): c = u + w (eq. 9), subtract M = min (eq. 10, in
/// neg-log units), add N = log Σ exp(−(c − M)) (eq. 11) so exp(−u/128) sums to 1 (eq. 12);
/// values saturate at cap (65535, or the clamping bound).
inline void bayes_update(std::uint16_t* u, const std::int32_t* w, std::uint32_t classes,
                         std::uint32_t cp, std::int32_t cap) {
  alignas(32) std::int32_t c[256];
#ifdef SEMFUSE_MAP_AVX2
  // Reads 8 values per step: up to 14 bytes past the last class, inside the record, the next
  // record or the 64 spare bytes of a chunk; those lanes are masked.
  const __m256i big = _mm256_set1_epi32(1 << 28);
  __m256i mn = big;
  for (std::uint32_t j = 0; j < cp; j += 8) {
    const __m256i on = lane_mask(j, classes);
    const __m256i uj =
        _mm256_cvtepu16_epi32(_mm_loadu_si128(reinterpret_cast<const __m128i*>(u + j)));
    // Eq. 9: C = L_{1:k−1} + L_k; eq. 10: M (the minimum of the neg-log values).
    __m256i v = _mm256_add_epi32(uj, _mm256_loadu_si256(reinterpret_cast<const __m256i*>(w + j)));
    v = _mm256_blendv_epi8(big, v, on);
    _mm256_store_si256(reinterpret_cast<__m256i*>(c + j), v);
    mn = _mm256_min_epi32(mn, v);
  }
  const std::int32_t m = hmin8(mn);
  const __m256i mv = _mm256_set1_epi32(m);
  const __m256 scale = _mm256_set1_ps(-1.f / kBaseUnitsPerNat);
  __m256 sum = _mm256_setzero_ps();
  for (std::uint32_t j = 0; j < cp; j += 8) {
    const __m256i d =
        _mm256_sub_epi32(_mm256_load_si256(reinterpret_cast<const __m256i*>(c + j)), mv);
    sum = _mm256_add_ps(sum, exp8_neg(_mm256_mul_ps(_mm256_cvtepi32_ps(d), scale)));  // eq. 11
  }
  const float total = hsum8(sum);
#else
  (void)cp;
  std::int32_t m = std::numeric_limits<std::int32_t>::max();
  for (std::uint32_t i = 0; i < classes; ++i) {
    c[i] = static_cast<std::int32_t>(u[i]) + w[i];  // eq. 9
    m = std::min(m, c[i]);                          // eq. 10
  }
  float total = 0.f;
  for (std::uint32_t i = 0; i < classes; ++i) {
    total += fast_exp_neg(static_cast<float>(m - c[i]) * (1.f / kBaseUnitsPerNat));  // eq. 11
  }
#endif
  // Eq. 11: N = log Σ_j exp(C_j − M).
  const auto n_units = static_cast<std::int32_t>(fast_log(total) * kBaseUnitsPerNat + 0.5f);
#ifdef SEMFUSE_MAP_AVX2
  alignas(32) std::uint16_t out[256];
  const __m256i shift = _mm256_set1_epi32(n_units - m);  // eq. 12: L = C − (M + N)
  const __m256i capv = _mm256_set1_epi32(cap);
  for (std::uint32_t j = 0; j < cp; j += 16) {
    const __m256i a = _mm256_min_epi32(
        _mm256_add_epi32(_mm256_load_si256(reinterpret_cast<const __m256i*>(c + j)), shift), capv);
    __m256i b = capv;
    if (j + 8 < cp) {
      b = _mm256_min_epi32(
          _mm256_add_epi32(_mm256_load_si256(reinterpret_cast<const __m256i*>(c + j + 8)), shift),
          capv);
    }
    // packus works per 128-bit lane: reorder to a0..a7 b0..b7.
    const __m256i packed = _mm256_permute4x64_epi64(_mm256_packus_epi32(a, b), 0xd8);
    _mm256_store_si256(reinterpret_cast<__m256i*>(out + j), packed);
  }
  std::memcpy(u, out, classes * sizeof(std::uint16_t));
#else
  for (std::uint32_t i = 0; i < classes; ++i) {
    u[i] = static_cast<std::uint16_t>(std::min(c[i] - m + n_units, cap));  // eq. 12
  }
#endif
}

}  // namespace semfuse::map::detail
