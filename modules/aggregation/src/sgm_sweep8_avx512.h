// Private to the SGM kernels: the AVX-512BW form of Sweep8 (sgm_sweep8.h), same recursion and
// interface, 64 disparities per instruction; a last partial chunk goes through masked loads and
// stores instead of staging buffers. Chosen at run time when ActiveSimd() is avx512 (simd.h).
// Unlike Sweep8 it keeps its di = 1 directions in place (PathRings kInPlace: half the ring
// memory), takes every direction's d±1 neighbours from registers (no guard bytes between the
// pixels' costs), and compiles one body per sum destination and for D = 128 / 256 / 512 (constant
// chunk counts, no per-chunk branches). Each
// of these measured faster on the KITTI fused kernel (one thread, same run as the previous build).
// It sweeps one row at a time: two rows at once (row i + 1 two pixels behind row i, so that it
// reads the vertical rings row i has just stored) gave the same bits but measured slower (fused,
// 1 thread, CPU: KITTI +4.7 %, 1500x1000 level, 2964x2000 +11 %): each row's scalar state doubles
// the per-pixel set-up, which costs more than the ring reads from L1 save. Rolled chunk loops
// instead of the constant-count bodies: 1500x1000 +11 %, 2964x2000 level.
#pragma once

#include "stereo/base/simd_kernel.h"
#include "stereo/core/simd.h"
#ifdef STEREO_SIMD_X86
#define STEREO_SGM_AVX512 1
#include <immintrin.h>

#include <algorithm>
#include <cassert>
#include <cstdint>

#include "sgm_internal.h"
#include "sgm_rings.h"
#include "sgm_sweep8.h"

STEREO_IGNORE_GCC105593_BEGIN

namespace stereo::aggregation::sgm_internal {

// Guard bytes between the pixels' path costs: none, the neighbours outside [0, ndp) are 0xFF in
// registers (rings of 64-byte aligned pixels, ndp bytes each).
constexpr int kSweep8x64Pad = 0;

// Whether to run Sweep8x64 rather than the 32-lane Sweep8: only where it is allowed and pads no
// more lanes (D rounded up to 64 equals D rounded up to 32), so it does the same work in half the
// instructions. Measured on Zen 4 (KITTI, 1 thread): D = 128 62 vs 75 ms, but D = 16 71 vs 48 ms
// with the 64-lane sweep (four times the lanes, masked stores).
inline bool UseSweep8x64(const Problem& p) {
  return ActiveSimd() == SimdLevel::kAvx512 && (p.nd + 63) / 64 * 64 == (p.nd + 31) / 32 * 32;
}

// VPERMT2B (VBMI): lane i of the result is byte idx[i] of the pair (t0: 0-63, t1: 64-127). Asm,
// because a function's target cannot follow a template parameter: the sweep's bodies keep the
// AVX-512BW target with and without VBMI, and the non-VBMI body holds no VBMI instruction by
// construction. Runs only where UseAvx512Vbmi().
STEREO_TARGET_AVX512 inline __m512i PermuteBytePairVbmi(__m512i t0, __m512i idx, __m512i t1) {
  __asm__("vpermt2b %2, %1, %0" : "+v"(t0) : "v"(idx), "v"(t1));
  return t0;
}

// The permute indices of a chunk's d - 1 neighbours from (chunk k - 1, chunk k) -- lane 0 takes
// byte 63 of chunk k - 1, lane i > 0 byte i - 1 of chunk k -- and of its d + 1 neighbours from
// (chunk k, chunk k + 1): lane i < 63 takes byte i + 1 of chunk k, lane 63 byte 0 of chunk k + 1.
struct NeighbourBytes {
  alignas(64) uint8_t down[64];
  alignas(64) uint8_t up[64];
};
constexpr NeighbourBytes MakeNeighbourBytes() {
  NeighbourBytes n{};
  for (int i = 0; i < 64; ++i) {
    n.down[i] = static_cast<uint8_t>(i == 0 ? 63 : 64 + i - 1);
    n.up[i] = static_cast<uint8_t>(i + 1);
  }
  return n;
}
inline constexpr NeighbourBytes kNeighbourBytes = MakeNeighbourBytes();

template <int kDirs, bool kAdaptive>
class Sweep8x64 {
 public:
  static constexpr bool kRowParts = true;  // RowPart below
  Sweep8x64(const Problem& p, bool backward, CostRows cost_rows = CostRows::kFromVolume)
      : p_(p), backward_(backward), prefetch_costs_(cost_rows == CostRows::kFromVolume), ndp_((p.nd + 63) / 64 * 64),
        full_(p.nd / 64 * 64), rings_(p, ndp_, kSweep8x64Pad), packed_(static_cast<size_t>(p.width), p.nd),
        vbmi_(UseAvx512Vbmi()) {
    assert(p.dirs[0].di == 0 && p.dirs[0].dj == 1);  // Row's t = 0 is the horizontal direction
  }

