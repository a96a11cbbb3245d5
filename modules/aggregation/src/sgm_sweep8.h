// Private to the SGM kernels: one sweep of the AVX2 8-bit path-cost recursion (sgm.h), a row at a
// time, for callers that own where the costs come from and where the sums go: the volume sweeps
// (sgm_avx2_u8.cc: rows of the input and output volumes) and the fused census > sgm > wta kernel
// (fused_census_sgm_wta.cc: Hamming rows computed on the fly, sums into a row buffer).
//
// Used when Cmax + P2 <= 255 (uint8 costs): 32 disparities per instruction; all directions of a
// pixel per chunk; the direction sums widened to uint16 in registers and written once per row.
// What made Sweep8x64 faster (sgm_sweep8_avx512.h) did not carry over here (Zen 5 forced onto
// AVX2, fused KITTI D = 128 and 1500x1000 D = 256, alternated binaries, CPU ms): the d +- 1
// neighbours from registers (VPERM2I128 + two VPALIGNR a direction: +10 %, with or without chunk
// k kept in a register; the horizontal direction's split loads reading a never-stored buffer gave
// <= 1 %, so they wait on no store), in-place rings (one more live register a direction: +2..4 %)
// and bodies with constant chunk counts (KITTI level, 1500 +4 %). The ops and spills (16 ymm
// registers) those add cost more than the unaligned loads they replace, so it keeps those loads
// and the guard bytes.
#pragma once

#include "stereo/core/simd.h"
#ifdef STEREO_SIMD_X86
#include <immintrin.h>

#include <algorithm>
#include <cstdint>

#include "sgm_internal.h"
#include "sgm_packed_state.h"
#include "sgm_rings.h"

namespace stereo::aggregation::sgm_internal {

constexpr int kSweep8Pad = 32;  // guard bytes before and after each pixel's path costs (0xFF)

// Horizontal minimum of 32 unsigned bytes.
STEREO_TARGET_AVX2 inline uint8_t MinEpu8(__m256i v) {
  const __m128i m16 = _mm_min_epu8(_mm256_castsi256_si128(v), _mm256_extracti128_si256(v, 1));
  // Each 16-bit lane's low byte becomes the minimum of its two bytes, its high byte 0.
  const __m128i m8 = _mm_min_epu8(m16, _mm_srli_epi16(m16, 8));
  return static_cast<uint8_t>(_mm_extract_epi16(_mm_minpos_epu16(m8), 0));
}

// The fused kernel's 10-bit state row (sgm_packed_state.h) in place of a uint16 dst or add row:
// PackedStateLayout(width, nd), PackedStateBytes(width, nd) bytes, 64-byte aligned.
struct PackedRow {
  uint8_t* dst = nullptr;        // write the sums here, packed (dst row unused)
  const uint8_t* add = nullptr;  // add these packed values (the add row unused)
};

// Whether Sweep8 applies to `p` (uint8 costs with Cmax + P2 <= 255, at most 1024 disparities).
inline bool Sweep8Applies(const Problem& p) { return p.cmax + p.p2 <= 255 && p.nd <= 1024; }

// Where a sweep's cost rows come from, which decides whether it prefetches them (12 pixels
// ahead, like its state rows): a volume in memory (yes), or a row computed just before the sweep
// row (the fused kernel's Hamming rows, still in L2 / L3, where the hardware prefetcher keeps up
// and the prefetch loops only cost: fused AVX-512 1500x1000 D = 256 -4 %, 2964x2000 D = 512
// -4.7 % CPU without them, alternated on a loaded machine).
enum class CostRows { kFromVolume, kJustComputed };

// The forward (backward = false: rows top to bottom, pixels left to right, p.dirs) or backward
// (mirrored) half of the directions. Row(i, ...) must be called for i = 0, 1, ..., height - 1.
template <int kDirs, bool kAdaptive>
class Sweep8 {
 public:
  static constexpr bool kRowParts = false;  // whole rows only (Sweep8x64 has RowPart)
  Sweep8(const Problem& p, bool backward, CostRows cost_rows = CostRows::kFromVolume)
      : p_(p), backward_(backward), prefetch_costs_(cost_rows == CostRows::kFromVolume), ndp_((p.nd + 31) / 32 * 32),
        full_(p.nd / 32 * 32), rings_(p, ndp_, kSweep8Pad), tail_costs_(32, 0xFF),
        packed_(static_cast<size_t>(p.width), p.nd) {}

