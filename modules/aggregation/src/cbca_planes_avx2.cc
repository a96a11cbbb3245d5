// The AVX2 forms of cbca's plane kernels (cbca_planes.h), 8 cells of a line per vector: the same
// integer sums and float operations per cell as the scalar forms, so the same bits. AVX2 has no
// two-table permute, so a segment end is two VPERMD (one per block) and a blend on bit 3 of the
// index; the in-register scan shifts within 128-bit halves, then carries across them. The line loops
// themselves are cbca_planes_lines.h's, over Avx2Ops. The fixed-count loops over a block's
// vectors are unrolled by pragma, as in cbca_planes_avx512.cc, so the blocks stay in registers.
#include "cbca_planes.h"

#include "stereo/core/simd.h"

#ifdef STEREO_SIMD_X86
#include <immintrin.h>

#include <cfloat>
#include <cstdint>
#include <vector>

namespace stereo::aggregation::cbca_planes {
namespace {

#define STEREO_AVX2_INLINE STEREO_TARGET_AVX2 __attribute__((always_inline)) inline
#define STEREO_AVX2_STATIC STEREO_TARGET_AVX2 __attribute__((always_inline)) static inline

STEREO_AVX2_INLINE __m256i Lanes() { return _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7); }

// Lane i of (a, b) seen as one 16-lane table, by the low four bits of index[i].
STEREO_AVX2_INLINE __m256i Lookup(__m256i a, __m256i b, __m256i index) {
  const __m256 lo = _mm256_castsi256_ps(_mm256_permutevar8x32_epi32(a, index));
  const __m256 hi = _mm256_castsi256_ps(_mm256_permutevar8x32_epi32(b, index));
  return _mm256_castps_si256(_mm256_blendv_ps(lo, hi, _mm256_castsi256_ps(_mm256_slli_epi32(index, 28))));
}

STEREO_AVX2_INLINE __m256i Load(const uint32_t* p) {
  return _mm256_loadu_si256(reinterpret_cast<const __m256i*>(p));
}
STEREO_AVX2_INLINE void Store(uint32_t* p, __m256i v) {
  _mm256_storeu_si256(reinterpret_cast<__m256i*>(p), v);
}

// The vector operations of the line loops (cbca_planes_lines.h), 8 cells per vector.
struct Avx2Ops {
  using V = __m256i;
  static constexpr int kLanes = 8;
  STEREO_AVX2_STATIC V Zero() { return _mm256_setzero_si256(); }
  STEREO_AVX2_STATIC V Load(const uint32_t* p) { return cbca_planes::Load(p); }
  STEREO_AVX2_STATIC void Store(uint32_t* p, V v) { cbca_planes::Store(p, v); }
  STEREO_AVX2_STATIC void Stream(uint32_t* p, V v) { _mm256_stream_si256(reinterpret_cast<V*>(p), v); }
  STEREO_AVX2_STATIC void Fence() { _mm_sfence(); }
  // Two shift-and-add steps within each 128-bit half (in-lane byte shifts, one-cycle on every
  // AVX2 core, where the lane-crossing VPERMD shifts they replace take three cycles and, on Zen 1,
  // several uops), the low half's last sum into the high half (VINSERTI128 of the broadcast, not
  // VPERM2I128: 8 uops on Zen 1), then the previous block's last sum. Integer adds in another
  // order: the same sums.
  STEREO_AVX2_STATIC V Scan(V v, V previous) {
    v = _mm256_add_epi32(v, _mm256_slli_si256(v, 4));
    v = _mm256_add_epi32(v, _mm256_slli_si256(v, 8));
    const __m128i low_last = _mm256_castsi256_si128(_mm256_shuffle_epi32(v, 0xff));  // lane 3 x 4
    v = _mm256_add_epi32(v, _mm256_inserti128_si256(_mm256_setzero_si256(), low_last, 1));
    return _mm256_add_epi32(v, _mm256_permutevar8x32_epi32(previous, _mm256_set1_epi32(7)));
  }
  // I[x + hi] in (cur, next) and I[x - lo - 1] in (prev, cur) as 16-entry table indices.
  STEREO_AVX2_STATIC V HiIndex(V arms) { return _mm256_add_epi32(Lanes(), arms); }
  STEREO_AVX2_STATIC V LoIndex(V arms) {
    return _mm256_sub_epi32(_mm256_add_epi32(Lanes(), _mm256_set1_epi32(7)), _mm256_srli_epi32(arms, 8));
  }
  STEREO_AVX2_STATIC V Segment(V prev, V cur, V next, V hi_index, V lo_index) {
    return _mm256_sub_epi32(Lookup(cur, next, hi_index), Lookup(prev, cur, lo_index));
  }
  STEREO_AVX2_STATIC V Arms(const uint16_t* near, const uint16_t* far) {
    const __m128i a = _mm_loadu_si128(reinterpret_cast<const __m128i*>(near));
    const __m128i b = _mm_loadu_si128(reinterpret_cast<const __m128i*>(far));
    return _mm256_cvtepu16_epi32(_mm_min_epu8(a, b));
  }
  // float(sum) / float(count) where the count is not 0 (`some`); the divisor is at least 1, so
  // an empty segment (sum 0) gives 0 without a 0 / 0.
  STEREO_AVX2_STATIC __m256 Mean(V total, V* some) {
    const V count = _mm256_srli_epi32(total, 24);
    *some = _mm256_cmpgt_epi32(count, _mm256_setzero_si256());
    return _mm256_div_ps(_mm256_cvtepi32_ps(_mm256_and_si256(total, _mm256_set1_epi32(kSumMask))),
                         _mm256_cvtepi32_ps(_mm256_max_epi32(count, _mm256_set1_epi32(1))));
  }
  STEREO_AVX2_STATIC V Requantize(V total) {
    V some;
    const __m256 mean = Mean(total, &some);
    return _mm256_and_si256(_mm256_add_epi32(_mm256_cvtps_epi32(mean), _mm256_set1_epi32(kOne)), some);
  }
  struct Means {
    __m256 offset_scaled, inv_scale, empty;
  };
  STEREO_AVX2_STATIC Means MeanConstants(Quant quant, float empty) {
    return {_mm256_set1_ps(quant.offset_scaled), _mm256_set1_ps(quant.inv_scale), _mm256_set1_ps(empty)};
  }
  STEREO_AVX2_STATIC void StoreMeans(float* out, V total, const Means& c) {
    V some;
    const __m256 mean = Mean(total, &some);
    const __m256 value = _mm256_mul_ps(_mm256_add_ps(mean, c.offset_scaled), c.inv_scale);
    _mm256_storeu_ps(out, _mm256_blendv_ps(c.empty, value, _mm256_castsi256_ps(some)));
  }
};

}  // namespace
}  // namespace stereo::aggregation::cbca_planes

