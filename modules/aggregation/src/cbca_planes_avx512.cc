// The AVX-512 forms of cbca's plane kernels (cbca_planes.h), 16 cells of a line per vector:
// the same integer sums and the same float operations per cell as the scalar forms, so the same
// bits. A block's inclusive prefix sums come from a four-step in-register scan plus the previous
// block's last sum; a segment is two VPERMT2D lookups into the prefix sums of three consecutive
// blocks (an arm word's high byte is ignored by the index: only its low five bits count). The
// line loops themselves are cbca_planes_lines.h's, over Avx512Ops.
// The fixed-count loops over a block's 16 vectors carry `#pragma GCC unroll 16`: at -O2 GCC
// leaves them rolled and keeps the arrays on the stack, a store and a load per vector and step of
// the transposes, which cost about a third of a column pass.
#include "cbca_planes.h"

#include "stereo/base/simd_kernel.h"
#include "stereo/core/simd.h"

#ifdef STEREO_SIMD_X86
#include <immintrin.h>

#include <cfloat>
#include <cstdint>
#include <vector>

STEREO_IGNORE_GCC105593_BEGIN

namespace stereo::aggregation::cbca_planes {
namespace {

#define STEREO_AVX512_INLINE STEREO_TARGET_AVX512 __attribute__((always_inline)) static inline

// The vector operations of the line loops (cbca_planes_lines.h), 16 cells per vector.
struct Avx512Ops {
  using V = __m512i;
  static constexpr int kLanes = 16;
  STEREO_AVX512_INLINE V Zero() { return _mm512_setzero_si512(); }
  STEREO_AVX512_INLINE V Load(const uint32_t* p) { return _mm512_loadu_si512(p); }
  STEREO_AVX512_INLINE void Store(uint32_t* p, V v) { _mm512_storeu_si512(p, v); }
  STEREO_AVX512_INLINE void Stream(uint32_t* p, V v) { _mm512_stream_si512(reinterpret_cast<V*>(p), v); }
  STEREO_AVX512_INLINE void Fence() { _mm_sfence(); }
  STEREO_AVX512_INLINE V Lanes() {
    return _mm512_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15);
  }
  // Four shift-and-add steps, then the previous block's last sum.
  STEREO_AVX512_INLINE V Scan(V v, V previous) {
    const V z = Zero();
    v = _mm512_add_epi32(v, _mm512_alignr_epi32(v, z, 15));
    v = _mm512_add_epi32(v, _mm512_alignr_epi32(v, z, 14));
    v = _mm512_add_epi32(v, _mm512_alignr_epi32(v, z, 12));
    v = _mm512_add_epi32(v, _mm512_alignr_epi32(v, z, 8));
    return _mm512_add_epi32(v, _mm512_permutexvar_epi32(_mm512_set1_epi32(15), previous));
  }
  // The table indices of I[x + hi] in (cur, next) and of I[x - lo - 1] in (prev, cur).
  STEREO_AVX512_INLINE V HiIndex(V arms) { return _mm512_add_epi32(Lanes(), arms); }
  STEREO_AVX512_INLINE V LoIndex(V arms) {
    return _mm512_sub_epi32(_mm512_add_epi32(Lanes(), _mm512_set1_epi32(15)), _mm512_srli_epi32(arms, 8));
  }
  // I[x + hi] - I[x - lo - 1] from those indices, each one two-table permute.
  STEREO_AVX512_INLINE V Segment(V prev, V cur, V next, V hi_index, V lo_index) {
    return _mm512_sub_epi32(_mm512_permutex2var_epi32(cur, hi_index, next),
                            _mm512_permutex2var_epi32(prev, lo_index, cur));
  }
  STEREO_AVX512_INLINE V Arms(const uint16_t* near, const uint16_t* far) {
    const __m256i a = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(near));
    const __m256i b = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(far));
    return _mm512_cvtepu16_epi32(_mm256_min_epu8(a, b));
  }
  // float(sum) / float(count) in the lanes of `some` (count > 0), 0 elsewhere.
  STEREO_AVX512_INLINE __m512 Mean(V total, __mmask16* some) {
    const V count = _mm512_srli_epi32(total, 24);
    *some = _mm512_test_epi32_mask(count, count);
    return _mm512_maskz_div_ps(*some, _mm512_cvtepi32_ps(_mm512_and_si512(total, _mm512_set1_epi32(kSumMask))),
                               _mm512_cvtepi32_ps(count));
  }
  STEREO_AVX512_INLINE V Requantize(V total) {
    __mmask16 some;
    const __m512 mean = Mean(total, &some);
    return _mm512_maskz_add_epi32(some, _mm512_cvtps_epi32(mean), _mm512_set1_epi32(kOne));
  }
  struct Means {
    __m512 offset_scaled, inv_scale, empty;
  };
  STEREO_AVX512_INLINE Means MeanConstants(Quant quant, float empty) {
    return {_mm512_set1_ps(quant.offset_scaled), _mm512_set1_ps(quant.inv_scale), _mm512_set1_ps(empty)};
  }
  STEREO_AVX512_INLINE void StoreMeans(float* out, V total, const Means& c) {
    __mmask16 some;
    const __m512 mean = Mean(total, &some);
    const __m512 value = _mm512_mul_ps(_mm512_add_ps(mean, c.offset_scaled), c.inv_scale);
    _mm512_storeu_ps(out, _mm512_mask_blend_ps(some, c.empty, value));
  }
};

}  // namespace
}  // namespace stereo::aggregation::cbca_planes