  // Sweep row i (image row y = i, or height - 1 - i backward). `costs`: the image row's W x nd
  // uint8 costs (disparity innermost; values above Cmax count as Cmax). Writes
  // dst[x * nd + k] = (add ? add[x * nd + k] : 0) + sum over this sweep's directions of L(x, k)
  // (uint16, exact: sgm.h). Pixel x's costs, add and dst values start at x * stride (>= nd).
  // `stream`: store whole chunks of dst with non-temporal stores (only when add is null, stride %
  // 32 == 0 and dst is 64-byte aligned); the caller fences (_mm_sfence) before publishing.
  // `packed`: read the add values from, or write the sums to, a packed state row instead (the
  // layout's low bytes streamed where every pixel is 32-byte aligned, else stored up to nd
  // rounded up to 8: lanes past nd hold guard sums, never read back as results).
  // With no dst and no packed row, only the path costs advance (a checkpoint pass: no sums).
  STEREO_TARGET_AVX2 void Row(int i, const uint8_t* costs, const uint16_t* add, uint16_t* dst, bool stream,
                              size_t stride, const PackedRow& packed = {}) {
    if (dst == nullptr && packed.dst == nullptr) {
      RowImpl<RowMode::kPathsOnly>(i, costs, add, dst, stream, stride, packed);
    } else if (packed.dst != nullptr) {
      RowImpl<RowMode::kPackedOut>(i, costs, add, dst, stream, stride, packed);
    } else if (packed.add != nullptr) {
      RowImpl<RowMode::kPackedIn>(i, costs, add, dst, stream, stride, packed);
    } else {
      RowImpl<RowMode::kRows>(i, costs, add, dst, stream, stride, packed);
    }
  }

  // The state carried between rows (PathRings::SaveState / RestoreState), for checkpoints; a
  // sweep may change direction between them (the rings have the same shape both ways).
  PathRings<uint8_t, kDirs>& rings() { return rings_; }
  void set_backward(bool backward) { backward_ = backward; }

 private:
  // Where a row's sums go (one body each: no per-chunk branches on it): uint16 rows (dst, add),
  // the packed state out or in, or nowhere.
  enum class RowMode { kRows, kPackedOut, kPackedIn, kPathsOnly };