#define STEREO_PLANES_TARGET STEREO_TARGET_AVX2
#include "cbca_planes_lines.h"

namespace stereo::aggregation::cbca_planes {
namespace {

// r[i] lane j <- r[j] lane i.
STEREO_AVX2_INLINE void Transpose8(__m256i r[8]) {
  __m256i t[8], u[8];
  #pragma GCC unroll 16
  for (int i = 0; i < 8; i += 2) {
    t[i] = _mm256_unpacklo_epi32(r[i], r[i + 1]);
    t[i + 1] = _mm256_unpackhi_epi32(r[i], r[i + 1]);
  }
  #pragma GCC unroll 16
  for (int g = 0; g < 8; g += 4) {
    u[g] = _mm256_unpacklo_epi64(t[g], t[g + 2]);
    u[g + 1] = _mm256_unpackhi_epi64(t[g], t[g + 2]);
    u[g + 2] = _mm256_unpacklo_epi64(t[g + 1], t[g + 3]);
    u[g + 3] = _mm256_unpackhi_epi64(t[g + 1], t[g + 3]);
  }
  // u[4g + m] holds, in 128-bit half L, column 4L + m of rows 4g .. 4g + 3.
  #pragma GCC unroll 16
  for (int m = 0; m < 4; ++m) {
    r[m] = _mm256_permute2x128_si256(u[m], u[4 + m], 0x20);
    r[4 + m] = _mm256_permute2x128_si256(u[m], u[4 + m], 0x31);
  }
}

STEREO_AVX2_INLINE __m256i LaneMask(int n) {
  return _mm256_cmpgt_epi32(_mm256_set1_epi32(n), Lanes());
}

// As the AVX-512 form: the sums along x are added before the transpose, carried per group of 8
// disparities.
STEREO_TARGET_AVX2 void QuantizeRow(const float* cells, int nd, int w, Quant quant, uint32_t* rows,
                                    size_t row_stride, float* lo, float* hi) {
  static thread_local std::vector<uint32_t> carries;
  carries.assign(static_cast<size_t>(nd + 7) / 8 * 8, 0u);
  const __m256 offset = _mm256_set1_ps(quant.offset), scale = _mm256_set1_ps(quant.scale);
  const __m256 offset_scaled = _mm256_set1_ps(quant.offset_scaled);
  const __m256 limit = _mm256_set1_ps(FLT_MAX), sign = _mm256_set1_ps(-0.0f);
  const __m256i top = _mm256_set1_epi32(kQuantMax), one = _mm256_set1_epi32(kOne);
  const int wp = (w + 15) / 16 * 16;
  __m256 a = limit, b = _mm256_set1_ps(-FLT_MAX);  // the range; not computable, so ignored
  for (int x0 = 0; x0 < wp; x0 += 8) {
    for (int k0 = 0; k0 < nd; k0 += 8) {
      const int n = nd - k0 < 8 ? nd - k0 : 8;
      const __m256i lanes = LaneMask(n);
      const __m256 used = _mm256_castsi256_ps(lanes);
      __m256i r[8];
      #pragma GCC unroll 16
      for (int i = 0; i < 8; ++i) {
        if (x0 + i >= w) {
          r[i] = _mm256_setzero_si256();
          continue;
        }
        const float* cell = cells + static_cast<size_t>(x0 + i) * nd + k0;
        if (x0 + 8 + i < w) _mm_prefetch(reinterpret_cast<const char*>(cell + 8 * nd), _MM_HINT_T0);
        const __m256 v = _mm256_maskload_ps(cell, lanes);
        // |v| < FLT_MAX (ordered: NaN fails).
        const __m256 ok = _mm256_cmp_ps(_mm256_andnot_ps(sign, v), limit, _CMP_LT_OQ);
        const __m256 counted = _mm256_and_ps(ok, used);
        a = _mm256_blendv_ps(a, _mm256_min_ps(a, v), counted);
        b = _mm256_blendv_ps(b, _mm256_max_ps(b, v), counted);
        const __m256 t = quant.scale_first ? _mm256_sub_ps(_mm256_mul_ps(v, scale), offset_scaled)
                                           : _mm256_mul_ps(_mm256_sub_ps(v, offset), scale);
        __m256i q = _mm256_cvtps_epi32(t);
        q = _mm256_min_epi32(_mm256_max_epi32(q, _mm256_setzero_si256()), top);
        r[i] = _mm256_and_si256(_mm256_add_epi32(q, one), _mm256_castps_si256(ok));
      }
      r[0] = _mm256_add_epi32(r[0], Load(&carries[k0]));
      #pragma GCC unroll 16
      for (int i = 1; i < 8; ++i) r[i] = _mm256_add_epi32(r[i], r[i - 1]);
      Store(&carries[k0], r[7]);
      Transpose8(r);
      #pragma GCC unroll 16
      for (int j = 0; j < n; ++j) Store(rows + (k0 + j) * row_stride + x0, r[j]);
    }
  }
  alignas(32) float lanes_lo[8], lanes_hi[8];
  _mm256_store_ps(lanes_lo, a);
  _mm256_store_ps(lanes_hi, b);
  ExtendComputableRange(lanes_lo, 8, lo, hi);
  ExtendComputableRange(lanes_hi, 8, lo, hi);
}

STEREO_TARGET_AVX2 void RowsToCells(const float* rows, size_t row_stride, int w, int nd,
                                    float* cells) {
  for (int x0 = 0; x0 < w; x0 += 8) {
    for (int k0 = 0; k0 < nd; k0 += 8) {
      const int n = nd - k0 < 8 ? nd - k0 : 8;
      const __m256i lanes = LaneMask(n);
      __m256i r[8];
      #pragma GCC unroll 16
      for (int j = 0; j < 8; ++j) {
        if (j >= n) {
          r[j] = _mm256_setzero_si256();
          continue;
        }
        const float* row = rows + (k0 + j) * row_stride + x0;
        if (x0 + 16 < w) _mm_prefetch(reinterpret_cast<const char*>(row + 16), _MM_HINT_T0);
        r[j] = _mm256_castps_si256(_mm256_loadu_ps(row));
      }
      Transpose8(r);
      // Plain stores for whole groups: VMASKMOVPS to memory is microcoded on AMD cores (tens of
      // uops on Zen 1 and 2), and only the last group of an nd that is not a multiple of 8 needs it.
      #pragma GCC unroll 16
      for (int i = 0; i < 8; ++i) {
        if (x0 + i >= w) break;
        float* cell = cells + static_cast<size_t>(x0 + i) * nd + k0;
        if (n == 8) _mm256_storeu_ps(cell, _mm256_castsi256_ps(r[i]));
        else _mm256_maskstore_ps(cell, lanes, _mm256_castsi256_ps(r[i]));
      }
    }
  }
}

// Lanes are the strip's columns, so the sums down them are one add per row.
STEREO_TARGET_AVX2 void StripToLines(const uint32_t* strip, size_t strip_stride, int rows,
                                     uint32_t* lines, size_t line_stride) {
  __m256i sums[2] = {_mm256_setzero_si256(), _mm256_setzero_si256()};
  for (int r0 = 0; r0 < rows; r0 += 8) {
    #pragma GCC unroll 16
    for (int half = 0; half < 16; half += 8) {
      __m256i r[8];
      __m256i& sum = sums[half / 8];
      #pragma GCC unroll 16
      for (int i = 0; i < 8; ++i) {
        sum = _mm256_add_epi32(sum, Load(strip + (r0 + i) * strip_stride + half));
        r[i] = sum;
      }
      Transpose8(r);
      #pragma GCC unroll 16
      for (int c = 0; c < 8; ++c) Store(lines + (half + c) * line_stride + r0, r[c]);
    }
  }
}

// As the AVX-512 form: the sums along the rows are added before the transpose.
STEREO_TARGET_AVX2 void LinesToStrip(const uint32_t* lines, size_t line_stride, int rows,
                                     uint32_t* strip, size_t strip_stride, uint32_t* row_sums) {
  for (int r0 = 0; r0 < rows; r0 += 8) {
    #pragma GCC unroll 16
    for (int half = 0; half < 16; half += 8) {
      __m256i r[8];
      #pragma GCC unroll 16
      for (int c = 0; c < 8; ++c) r[c] = Load(lines + (half + c) * line_stride + r0);
      if (row_sums != nullptr) {
        r[0] = _mm256_add_epi32(r[0], Load(row_sums + r0));
        #pragma GCC unroll 16
        for (int c = 1; c < 8; ++c) r[c] = _mm256_add_epi32(r[c], r[c - 1]);
        Store(row_sums + r0, r[7]);
      }
      Transpose8(r);
      #pragma GCC unroll 16
      for (int i = 0; i < 8; ++i) Store(strip + (r0 + i) * strip_stride + half, r[i]);
    }
  }
}

STEREO_TARGET_AVX2 void ValueRange(const float* v, size_t n, float* lo, float* hi) {
  const __m256 limit = _mm256_set1_ps(FLT_MAX), sign = _mm256_set1_ps(-0.0f);
  const __m256 low = _mm256_set1_ps(-FLT_MAX);
  __m256 a = limit, b = low;
  size_t i = 0;
  for (; i + 8 <= n; i += 8) {
    const __m256 x = _mm256_loadu_ps(v + i);
    const __m256 ok = _mm256_cmp_ps(_mm256_andnot_ps(sign, x), limit, _CMP_LT_OQ);
    a = _mm256_min_ps(a, _mm256_blendv_ps(limit, x, ok));
    b = _mm256_max_ps(b, _mm256_blendv_ps(low, x, ok));
  }
  alignas(32) float av[8], bv[8];
  _mm256_store_ps(av, a);
  _mm256_store_ps(bv, b);
  float lo_v = av[0], hi_v = bv[0];
  for (int j = 1; j < 8; ++j) {
    lo_v = av[j] < lo_v ? av[j] : lo_v;
    hi_v = bv[j] > hi_v ? bv[j] : hi_v;
  }
  *lo = lo_v;
  *hi = hi_v;
  ExtendComputableRange(v + i, n - i, lo, hi);
}

}  // namespace

const PlaneKernels* Avx2PlaneKernels() {
  static const PlaneKernels kernels{LineSumsOf<Avx2Ops>, LineFusedOf<Avx2Ops>,
                                    LineMeansOf<Avx2Ops>, QuantizeRow,
                                    RowsToCells,          StripToLines,
                                    LinesToStrip,         ValueRange};
  return &kernels;
}

}  // namespace stereo::aggregation::cbca_planes

#else

namespace stereo::aggregation::cbca_planes {
const PlaneKernels* Avx2PlaneKernels() { return nullptr; }
}  // namespace stereo::aggregation::cbca_planes

#endif