  // As Sweep8::Row; `stream` needs nd % 32 == 0 and a 64-byte aligned dst. `packed`: as there
  // (streamed where every pixel's low bytes are 64-byte aligned, else masked stores). With no dst
  // and no packed row, only the path costs advance (a checkpoint pass: no sums at all).
  STEREO_TARGET_AVX512 void Row(int i, const uint8_t* costs, const uint16_t* add, uint16_t* dst,
                                bool stream, size_t stride, const PackedRow& packed = {}) {
    rings_.BeginRow(i);
    const PixelSpan whole{0, p_.width, 0};
    if (vbmi_) {
      RowModes<true>(i, whole, costs, add, dst, stream, stride, packed);
    } else {
      RowModes<false>(i, whole, costs, add, dst, stream, stride, packed);
    }
  }

  // Sweep steps [j_begin, j_end) of a row (step j is pixel x = j, or width - 1 - j backward);
  // a row's parts must come in order and cover [0, width). Pixel x's sums go to
  // dst + (x - dst_x0) * stride, so that dst may hold only the part's pixels. Sums only: the
  // stored state added from `add` or `packed.add` (a second sweep's row), never stored.
  struct PixelSpan {
    int j_begin, j_end, dst_x0;
  };
  STEREO_TARGET_AVX512 void RowPart(int i, const PixelSpan& span, const uint8_t* costs, const uint16_t* add,
                                    uint16_t* dst, size_t stride, const PackedRow& packed = {}) {
    assert(dst != nullptr && packed.dst == nullptr);
    if (span.j_begin == 0) rings_.BeginRow(i);
    if (packed.add != nullptr) {
      if (vbmi_) {
        RowChunks<RowMode::kPackedIn, true, true>(i, span, costs, add, dst, false, stride, packed);
      } else {
        RowChunks<RowMode::kPackedIn, false, true>(i, span, costs, add, dst, false, stride, packed);
      }
    } else if (vbmi_) {
      RowChunks<RowMode::kRows, true, true>(i, span, costs, add, dst, false, stride, packed);
    } else {
      RowChunks<RowMode::kRows, false, true>(i, span, costs, add, dst, false, stride, packed);
    }
  }

  // Where a row's sums go: uint16 rows (dst, add), the packed state out or in, or nowhere.
  enum class RowMode { kRows, kPackedOut, kPackedIn, kPathsOnly };

  template <bool kVbmi>
  STEREO_TARGET_AVX512 void RowModes(int i, const PixelSpan& whole, const uint8_t* costs, const uint16_t* add,
                                     uint16_t* dst, bool stream, size_t stride, const PackedRow& packed) {
    if (dst == nullptr && packed.dst == nullptr) {
      RowChunks<RowMode::kPathsOnly, kVbmi, false>(i, whole, costs, add, dst, stream, stride, packed);
    } else if (packed.dst != nullptr) {
      RowChunks<RowMode::kPackedOut, kVbmi, false>(i, whole, costs, add, dst, stream, stride, packed);
    } else if (packed.add != nullptr) {
      RowChunks<RowMode::kPackedIn, kVbmi, false>(i, whole, costs, add, dst, stream, stride, packed);
    } else {
      RowChunks<RowMode::kRows, kVbmi, false>(i, whole, costs, add, dst, stream, stride, packed);
    }
  }

