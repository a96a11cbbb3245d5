// Vectorised float helpers for the memory-bound ops: exp (Cephes' expf polynomial, within 2 ulp
// of std::exp on [-87, 88], 0 below), with an AVX2 body and a scalar tail that performs the same
// operations in the same order (fused multiply-adds included), so a result never depends on
// whether an element fell into the vector body or the tail.
#pragma once

#include <cmath>
#include <cstdint>
#include <cstring>

#if defined(__AVX2__) && defined(__FMA__)
#include <immintrin.h>
#define STEREO_NN_AVX2 1
#endif

#include "stereo/base/simd_kernel.h"

STEREO_IGNORE_GCC105593_BEGIN

namespace stereo::nn::detail {

inline constexpr float kExpHi = 88.3762626647949f;
inline constexpr float kExpLo = -88.3762626647949f;
inline constexpr float kLog2e = 1.44269504088896341f;
inline constexpr float kExpC1 = 0.693359375f;
inline constexpr float kExpC2 = -2.12194440e-4f;
inline constexpr float kExpP0 = 1.9875691500e-4f, kExpP1 = 1.3981999507e-3f, kExpP2 = 8.3334519073e-3f,
                       kExpP3 = 4.1665795894e-2f, kExpP4 = 1.6666665459e-1f, kExpP5 = 5.0000001201e-1f;

inline float ExpScalar(float x) {
  x = std::fmin(std::fmax(x, kExpLo), kExpHi);
  const float fx = std::floor(std::fma(x, kLog2e, 0.5f));
  float r = std::fma(fx, -kExpC1, x);
  r = std::fma(fx, -kExpC2, r);
  float p = kExpP0;
  p = std::fma(p, r, kExpP1);
  p = std::fma(p, r, kExpP2);
  p = std::fma(p, r, kExpP3);
  p = std::fma(p, r, kExpP4);
  p = std::fma(p, r, kExpP5);
  const float r2 = r * r;
  p = std::fma(p, r2, r) + 1.0f;
  const int32_t bits = (static_cast<int32_t>(fx) + 127) << 23;
  float scale;
  std::memcpy(&scale, &bits, sizeof scale);
  return p * scale;
}

#ifdef STEREO_NN_AVX2
inline __m256 Exp8(__m256 x) {
  x = _mm256_min_ps(_mm256_max_ps(x, _mm256_set1_ps(kExpLo)), _mm256_set1_ps(kExpHi));
  const __m256 fx = _mm256_floor_ps(_mm256_fmadd_ps(x, _mm256_set1_ps(kLog2e), _mm256_set1_ps(0.5f)));
  __m256 r = _mm256_fmadd_ps(fx, _mm256_set1_ps(-kExpC1), x);
  r = _mm256_fmadd_ps(fx, _mm256_set1_ps(-kExpC2), r);
  __m256 p = _mm256_set1_ps(kExpP0);
  p = _mm256_fmadd_ps(p, r, _mm256_set1_ps(kExpP1));
  p = _mm256_fmadd_ps(p, r, _mm256_set1_ps(kExpP2));
  p = _mm256_fmadd_ps(p, r, _mm256_set1_ps(kExpP3));
  p = _mm256_fmadd_ps(p, r, _mm256_set1_ps(kExpP4));
  p = _mm256_fmadd_ps(p, r, _mm256_set1_ps(kExpP5));
  const __m256 r2 = _mm256_mul_ps(r, r);
  p = _mm256_add_ps(_mm256_fmadd_ps(p, r2, r), _mm256_set1_ps(1.0f));
  const __m256i bits = _mm256_slli_epi32(_mm256_add_epi32(_mm256_cvttps_epi32(fx), _mm256_set1_epi32(127)), 23);
  return _mm256_mul_ps(p, _mm256_castsi256_ps(bits));
}
#endif

#if defined(STEREO_NN_AVX2) && defined(__AVX512F__)
// Exp8's operations on 16 lanes (floor as round-to-minus-infinity): the same value per lane.
inline __m512 Exp16(__m512 x) {
  x = _mm512_min_ps(_mm512_max_ps(x, _mm512_set1_ps(kExpLo)), _mm512_set1_ps(kExpHi));
  const __m512 fx = _mm512_roundscale_ps(_mm512_fmadd_ps(x, _mm512_set1_ps(kLog2e), _mm512_set1_ps(0.5f)),
                                         _MM_FROUND_TO_NEG_INF | _MM_FROUND_NO_EXC);
  __m512 r = _mm512_fmadd_ps(fx, _mm512_set1_ps(-kExpC1), x);
  r = _mm512_fmadd_ps(fx, _mm512_set1_ps(-kExpC2), r);
  __m512 p = _mm512_set1_ps(kExpP0);
  p = _mm512_fmadd_ps(p, r, _mm512_set1_ps(kExpP1));
  p = _mm512_fmadd_ps(p, r, _mm512_set1_ps(kExpP2));
  p = _mm512_fmadd_ps(p, r, _mm512_set1_ps(kExpP3));
  p = _mm512_fmadd_ps(p, r, _mm512_set1_ps(kExpP4));
  p = _mm512_fmadd_ps(p, r, _mm512_set1_ps(kExpP5));
  const __m512 r2 = _mm512_mul_ps(r, r);
  p = _mm512_add_ps(_mm512_fmadd_ps(p, r2, r), _mm512_set1_ps(1.0f));
  const __m512i bits = _mm512_slli_epi32(_mm512_add_epi32(_mm512_cvttps_epi32(fx), _mm512_set1_epi32(127)), 23);
  return _mm512_mul_ps(p, _mm512_castsi512_ps(bits));
}
#endif

// y[i] = exp(x[i] - m[i]); s[i] += y[i] (y may be null: only the sums). Every element gets the
// same operations whichever body runs it.
inline void ExpSubAccumulate(const float* x, const float* m, float* y, float* s, int n) {
  int i = 0;
#if defined(STEREO_NN_AVX2) && defined(__AVX512F__)
  for (; i + 16 <= n; i += 16) {
    const __m512 e = Exp16(_mm512_sub_ps(_mm512_loadu_ps(x + i), _mm512_loadu_ps(m + i)));
    if (y) _mm512_storeu_ps(y + i, e);
    _mm512_storeu_ps(s + i, _mm512_add_ps(_mm512_loadu_ps(s + i), e));
  }
#endif
#ifdef STEREO_NN_AVX2
  for (; i + 8 <= n; i += 8) {
    const __m256 e = Exp8(_mm256_sub_ps(_mm256_loadu_ps(x + i), _mm256_loadu_ps(m + i)));
    if (y) _mm256_storeu_ps(y + i, e);
    _mm256_storeu_ps(s + i, _mm256_add_ps(_mm256_loadu_ps(s + i), e));
  }
#endif
  for (; i < n; ++i) {
    const float e = ExpScalar(x[i] - m[i]);
    if (y) y[i] = e;
    s[i] += e;
  }
}

// y[i] = exp(x[i] - m) for a scalar m; returns the sum of y in a fixed order (8 lanes, then
// lanes combined, then the tail).
inline float ExpSubRow(const float* x, float m, float* y, int n) {
  int i = 0;
  float total = 0.0f;
#ifdef STEREO_NN_AVX2
  __m256 acc = _mm256_setzero_ps();
  const __m256 vm = _mm256_set1_ps(m);
  for (; i + 8 <= n; i += 8) {
    const __m256 e = Exp8(_mm256_sub_ps(_mm256_loadu_ps(x + i), vm));
    if (y) _mm256_storeu_ps(y + i, e);
    acc = _mm256_add_ps(acc, e);
  }
  alignas(32) float lanes[8];
  _mm256_store_ps(lanes, acc);
  for (float v : lanes) total += v;
#endif
  for (; i < n; ++i) {
    const float e = ExpScalar(x[i] - m);
    if (y) y[i] = e;
    total += e;
  }
  return total;
}

// y[i] = exp(x[i]) in place or out of place.
inline void ExpArray(const float* x, float* y, int n) {
  int i = 0;
#ifdef STEREO_NN_AVX2
  for (; i + 8 <= n; i += 8) _mm256_storeu_ps(y + i, Exp8(_mm256_loadu_ps(x + i)));
#endif
  for (; i < n; ++i) y[i] = ExpScalar(x[i]);
}

}  // namespace stereo::nn::detail

STEREO_IGNORE_GCC105593_END