  template <RowMode kMode>
  STEREO_TARGET_AVX2 void RowImpl(int i, const uint8_t* costs, const uint16_t* add, uint16_t* dst, bool stream,
                                  size_t stride, const PackedRow& packed) {
    const Problem& p = p_;
    const int y = backward_ ? p.height - 1 - i : i;
    rings_.BeginRow(i);
    const __m256i vcmax = _mm256_set1_epi8(static_cast<char>(p.cmax));
    const __m256i vp1 = _mm256_set1_epi8(static_cast<char>(std::min<uint32_t>(p.p1, 255)));
    const __m256i vp2 = _mm256_set1_epi8(static_cast<char>(p.p2));
    const __m256i vzero = _mm256_setzero_si256();
    const __m256i vones = _mm256_set1_epi8(1);
    alignas(32) uint16_t tail_sums[32];
    const size_t low_stride = packed_.low_stride, groups = packed_.groups;
    const bool stream_packed = low_stride % 32 == 0;  // every pixel's low bytes 32-byte aligned
    uint64_t* packed_high =
        kMode == RowMode::kPackedOut ? reinterpret_cast<uint64_t*>(packed.dst + packed_.HighOffset()) : nullptr;
    const uint64_t* add_high =
        kMode == RowMode::kPackedIn ? reinterpret_cast<const uint64_t*>(packed.add + packed_.HighOffset()) : nullptr;
    const int nd = p.nd, full = full_, ndp = ndp_;
    for (int j = 0; j < p.width; ++j) {
      const int x = backward_ ? p.width - 1 - j : j;
      const uint8_t* c8 = costs + x * stride;
      // A last partial chunk goes through tail_costs_: min(c, Cmax) and pad lanes 0xFF, which
      // then stay 0xFF in L as the upper guard of the last disparity.
      for (int k = full; k < nd; ++k) {
        tail_costs_.get()[k - full] = static_cast<uint8_t>(std::min<uint32_t>(c8[k], p.cmax));
      }
      if (j + kPrefetchPixels < p.width) {
        const int xa = backward_ ? x - kPrefetchPixels : x + kPrefetchPixels;
        const char* in_ahead = reinterpret_cast<const char*>(costs + xa * stride);
        if (prefetch_costs_) {
          for (int b = 0; b < nd; b += 64) _mm_prefetch(in_ahead + b, _MM_HINT_T0);
        }
        if (kMode == RowMode::kRows && add != nullptr) {
          const char* add_ahead = reinterpret_cast<const char*>(add + xa * stride);
          for (int b = 0; b < 2 * nd; b += 64) _mm_prefetch(add_ahead + b, _MM_HINT_T0);
        }
        if (kMode == RowMode::kPackedIn) {
          const char* add_ahead = reinterpret_cast<const char*>(packed.add + xa * low_stride);
          for (int b = 0; b < nd; b += 64) _mm_prefetch(add_ahead + b, _MM_HINT_T0);
          _mm_prefetch(reinterpret_cast<const char*>(add_high + xa * groups), _MM_HINT_T0);
        }
      }
      typename PathRings<uint8_t, kDirs>::PixelSteps steps;
      if (j >= rings_.InteriorBegin() && j < rings_.InteriorEnd()) {
        rings_.template GatherInterior<kAdaptive>(p, backward_, y, x, j, &steps);
      } else {
        rings_.template Gather<kAdaptive>(p, backward_, y, x, j, &steps);
      }
      const uint8_t* const* lp = steps.prev;
      uint8_t* const* l = steps.cur;
      __m256i vminp[kDirs], vmin[kDirs], vp2_dir[kAdaptive ? kDirs : 1];
#pragma GCC unroll 8
      for (int t = 0; t < kDirs; ++t) {
        if constexpr (kAdaptive) vp2_dir[t] = _mm256_set1_epi8(static_cast<char>(steps.p2[t]));
        vminp[t] = _mm256_set1_epi8(static_cast<char>(steps.prev_min[t]));
        vmin[t] = _mm256_set1_epi8(-1);
      }
      uint16_t* dst16 = dst + x * stride;
      const uint16_t* add16 = add == nullptr ? nullptr : add + x * stride;
      for (int k = 0; k < ndp; k += 32) {
        const bool tail = k == full;  // the partial last chunk, if any
        const __m256i cv =
            tail ? _mm256_load_si256(reinterpret_cast<const __m256i*>(tail_costs_.get()))
                 : _mm256_min_epu8(_mm256_loadu_si256(reinterpret_cast<const __m256i*>(c8 + k)), vcmax);
        // Direction sums in uint16, lanes interleaved as unpacklo/unpackhi leave them; for the
        // packed state out, in 8 bits with their carries counted (bits 8 and 9: the sum of <= 4
        // path costs is < 1024, PackedStateFits), which the layout takes as they are.
        __m256i sum_lo = vzero, sum_hi = vzero, sum8 = vzero;
        __m256i carries = _mm256_set1_epi8(static_cast<char>(kDirs - 1));  // less one per add without
        __m256i pending = vzero;  // an even direction's costs, until the odd one's
#pragma GCC unroll 8
        for (int t = 0; t < kDirs; ++t) {
          const __m256i a = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(lp[t] + k));
          const __m256i b = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(lp[t] + k - 1));
          const __m256i e = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(lp[t] + k + 1));
          // Exact in 8 bits: a saturated L(d±1) + P1 = 255 never beats a (<= 255); every
          // candidate is >= minp; the result is <= Cmax + P2 <= 255 (sgm.h).
          __m256i m = _mm256_min_epu8(_mm256_adds_epu8(_mm256_min_epu8(b, e), vp1), a);
          m = _mm256_min_epu8(_mm256_sub_epi8(m, vminp[t]), kAdaptive ? vp2_dir[t] : vp2);
          const __m256i v = _mm256_adds_epu8(cv, m);
          _mm256_store_si256(reinterpret_cast<__m256i*>(l[t] + k), v);
          vmin[t] = _mm256_min_epu8(vmin[t], v);
          if constexpr (kMode == RowMode::kPackedOut) {
            if (t == 0) {
              sum8 = v;
            } else {
              sum8 = _mm256_add_epi8(sum8, v);
              // No carry exactly where the wrapped sum is still >= the value added.
              carries = _mm256_add_epi8(carries, _mm256_cmpeq_epi8(_mm256_max_epu8(sum8, v), sum8));
            }
          } else if constexpr (kMode != RowMode::kPathsOnly) {
            if (t % 2 == 0 && t + 1 < kDirs) {
              pending = v;  // summed with the next direction's
            } else if (t % 2 == 0) {
              sum_lo = _mm256_add_epi16(sum_lo, _mm256_unpacklo_epi8(v, vzero));
              sum_hi = _mm256_add_epi16(sum_hi, _mm256_unpackhi_epi8(v, vzero));
            } else {
              // A pair of directions at once: their bytes interleaved, each pair of lanes summed
              // into a uint16 lane (VPMADDUBSW by ones, exact: <= 510), in unpacked order.
              sum_lo = _mm256_add_epi16(sum_lo, _mm256_maddubs_epi16(_mm256_unpacklo_epi8(pending, v), vones));
              sum_hi = _mm256_add_epi16(sum_hi, _mm256_maddubs_epi16(_mm256_unpackhi_epi8(pending, v), vones));
            }
          }
        }
        if constexpr (kMode == RowMode::kPathsOnly) continue;
        // Packed state: this chunk's low bytes and high word, and the pixel's low bytes from k on in
        // its last chunk (whole chunks pass 32 as a constant: their inlined helpers keep no tail branch).
        const size_t low_at = static_cast<size_t>(x) * low_stride + k, high_at = static_cast<size_t>(x) * groups + k / 32;
        const int tail_bytes = static_cast<int>(low_stride) - full;
        if constexpr (kMode == RowMode::kPackedOut) {
          if (tail) {
            StoreGroupBytesAvx2(sum8, carries, packed.dst + low_at, tail_bytes, stream_packed, packed_high + high_at);
          } else {
            StoreGroupBytesAvx2(sum8, carries, packed.dst + low_at, 32, stream_packed, packed_high + high_at);
          }
          continue;
        }
        if constexpr (kMode == RowMode::kPackedIn) {  // the state's values added in unpacked order
          __m256i a_lo, a_hi;
          if (tail) {
            LoadGroupUnpackedAvx2(packed.add + low_at, tail_bytes, add_high + high_at, &a_lo, &a_hi);
          } else {
            LoadGroupUnpackedAvx2(packed.add + low_at, 32, add_high + high_at, &a_lo, &a_hi);
          }
          sum_lo = _mm256_add_epi16(sum_lo, a_lo);
          sum_hi = _mm256_add_epi16(sum_hi, a_hi);
          if (!tail) {
            // In disparity order as 128-bit quarters (unpacklo holds chunk lanes 0-7 and 16-23,
            // unpackhi 8-15 and 24-31): two stores more, two cross-lane permutes fewer.
            __m128i* q = reinterpret_cast<__m128i*>(dst16 + k);
            _mm_storeu_si128(q, _mm256_castsi256_si128(sum_lo));
            _mm_storeu_si128(q + 1, _mm256_castsi256_si128(sum_hi));
            _mm_storeu_si128(q + 2, _mm256_extracti128_si256(sum_lo, 1));
            _mm_storeu_si128(q + 3, _mm256_extracti128_si256(sum_hi, 1));
            continue;
          }
        }
        // Back to disparity order: unpacklo holds chunk lanes 0-7 and 16-23, unpackhi 8-15, 24-31.
        __m256i s0, s1;
        SwapMiddleLanesAvx2(sum_lo, sum_hi, &s0, &s1);
        if (tail) {
          _mm256_store_si256(reinterpret_cast<__m256i*>(tail_sums), s0);
          _mm256_store_si256(reinterpret_cast<__m256i*>(tail_sums + 16), s1);
          for (int d = 0; d < nd - full; ++d) {
            dst16[k + d] = static_cast<uint16_t>((add16 ? add16[k + d] : 0) + tail_sums[d]);
          }
          continue;
        }
        __m256i* o = reinterpret_cast<__m256i*>(dst16 + k);
        if (kMode == RowMode::kRows && add16 != nullptr) {
          const __m256i* a = reinterpret_cast<const __m256i*>(add16 + k);
          _mm256_storeu_si256(o, _mm256_add_epi16(_mm256_loadu_si256(a), s0));
          _mm256_storeu_si256(o + 1, _mm256_add_epi16(_mm256_loadu_si256(a + 1), s1));
        } else if (kMode == RowMode::kRows && stream) {
          _mm256_stream_si256(o, s0);  // not read again soon: no read-for-ownership
          _mm256_stream_si256(o + 1, s1);
        } else {
          _mm256_storeu_si256(o, s0);
          _mm256_storeu_si256(o + 1, s1);
        }
      }
#pragma GCC unroll 8
      for (int t = 0; t < kDirs; ++t) *steps.cur_min[t] = MinEpu8(vmin[t]);
    }
  }

  static constexpr int kPrefetchPixels = 12;
  const Problem& p_;
  bool backward_;
  bool prefetch_costs_;  // CostRows::kFromVolume
  int ndp_, full_;
  PathRings<uint8_t, kDirs> rings_;
  AlignedArray<uint8_t> tail_costs_;
  PackedStateLayout packed_;  // of a packed state row
};

}  // namespace stereo::aggregation::sgm_internal
#endif  // STEREO_SIMD_X86