  // The common chunk counts with no partial chunk get a body with a constant trip count (fully
  // unrolled: no per-chunk branches, the delayed in-place stores resolved at compile time).
  // kPart: a part of the row (RowPart), else the whole row (the span unused).
  template <RowMode kMode, bool kVbmi, bool kPart>
  STEREO_TARGET_AVX512 void RowChunks(int i, const PixelSpan& span, const uint8_t* costs, const uint16_t* add,
                                      uint16_t* dst, bool stream, size_t stride, const PackedRow& packed) {
    if (p_.nd == 128) {
      RowImpl<kMode, 2, kVbmi, kPart>(i, span, costs, add, dst, stream, stride, packed);
    } else if (p_.nd == 256) {
      RowImpl<kMode, 4, kVbmi, kPart>(i, span, costs, add, dst, stream, stride, packed);
    } else if (p_.nd == 512) {
      RowImpl<kMode, 8, kVbmi, kPart>(i, span, costs, add, dst, stream, stride, packed);
    } else {
      RowImpl<kMode, 0, kVbmi, kPart>(i, span, costs, add, dst, stream, stride, packed);
    }
  }

  // Row with kChunks chunks of 64 lanes and no partial one (nd == 64 kChunks), or any nd (0);
  // kVbmi: the neighbours by byte permutes (one op each) instead of VALIGNQ + VPALIGNR pairs.
  template <RowMode kMode, int kChunks, bool kVbmi, bool kPart>
  STEREO_TARGET_AVX512 void RowImpl(int i, const PixelSpan& span, const uint8_t* costs, const uint16_t* add,
                                    uint16_t* dst, bool stream, size_t stride, const PackedRow& packed) {
    const Problem& p = p_;
    const int y = backward_ ? p.height - 1 - i : i;
    const __m512i vcmax = _mm512_set1_epi8(static_cast<char>(p.cmax));
    const __m512i vp1 = _mm512_set1_epi8(static_cast<char>(std::min<uint32_t>(p.p1, 255)));
    const __m512i vp2 = _mm512_set1_epi8(static_cast<char>(p.p2));
    const __m512i vzero = _mm512_setzero_si512();
    const __m512i vff = _mm512_set1_epi8(-1);
    // Sums leave unpacklo/unpackhi per 128-bit lane: these put them back in disparity order.
    const __m512i order0 = _mm512_setr_epi64(0, 1, 8, 9, 2, 3, 10, 11);
    const __m512i order1 = _mm512_setr_epi64(4, 5, 12, 13, 6, 7, 14, 15);
    const __m512i down_bytes = _mm512_load_si512(kNeighbourBytes.down);
    const __m512i up_bytes = _mm512_load_si512(kNeighbourBytes.up);
    const int nd = p.nd, full = kChunks > 0 ? 64 * kChunks : full_, ndp = kChunks > 0 ? 64 * kChunks : ndp_;
    const int rest = nd - full;  // lanes of the partial last chunk (0: none)
    const __mmask64 tail_mask = rest == 0 ? 0 : (~0ull >> (64 - rest));
    const __mmask32 tail_lo = static_cast<__mmask32>(tail_mask), tail_hi = static_cast<__mmask32>(tail_mask >> 32);
    const size_t low_stride = packed_.low_stride, groups = packed_.groups;
    const bool stream_packed = low_stride % 64 == 0;  // every pixel's low bytes 64-byte aligned
    uint64_t* packed_high =
        kMode == RowMode::kPackedOut ? reinterpret_cast<uint64_t*>(packed.dst + packed_.HighOffset()) : nullptr;
    const uint64_t* add_high =
        kMode == RowMode::kPackedIn ? reinterpret_cast<const uint64_t*>(packed.add + packed_.HighOffset()) : nullptr;
    // Locals (the ring stores, uint8_t, may alias the span); constants for a whole row, whose body
    // is then the one the row-at-once sweep always had (KITTI, 1 thread: +1.4 % with the span read
    // at run time).
    const int j_begin = kPart ? span.j_begin : 0, j_end = kPart ? span.j_end : p.width;
    const int dst_x0 = kPart ? span.dst_x0 : 0;
    for (int j = j_begin; j < j_end; ++j) {
      const int x = backward_ ? p.width - 1 - j : j;
      const uint8_t* c8 = costs + x * stride;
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
      typename PathRings<uint8_t, kDirs, true>::PixelSteps steps;
      if (j >= rings_.InteriorBegin() && j < rings_.InteriorEnd()) {
        rings_.template GatherInterior<kAdaptive>(p, backward_, y, x, j, &steps);
      } else {
        rings_.template Gather<kAdaptive>(p, backward_, y, x, j, &steps);
      }
      const uint8_t* const* lp = steps.prev;
      uint8_t* const* l = steps.cur;
      __m512i vminp[kDirs], vmin[kDirs], vp2_dir[kAdaptive ? kDirs : 1];
      // Each direction's previous costs: chunk k - 1 (0xFF before the first: the lower guard)
      // and chunk k, as loaded before this pixel's stores (in place they share the slot).
      __m512i prev_chunk[kDirs], cur_chunk[kDirs];
#pragma GCC unroll 8
      for (int t = 0; t < kDirs; ++t) {
        if constexpr (kAdaptive) vp2_dir[t] = _mm512_set1_epi8(static_cast<char>(steps.p2[t]));
        vminp[t] = _mm512_set1_epi8(static_cast<char>(steps.prev_min[t]));
        vmin[t] = vff;
        prev_chunk[t] = vff;
        cur_chunk[t] = _mm512_load_si512(lp[t]);
      }
      __m512i high_line = vzero;  // kPackedOut, kChunks >= 2: the last chunks' bit 8 / 9 masks
      uint16_t* dst16 = kPart ? dst + (x - dst_x0) * static_cast<ptrdiff_t>(stride) : dst + x * stride;
      const uint16_t* add16 = add == nullptr ? nullptr : add + x * stride;
      // Every direction's d - 1 and d + 1 neighbours come from aligned chunks in registers: no
      // split loads (the horizontal direction reads what the previous pixel has just stored, and a
      // split load overlapping recent stores cannot take their data from the store queue), and no
      // guard bytes between the pixels' costs (the rings a third smaller at D = 128).
#pragma GCC unroll 8
      for (int k = 0; k < ndp; k += 64) {
        const bool tail = kChunks == 0 && k == full;
        // Tail: lanes past nd cost 0xFF, so L keeps 0xFF there (the upper guard, as in Sweep8).
        const __m512i cv =
            tail ? _mm512_mask_min_epu8(vff, tail_mask, _mm512_maskz_loadu_epi8(tail_mask, c8 + k), vcmax)
                 : _mm512_min_epu8(_mm512_loadu_si512(c8 + k), vcmax);
        __m512i sum_lo = vzero, sum_hi = vzero;
        // Packed state out: the sum's low bytes added in 8 bits, its bits 8 and 9 counted from the
        // carries (the sum of <= 4 path costs is < 1024: at most 3 carries), in mask registers.
        __m512i sum8 = vzero;
        __mmask64 bit8 = 0, bit9 = 0;
#pragma GCC unroll 8
        for (int t = 0; t < kDirs; ++t) {
          // Chunk k + 1 (0xFF past the last: the upper guard) is loaded before chunk k is stored.
          const __m512i next = k + 64 < ndp ? _mm512_load_si512(lp[t] + k + 64) : vff;
          const __m512i a = cur_chunk[t];
          __m512i b, e;  // bytes k - 1 .., k + 1 ..
          if constexpr (kVbmi) {
            b = PermuteBytePairVbmi(prev_chunk[t], down_bytes, a);
            e = PermuteBytePairVbmi(a, up_bytes, next);
          } else {
            b = _mm512_alignr_epi8(a, _mm512_alignr_epi64(a, prev_chunk[t], 6), 15);
            e = _mm512_alignr_epi8(_mm512_alignr_epi64(next, a, 2), a, 1);
          }
          prev_chunk[t] = a;
          cur_chunk[t] = next;
          __m512i m = _mm512_min_epu8(_mm512_adds_epu8(_mm512_min_epu8(b, e), vp1), a);
          m = _mm512_min_epu8(_mm512_sub_epi8(m, vminp[t]), kAdaptive ? vp2_dir[t] : vp2);
          const __m512i v = _mm512_adds_epu8(cv, m);
          _mm512_store_si512(l[t] + k, v);
          vmin[t] = _mm512_min_epu8(vmin[t], v);
          if constexpr (kMode == RowMode::kPackedOut) {
            if (t == 0) {
              sum8 = v;
            } else {
              sum8 = _mm512_add_epi8(sum8, v);
              const __mmask64 carry = _mm512_cmplt_epu8_mask(sum8, v);
              bit9 |= bit8 & carry;
              bit8 ^= carry;
            }
          } else if constexpr (kMode != RowMode::kPathsOnly) {
            sum_lo = _mm512_add_epi16(sum_lo, _mm512_unpacklo_epi8(v, vzero));
            sum_hi = _mm512_add_epi16(sum_hi, _mm512_unpackhi_epi8(v, vzero));
          }
        }
        if constexpr (kMode == RowMode::kPathsOnly) continue;
        const __m512i s0 = _mm512_permutex2var_epi64(sum_lo, order0, sum_hi);  // disparities k .. k+31
        const __m512i s1 = _mm512_permutex2var_epi64(sum_lo, order1, sum_hi);  // k+32 .. k+63
        // Packed state: this chunk's low bytes and first high word, and the pixel's low bytes from k
        // on in its last chunk (whole chunks pass 64 as a constant: their inlined helpers keep no
        // tail branch).
        const size_t low_at = static_cast<size_t>(x) * low_stride + k, high_at = static_cast<size_t>(x) * groups + k / 32;
        const int tail_bytes = static_cast<int>(low_stride) - full;
        if constexpr (kMode == RowMode::kPackedOut && kChunks >= 2) {
          // Whole chunks: plain aligned stores, the high words gathered in a register and stored
          // as a whole 64-byte line every four chunks (D = 128: a pixel's 32 bytes). Measured at
          // 1500x1000, D = 256, 1 thread: the first sweep ~25 % cheaper (KITTI ~17 %) than with
          // streamed stores (64-byte low bytes, 8-byte high words, or whole high-word lines),
          // whose throughput (~9 GB/s, far below DRAM's) held the sweep up.
          _mm512_store_si512(reinterpret_cast<__m512i*>(packed.dst + low_at), sum8);
          high_line = ShiftInHighMasks(high_line, bit8, bit9);
          if (k % 256 == 192) {
            _mm512_store_si512(reinterpret_cast<__m512i*>(packed_high + high_at - 6), HighWordsLine(high_line));
          } else if (kChunks == 2 && k == 64) {
            _mm256_store_si256(reinterpret_cast<__m256i*>(packed_high + high_at - 2),
                               _mm512_extracti64x4_epi64(HighWordsLine(high_line), 1));
          }
          continue;
        }
        if constexpr (kMode == RowMode::kPackedOut) {  // packed state out: the chunk's values
          if (tail) {
            StoreChunk64Bytes(sum8, bit8, bit9, packed.dst + low_at, tail_bytes, stream_packed, packed_high + high_at);
          } else {
            StoreChunk64Bytes(sum8, bit8, bit9, packed.dst + low_at, 64, stream_packed, packed_high + high_at);
          }
          continue;
        }
        uint16_t* o = dst16 + k;
        if constexpr (kMode == RowMode::kPackedIn) {  // packed state in: the chunk's values unpacked in registers
          __m512i a0, a1;
          if (tail) {
            LoadChunk64(packed.add + low_at, tail_bytes, add_high + high_at, &a0, &a1);
          } else {
            LoadChunk64(packed.add + low_at, 64, add_high + high_at, &a0, &a1);
          }
          if (tail) {
            _mm512_mask_storeu_epi16(o, tail_lo, _mm512_add_epi16(a0, s0));
            if (tail_hi) _mm512_mask_storeu_epi16(o + 32, tail_hi, _mm512_add_epi16(a1, s1));
          } else {
            _mm512_storeu_si512(o, _mm512_add_epi16(a0, s0));
            _mm512_storeu_si512(o + 32, _mm512_add_epi16(a1, s1));
          }
          continue;
        }
        if (tail) {
          const __m512i a0 = add16 ? _mm512_maskz_loadu_epi16(tail_lo, add16 + k) : vzero;
          const __m512i a1 = add16 && tail_hi ? _mm512_maskz_loadu_epi16(tail_hi, add16 + k + 32) : vzero;
          _mm512_mask_storeu_epi16(o, tail_lo, _mm512_add_epi16(a0, s0));
          if (tail_hi) _mm512_mask_storeu_epi16(o + 32, tail_hi, _mm512_add_epi16(a1, s1));
          continue;
        }
        if (add16 != nullptr) {
          _mm512_storeu_si512(o, _mm512_add_epi16(_mm512_loadu_si512(add16 + k), s0));
          _mm512_storeu_si512(o + 32, _mm512_add_epi16(_mm512_loadu_si512(add16 + k + 32), s1));
        } else if (stream) {
          _mm512_stream_si512(reinterpret_cast<__m512i*>(o), s0);
          _mm512_stream_si512(reinterpret_cast<__m512i*>(o + 32), s1);
        } else {
          _mm512_storeu_si512(o, s0);
          _mm512_storeu_si512(o + 32, s1);
        }
      }
#pragma GCC unroll 8
      for (int t = 0; t < kDirs; ++t) {
        const __m512i folded = _mm512_min_epu8(vmin[t], _mm512_shuffle_i64x2(vmin[t], vmin[t], 0xEE));
        *steps.cur_min[t] = MinEpu8(_mm512_castsi512_si256(folded));
      }
    }
  }