#define STEREO_PLANES_TARGET STEREO_TARGET_AVX512
#include "cbca_planes_lines.h"

namespace stereo::aggregation::cbca_planes {
namespace {

STEREO_TARGET_AVX512 __attribute__((always_inline)) inline __m512i Load(const uint32_t* p) {
  return _mm512_loadu_si512(p);
}

// r[i] lane j <- r[j] lane i.
STEREO_TARGET_AVX512 __attribute__((always_inline)) inline void Transpose16(__m512i r[16]) {
  __m512i t[16], u[16];
  #pragma GCC unroll 16
  for (int i = 0; i < 16; i += 2) {
    t[i] = _mm512_unpacklo_epi32(r[i], r[i + 1]);
    t[i + 1] = _mm512_unpackhi_epi32(r[i], r[i + 1]);
  }
  #pragma GCC unroll 16
  for (int g = 0; g < 16; g += 4) {
    u[g] = _mm512_unpacklo_epi64(t[g], t[g + 2]);
    u[g + 1] = _mm512_unpackhi_epi64(t[g], t[g + 2]);
    u[g + 2] = _mm512_unpacklo_epi64(t[g + 1], t[g + 3]);
    u[g + 3] = _mm512_unpackhi_epi64(t[g + 1], t[g + 3]);
  }
  // u[4g + m] holds, in 128-bit lane L, column 4L + m of rows 4g .. 4g + 3.
  #pragma GCC unroll 16
  for (int m = 0; m < 4; ++m) {
    const __m512i s_lo = _mm512_shuffle_i32x4(u[m], u[4 + m], 0x44);
    const __m512i s_hi = _mm512_shuffle_i32x4(u[m], u[4 + m], 0xee);
    const __m512i w_lo = _mm512_shuffle_i32x4(u[8 + m], u[12 + m], 0x44);
    const __m512i w_hi = _mm512_shuffle_i32x4(u[8 + m], u[12 + m], 0xee);
    r[m] = _mm512_shuffle_i32x4(s_lo, w_lo, 0x88);
    r[4 + m] = _mm512_shuffle_i32x4(s_lo, w_lo, 0xdd);
    r[8 + m] = _mm512_shuffle_i32x4(s_hi, w_hi, 0x88);
    r[12 + m] = _mm512_shuffle_i32x4(s_hi, w_hi, 0xdd);
  }
}

// x-blocks outside, disparities inside: the volume row is read and written in order. Before the
// transpose a block's vectors are consecutive x (lanes: disparities), so the sums along x are
// one add per vector, carried from block to block per group of 16 disparities.
STEREO_TARGET_AVX512 void QuantizeRow(const float* cells, int nd, int w, Quant quant, uint32_t* rows,
                                      size_t row_stride, float* lo, float* hi) {
  static thread_local std::vector<uint32_t> carries;
  carries.assign(static_cast<size_t>(nd + 15) / 16 * 16, 0u);
  const __m512 offset = _mm512_set1_ps(quant.offset), scale = _mm512_set1_ps(quant.scale);
  const __m512 offset_scaled = _mm512_set1_ps(quant.offset_scaled);
  const __m512 limit = _mm512_set1_ps(FLT_MAX);
  const __m512i top = _mm512_set1_epi32(kQuantMax), one = _mm512_set1_epi32(kOne);
  __m512 a = limit, b = _mm512_set1_ps(-FLT_MAX);  // the range; not computable, so ignored
  for (int x0 = 0; x0 < w; x0 += 16) {
    for (int k0 = 0; k0 < nd; k0 += 16) {
      const int n = nd - k0 < 16 ? nd - k0 : 16;
      const __mmask16 lanes = simd::FirstLanes16(n);
      __m512i r[16];
      #pragma GCC unroll 16
      for (int i = 0; i < 16; ++i) {
        if (x0 + i >= w) {
          r[i] = _mm512_setzero_si512();
          continue;
        }
        const float* cell = cells + static_cast<size_t>(x0 + i) * nd + k0;
        // The same line of the next block's cell: over the disparity blocks, its whole cells.
        if (x0 + 16 + i < w) _mm_prefetch(reinterpret_cast<const char*>(cell + 16 * nd), _MM_HINT_T0);
        const __m512 v = _mm512_maskz_loadu_ps(lanes, cell);
        // |v| < FLT_MAX (ordered: NaN fails).
        const __mmask16 ok = _mm512_cmp_ps_mask(_mm512_abs_ps(v), limit, _CMP_LT_OQ);
        a = _mm512_mask_min_ps(a, ok & lanes, a, v);
        b = _mm512_mask_max_ps(b, ok & lanes, b, v);
        const __m512 t = quant.scale_first ? _mm512_sub_ps(_mm512_mul_ps(v, scale), offset_scaled)
                                           : _mm512_mul_ps(_mm512_sub_ps(v, offset), scale);
        __m512i q = _mm512_cvtps_epi32(t);
        q = _mm512_min_epi32(_mm512_max_epi32(q, _mm512_setzero_si512()), top);
        r[i] = _mm512_maskz_add_epi32(ok, q, one);
      }
      r[0] = _mm512_add_epi32(r[0], Load(&carries[k0]));
      #pragma GCC unroll 16
      for (int i = 1; i < 16; ++i) r[i] = _mm512_add_epi32(r[i], r[i - 1]);
      _mm512_storeu_si512(&carries[k0], r[15]);
      Transpose16(r);
      #pragma GCC unroll 16
      for (int j = 0; j < n; ++j) _mm512_storeu_si512(rows + (k0 + j) * row_stride + x0, r[j]);
    }
  }
  alignas(64) float lanes_lo[16], lanes_hi[16];
  _mm512_store_ps(lanes_lo, a);
  _mm512_store_ps(lanes_hi, b);
  ExtendComputableRange(lanes_lo, 16, lo, hi);
  ExtendComputableRange(lanes_hi, 16, lo, hi);
}

STEREO_TARGET_AVX512 void RowsToCells(const float* rows, size_t row_stride, int w, int nd,
                                      float* cells) {
  // Disparity groups outside, x-blocks inside: 16 plane rows are read side by side, few enough
  // streams for the hardware prefetchers (all nd at each x-block were too many, even with
  // software prefetch); the writes are whole lines either way.
  for (int k0 = 0; k0 < nd; k0 += 16) {
    const int n = nd - k0 < 16 ? nd - k0 : 16;
    const __mmask16 lanes = simd::FirstLanes16(n);
    for (int x0 = 0; x0 < w; x0 += 16) {
      __m512i r[16];
      #pragma GCC unroll 16
      for (int j = 0; j < 16; ++j) {
        if (j >= n) {
          r[j] = _mm512_setzero_si512();
          continue;
        }
        const float* row = rows + (k0 + j) * row_stride + x0;
        r[j] = _mm512_loadu_si512(row);
      }
      Transpose16(r);
      // Whole aligned lines are streamed: the volume is not read back by this stage.
      #pragma GCC unroll 16
      for (int i = 0; i < 16; ++i) {
        if (x0 + i >= w) break;
        float* cell = cells + static_cast<size_t>(x0 + i) * nd + k0;
        if (n == 16 && (reinterpret_cast<uintptr_t>(cell) & 63) == 0) {
          _mm512_stream_si512(reinterpret_cast<__m512i*>(cell), r[i]);
        } else {
          _mm512_mask_storeu_epi32(cell, lanes, r[i]);
        }
      }
    }
  }
  _mm_sfence();
}

// Lanes are the strip's columns, so the sums down them are one add per row.
STEREO_TARGET_AVX512 void StripToLines(const uint32_t* strip, size_t strip_stride, int rows,
                                       uint32_t* lines, size_t line_stride) {
  __m512i sum = _mm512_setzero_si512();
  for (int r0 = 0; r0 < rows; r0 += 16) {
    __m512i r[16];
    #pragma GCC unroll 16
    for (int i = 0; i < 16; ++i) {
      // Rows a plane row apart, a prefetcher's blind spot: fetch the same rows of the next strip
      // (16 lines of 16 rows later), far enough ahead for lines coming from L3 or DRAM. Past the
      // last strip this touches the next row's start: harmless.
      _mm_prefetch(reinterpret_cast<const char*>(strip + (r0 + i) * strip_stride + 16), _MM_HINT_T0);
      sum = _mm512_add_epi32(sum, Load(strip + (r0 + i) * strip_stride));
      r[i] = sum;
    }
    Transpose16(r);
    #pragma GCC unroll 16
    for (int c = 0; c < 16; ++c) _mm512_storeu_si512(lines + c * line_stride + r0, r[c]);
  }
}

// Before the transpose the vectors are columns (lanes: rows), so the sums along the rows are one
// add per vector.
STEREO_TARGET_AVX512 void LinesToStrip(const uint32_t* lines, size_t line_stride, int rows,
                                       uint32_t* strip, size_t strip_stride, uint32_t* row_sums) {
  for (int r0 = 0; r0 < rows; r0 += 16) {
    __m512i r[16];
    #pragma GCC unroll 16
    for (int c = 0; c < 16; ++c) r[c] = Load(lines + c * line_stride + r0);
    if (row_sums != nullptr) {
      r[0] = _mm512_add_epi32(r[0], Load(row_sums + r0));
      #pragma GCC unroll 16
      for (int c = 1; c < 16; ++c) r[c] = _mm512_add_epi32(r[c], r[c - 1]);
      _mm512_storeu_si512(row_sums + r0, r[15]);
    }
    Transpose16(r);
    #pragma GCC unroll 16
    for (int i = 0; i < 16; ++i) _mm512_storeu_si512(strip + (r0 + i) * strip_stride, r[i]);
  }
}

STEREO_TARGET_AVX512 void ValueRange(const float* v, size_t n, float* lo, float* hi) {
  const __m512 limit = _mm512_set1_ps(FLT_MAX);
  __m512 a = _mm512_set1_ps(FLT_MAX), b = _mm512_set1_ps(-FLT_MAX);
  size_t i = 0;
  for (; i + 16 <= n; i += 16) {
    const __m512 x = _mm512_loadu_ps(v + i);
    const __mmask16 ok = _mm512_cmp_ps_mask(_mm512_abs_ps(x), limit, _CMP_LT_OQ);
    a = _mm512_mask_min_ps(a, ok, a, x);
    b = _mm512_mask_max_ps(b, ok, b, x);
  }
  float lo_v = _mm512_reduce_min_ps(a), hi_v = _mm512_reduce_max_ps(b);
  *lo = lo_v;
  *hi = hi_v;
  ExtendComputableRange(v + i, n - i, lo, hi);
}

}  // namespace

const PlaneKernels* Avx512PlaneKernels() {
  static const PlaneKernels kernels{LineSumsOf<Avx512Ops>, LineFusedOf<Avx512Ops>,
                                    LineMeansOf<Avx512Ops>, QuantizeRow,
                                    RowsToCells,            StripToLines,
                                    LinesToStrip,           ValueRange};
  return &kernels;
}

}  // namespace stereo::aggregation::cbca_planes

STEREO_IGNORE_GCC105593_END

#else

namespace stereo::aggregation::cbca_planes {
const PlaneKernels* Avx512PlaneKernels() { return nullptr; }
}  // namespace stereo::aggregation::cbca_planes

#endif
