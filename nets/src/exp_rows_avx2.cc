// The AVX2 and AVX-512 forms of simd_math.h's exp row functions, called where ActiveSimd() allows
// (exp_rows.cc): 16 lanes (AVX-512), then 8, then the scalar tail, each element with the same
// operations. No lambdas (they would not inherit the target attribute).
#include "simd_math.h"

#ifdef STEREO_SIMD_X86

STEREO_IGNORE_GCC105593_BEGIN

namespace stereo::nn::detail {
namespace {

// The 8-lane body and scalar tail of ExpSubAccumulate from element i on.
__attribute__((target("avx2,fma"), always_inline)) inline void ExpSubAccumulateFrom(
    int i, const float* x, const float* m, float* y, float* s, int n) {
  for (; i + 8 <= n; i += 8) {
    const __m256 e = Exp8(_mm256_sub_ps(_mm256_loadu_ps(x + i), _mm256_loadu_ps(m + i)));
    if (y) _mm256_storeu_ps(y + i, e);
    _mm256_storeu_ps(s + i, _mm256_add_ps(_mm256_loadu_ps(s + i), e));
  }
  for (; i < n; ++i) {
    const float e = ExpScalar(x[i] - m[i]);
    if (y) y[i] = e;
    s[i] += e;
  }
}

}  // namespace

__attribute__((target("avx2,fma,avx512f"))) void ExpSubAccumulateRowsAvx512(const float* x, int64_t stride,
                                                                             int64_t rows, const float* m, float* y,
                                                                             float* s, int n) {
  for (int64_t k = 0; k < rows; ++k) {
    const float* xr = x + k * stride;
    float* yr = y == nullptr ? nullptr : y + k * stride;
    int i = 0;
    for (; i + 16 <= n; i += 16) {
      const __m512 e = Exp16(_mm512_sub_ps(_mm512_loadu_ps(xr + i), _mm512_loadu_ps(m + i)));
      if (yr) _mm512_storeu_ps(yr + i, e);
      _mm512_storeu_ps(s + i, _mm512_add_ps(_mm512_loadu_ps(s + i), e));
    }
    ExpSubAccumulateFrom(i, xr, m, yr, s, n);
  }
}

__attribute__((target("avx2,fma"))) void ExpSubAccumulateRowsAvx2(const float* x, int64_t stride, int64_t rows,
                                                                   const float* m, float* y, float* s, int n) {
  for (int64_t k = 0; k < rows; ++k) {
    ExpSubAccumulateFrom(0, x + k * stride, m, y == nullptr ? nullptr : y + k * stride, s, n);
  }
}

__attribute__((target("avx2,fma"))) float ExpSubRowAvx2(const float* x, float m, float* y, int n) {
  int i = 0;
  __m256 acc = _mm256_setzero_ps();
  const __m256 vm = _mm256_set1_ps(m);
  for (; i + 8 <= n; i += 8) {
    const __m256 e = Exp8(_mm256_sub_ps(_mm256_loadu_ps(x + i), vm));
    if (y) _mm256_storeu_ps(y + i, e);
    acc = _mm256_add_ps(acc, e);
  }
  alignas(32) float lanes[8];
  _mm256_store_ps(lanes, acc);
  return FinishExpSubRow(lanes, x, m, y, i, n);
}

namespace {
__attribute__((target("avx2,fma"), always_inline)) inline void ExpArrayFrom(int i, const float* x, float* y, int n) {
  for (; i + 8 <= n; i += 8) _mm256_storeu_ps(y + i, Exp8(_mm256_loadu_ps(x + i)));
  for (; i < n; ++i) y[i] = ExpScalar(x[i]);
}
}  // namespace

// 16 lanes where the CPU has them (the compile-time form had 8 only): log-softmax's backward rows.
__attribute__((target("avx2,fma,avx512f"))) void ExpArrayAvx512(const float* x, float* y, int n) {
  int i = 0;
  for (; i + 16 <= n; i += 16) _mm512_storeu_ps(y + i, Exp16(_mm512_loadu_ps(x + i)));
  ExpArrayFrom(i, x, y, n);
}

__attribute__((target("avx2,fma"))) void ExpArrayAvx2(const float* x, float* y, int n) { ExpArrayFrom(0, x, y, n); }

namespace {
// The 8-lane body and scalar tail of LaplaceExp from element j on (|v| as v with the sign bit
// cleared: what std::fabs gives).
__attribute__((target("avx2,fma"), always_inline)) inline void LaplaceExpFrom(int j, float d, const float* g,
                                                                               const float* near, float inv_b,
                                                                               float* e, int n) {
  const __m256 vd = _mm256_set1_ps(d), vinv = _mm256_set1_ps(inv_b), sign = _mm256_set1_ps(-0.0f);
  for (; j + 8 <= n; j += 8) {
    const __m256 dist = _mm256_andnot_ps(sign, _mm256_sub_ps(vd, _mm256_loadu_ps(g + j)));
    _mm256_storeu_ps(e + j, Exp8(_mm256_mul_ps(_mm256_sub_ps(_mm256_loadu_ps(near + j), dist), vinv)));
  }
  for (; j < n; ++j) e[j] = ExpScalar((near[j] - std::fabs(d - g[j])) * inv_b);
}
}  // namespace

__attribute__((target("avx2,fma,avx512f"))) void LaplaceExpAvx512(float d, const float* g, const float* near,
                                                                   float inv_b, float* e, int n) {
  const __m512 vd = _mm512_set1_ps(d), vinv = _mm512_set1_ps(inv_b);
  const __m512i magnitude = _mm512_set1_epi32(0x7FFFFFFF);
  int j = 0;
  for (; j + 16 <= n; j += 16) {
    const __m512 diff = _mm512_sub_ps(vd, _mm512_loadu_ps(g + j));
    const __m512 dist = _mm512_castsi512_ps(_mm512_and_si512(_mm512_castps_si512(diff), magnitude));
    _mm512_storeu_ps(e + j, Exp16(_mm512_mul_ps(_mm512_sub_ps(_mm512_loadu_ps(near + j), dist), vinv)));
  }
  LaplaceExpFrom(j, d, g, near, inv_b, e, n);
}

__attribute__((target("avx2,fma"))) void LaplaceExpAvx2(float d, const float* g, const float* near, float inv_b,
                                                         float* e, int n) {
  LaplaceExpFrom(0, d, g, near, inv_b, e, n);
}

}  // namespace stereo::nn::detail

STEREO_IGNORE_GCC105593_END

#endif  // STEREO_SIMD_X86
