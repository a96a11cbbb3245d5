// Vectorised float helpers for the memory-bound ops: exp (Cephes' expf polynomial, within 2 ulp
// of std::exp on [-87, 88], 0 below) in a scalar form (ExpScalar), an 8-lane AVX2 form (Exp8)
// and a 16-lane AVX-512 form (Exp16) that perform the same operations in the same order (fused
// multiply-adds included), so a result never depends on which form computed an element.
// The row functions below choose their form at run time from ActiveSimd() (exp_rows.cc,
// exp_rows_avx2.cc), so a portable build runs the vector forms too: there ExpScalar's std::fma
// is a library call (softmax_d192 forward: 1967 ms portable with the compile-time choice, 113 ms
// native) and STEREO_SIMD=scalar runs the scalar form.
#pragma once

#include <cmath>
#include <cstdint>
#include <cstring>

#include "stereo/base/simd.h"  // STEREO_SIMD_X86
#include "stereo/base/simd_kernel.h"

#ifdef STEREO_SIMD_X86
#include <immintrin.h>
#endif
// This translation unit's baseline has AVX2 + FMA: the elementwise and loss ops' vector forms,
// still chosen at compile time (elementwise_simd.h, ops_loss.cc), may call Exp8.
#if defined(__AVX2__) && defined(__FMA__)
#define STEREO_NN_AVX2 1
#endif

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

#ifdef STEREO_SIMD_X86
// Exp8 and Exp16 are inlined into AVX2 / AVX-512 code only (a TU whose baseline has AVX2 + FMA, or
// a kernel with the same target): always_inline makes any other call a compile error.
__attribute__((target("avx2,fma"), always_inline)) inline __m256 Exp8(__m256 x) {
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

// Exp8's operations on 16 lanes (floor as round-to-minus-infinity): the same value per lane.
__attribute__((target("avx2,fma,avx512f"), always_inline)) inline __m512 Exp16(__m512 x) {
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

// For each row k < rows (row k of x and of y at k * stride): y[i] = exp(x[i] - m[i]), s[i] += y[i]
// (y may be null: only the sums), rows in order. Every element gets the same operations whichever
// form runs it. One call takes a whole block of rows, so the choice and the constants' broadcasts
// happen once per block, not once per row of 128.
void ExpSubAccumulateRows(const float* x, int64_t stride, int64_t rows, const float* m, float* y, float* s, int n);
inline void ExpSubAccumulate(const float* x, const float* m, float* y, float* s, int n) {
  ExpSubAccumulateRows(x, 0, 1, m, y, s, n);
}

// y[i] = exp(x[i] - m) for a scalar m (y may be null); returns the sum of y in a fixed order on
// every path: 8 lane sums over the first n - n % 8 elements (lane l takes i % 8 == l), the lanes
// added in order, then the tail.
float ExpSubRow(const float* x, float m, float* y, int n);
// ExpSubRow's last steps, shared by its forms so that they add in one order: the 8 lane sums in
// lane order, then exp(x[i] - m) for i in [i0, n) one by one (into y[i] too unless y is null).
float FinishExpSubRow(const float* lanes, const float* x, float m, float* y, int i0, int n);

// y[i] = exp(x[i]) in place or out of place.
void ExpArray(const float* x, float* y, int n);

// e[j] = exp((near[j] - |d - g[j]|) * inv_b): the Laplacian cross-entropy's weights of one
// disparity d (ops_loss.cc), argument and exp in one pass.
void LaplaceExp(float d, const float* g, const float* near, float inv_b, float* e, int n);

}  // namespace stereo::nn::detail

STEREO_IGNORE_GCC105593_END