  // The state carried between rows (PathRings::SaveState / RestoreState), for checkpoints; a
  // sweep may change direction between them (the rings have the same shape both ways).
  PathRings<uint8_t, kDirs, true>& rings() { return rings_; }
  void set_backward(bool backward) { backward_ = backward; }
  bool backward() const { return backward_; }

 private:
  static constexpr int kPrefetchPixels = 12;
  const Problem& p_;
  bool backward_;
  bool prefetch_costs_;  // CostRows::kFromVolume (sgm_sweep8.h)
  int ndp_, full_;
  PathRings<uint8_t, kDirs, true> rings_;
  PackedStateLayout packed_;  // of a packed state row
  // The d ± 1 neighbours by VBMI byte permutes: UseAvx512Vbmi() (stereo/base/simd.h;
  // STEREO_NO_VBMI=1 runs the AVX-512BW body on a VBMI machine). Both bodies give the same bytes.
  // Measured (Zen 5, fused chain, CPU ms, alternated rounds): KITTI 1 thread 31.7 -> 30.6,
  // 2 threads 32.4 -> 30.7; 1500x1000 D = 256 187 -> 178; 2964x2000 D = 512 1544 -> 1493.
  bool vbmi_;
};

}  // namespace stereo::aggregation::sgm_internal

STEREO_IGNORE_GCC105593_END
#endif
