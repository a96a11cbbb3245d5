// The AVX2 forms of scanline's scan for non-computable cells and their replacement
// (scanline_step.h), chosen at run time where ActiveSimd() allows them (they were inline code
// under #if __AVX2__ before, so a portable build never ran them and a native one ran them under
// STEREO_SIMD=scalar too). Eight disparities per instruction; max is exact and the replacement a
// select, so the same bits as the scalar forms; a tail of fewer than eight runs the scalar form.
// The AVX2 steps themselves are the row sweep and column steps of scanline_paths_avx2.cc.
#include "scanline_step.h"

#include "stereo/core/simd.h"
#include "volume_access.h"

#ifdef STEREO_SIMD_X86
#include <immintrin.h>

#include <algorithm>
#include <cfloat>
#include <cstdint>

namespace stereo::aggregation::scanline_internal {
namespace {

// *m = max(*m, the cell's computable values) for *m >= +0; returns whether the cell holds a
// non-computable value (CellMax of scanline_vertical_runs.h).
STEREO_TARGET_AVX2 __attribute__((always_inline)) inline bool CellMax(const float* p, int nd, float* m) {
  int k = 0;
  bool bad = false;
  float best = *m;
  if (nd >= 8) {
    const __m256 limit = _mm256_set1_ps(FLT_MAX);
    const __m256 abs_mask = _mm256_castsi256_ps(_mm256_set1_epi32(0x7fffffff));
    __m256 lanes = _mm256_set1_ps(best);
    __m256 all_ok = _mm256_castsi256_ps(_mm256_set1_epi32(-1));
    for (; k + 8 <= nd; k += 8) {
      const __m256 v = _mm256_loadu_ps(p + k);
      const __m256 ok = _mm256_cmp_ps(_mm256_and_ps(v, abs_mask), limit, _CMP_LT_OQ);
      all_ok = _mm256_and_ps(all_ok, ok);
      // max_ps(a, b) returns b unless a > b: non-computable lanes (a = 0 after the mask, or
      // -0) never replace a lane value >= +0.
      lanes = _mm256_max_ps(_mm256_and_ps(v, ok), lanes);
    }
    bad = _mm256_movemask_ps(all_ok) != 0xff;
    alignas(32) float l[8];
    _mm256_store_ps(l, lanes);
    for (float v : l) best = std::max(best, v);
  }
  for (; k < nd; ++k) {
    if (internal::Computable(p[k], FLT_MAX)) best = std::max(best, p[k]);
    else bad = true;
  }
  *m = best;
  return bad;
}

STEREO_TARGET_AVX2 bool ScanCells(const float* cells, int nd, int x0, int x1, float* m, int* first,
                                  int* last) {
  bool bad = false;
  for (int x = x0; x < x1; ++x) {
    if (CellMax(cells + static_cast<size_t>(x) * nd, nd, m)) {
      *first = std::min(*first, x);
      *last = x;
      bad = true;
    }
  }
  return bad;
}

STEREO_TARGET_AVX2 void Replace(float* cell, int nd, float cmax) {
  const __m256 hi = _mm256_set1_ps(FLT_MAX), lo = _mm256_set1_ps(-FLT_MAX), m = _mm256_set1_ps(cmax);
  int k = 0;
  for (; k + 8 <= nd; k += 8) {
    const __m256 v = _mm256_loadu_ps(cell + k);
    const __m256 ok = _mm256_and_ps(_mm256_cmp_ps(v, hi, _CMP_LT_OQ), _mm256_cmp_ps(v, lo, _CMP_GT_OQ));
    _mm256_storeu_ps(cell + k, _mm256_blendv_ps(m, v, ok));
  }
  ReplaceNonComputableFrom(k, cell, nd, cmax);
}

}  // namespace

ScanCellsFn ScanCellsAvx2() { return ScanCells; }
ReplaceFn ReplaceNonComputableAvx2() { return Replace; }

}  // namespace stereo::aggregation::scanline_internal

#else

namespace stereo::aggregation::scanline_internal {
ScanCellsFn ScanCellsAvx2() { return nullptr; }
ReplaceFn ReplaceNonComputableAvx2() { return nullptr; }
}  // namespace stereo::aggregation::scanline_internal

#endif
