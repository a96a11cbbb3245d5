// The exp row functions of simd_math.h: the run-time choice of their form (ActiveSimd()) and the
// scalar form, which keeps the vector forms' order of the row sums so that no path changes a bit.
#include "simd_math.h"

#include "stereo/base/simd.h"

namespace stereo::nn::detail {

#ifdef STEREO_SIMD_X86
// The vector forms (exp_rows_avx2.cc).
void ExpSubAccumulateRowsAvx512(const float* x, int64_t stride, int64_t rows, const float* m, float* y, float* s,
                                int n);
void ExpSubAccumulateRowsAvx2(const float* x, int64_t stride, int64_t rows, const float* m, float* y, float* s,
                              int n);
float ExpSubRowAvx2(const float* x, float m, float* y, int n);
void ExpArrayAvx512(const float* x, float* y, int n);
void ExpArrayAvx2(const float* x, float* y, int n);
void LaplaceExpAvx512(float d, const float* g, const float* near, float inv_b, float* e, int n);
void LaplaceExpAvx2(float d, const float* g, const float* near, float inv_b, float* e, int n);
#endif

void ExpSubAccumulateRows(const float* x, int64_t stride, int64_t rows, const float* m, float* y, float* s, int n) {
#ifdef STEREO_SIMD_X86
  const SimdLevel level = ActiveSimd();
  if (level >= SimdLevel::kAvx512) return ExpSubAccumulateRowsAvx512(x, stride, rows, m, y, s, n);
  if (level >= SimdLevel::kAvx2) return ExpSubAccumulateRowsAvx2(x, stride, rows, m, y, s, n);
#endif
  for (int64_t k = 0; k < rows; ++k) {
    const float* xr = x + k * stride;
    float* yr = y == nullptr ? nullptr : y + k * stride;
    for (int i = 0; i < n; ++i) {
      const float e = ExpScalar(xr[i] - m[i]);
      if (yr) yr[i] = e;
      s[i] += e;
    }
  }
}

float ExpSubRow(const float* x, float m, float* y, int n) {
#ifdef STEREO_SIMD_X86
  if (ActiveSimd() >= SimdLevel::kAvx2) return ExpSubRowAvx2(x, m, y, n);
#endif
  float lanes[8] = {};
  int i = 0;
  for (; i + 8 <= n; i += 8) {
    for (int l = 0; l < 8; ++l) {
      const float e = ExpScalar(x[i + l] - m);
      if (y) y[i + l] = e;
      lanes[l] += e;
    }
  }
  return FinishExpSubRow(lanes, x, m, y, i, n);
}

float FinishExpSubRow(const float* lanes, const float* x, float m, float* y, int i0, int n) {
  float total = 0.0f;
  for (int l = 0; l < 8; ++l) total += lanes[l];
  for (int i = i0; i < n; ++i) {
    const float e = ExpScalar(x[i] - m);
    if (y) y[i] = e;
    total += e;
  }
  return total;
}

void ExpArray(const float* x, float* y, int n) {
#ifdef STEREO_SIMD_X86
  const SimdLevel level = ActiveSimd();
  if (level >= SimdLevel::kAvx512) return ExpArrayAvx512(x, y, n);
  if (level >= SimdLevel::kAvx2) return ExpArrayAvx2(x, y, n);
#endif
  for (int i = 0; i < n; ++i) y[i] = ExpScalar(x[i]);
}

void LaplaceExp(float d, const float* g, const float* near, float inv_b, float* e, int n) {
#ifdef STEREO_SIMD_X86
  const SimdLevel level = ActiveSimd();
  if (level >= SimdLevel::kAvx512) return LaplaceExpAvx512(d, g, near, inv_b, e, n);
  if (level >= SimdLevel::kAvx2) return LaplaceExpAvx2(d, g, near, inv_b, e, n);
#endif
  for (int j = 0; j < n; ++j) e[j] = ExpScalar((near[j] - std::fabs(d - g[j])) * inv_b);
}

}  // namespace stereo::nn::detail
