// AVX2 SGM sweeps for 8-bit path costs: used when Cmax + P2 <= 255 (sgm.h), e.g. census with any
// P2 up to 193. 32 disparities per instruction instead of 16, and half the path-cost memory of
// the 16-bit sweeps (sgm_avx2.cc), which this file otherwise mirrors: all directions of a pixel
// per chunk, the direction sums widened to uint16 in registers and added straight into the
// output row.
#include <algorithm>
#include <cstdlib>
#include <cstring>
#include <memory>
#include <mutex>

#ifdef __AVX2__
#include <immintrin.h>
#endif

#include "sgm_internal.h"
#include "sgm_rings.h"
#include "stereo/core/parallel.h"

namespace stereo::aggregation::sgm_internal {

#ifdef __AVX2__
namespace {

constexpr int kPrefetchPixels = 12;
constexpr int kPad8 = 32;  // guard bytes before and after each pixel's path costs (0xFF)

// Horizontal minimum of 32 unsigned bytes.
inline uint8_t MinEpu8(__m256i v) {
  const __m128i m16 = _mm_min_epu8(_mm256_castsi256_si128(v), _mm256_extracti128_si256(v, 1));
  // Each 16-bit lane's low byte becomes the minimum of its two bytes, its high byte 0.
  const __m128i m8 = _mm_min_epu8(m16, _mm_srli_epi16(m16, 8));
  return static_cast<uint8_t>(_mm_extract_epi16(_mm_minpos_epu16(m8), 0));
}

template <int kDirs, bool kAdaptive>
void FusedSweep8(const Problem& p, bool backward, CostVolume* out, std::vector<std::mutex>* locks,
                 std::vector<uint8_t>* done) {
  const int ndp = (p.nd + 31) / 32 * 32;
  PathRings<uint8_t, kDirs> rings(p, ndp, kPad8);
  // Whole chunks are read from and written to the volume directly (aligned, and streamed on the
  // first visit of a row, when D % 32 == 0). A last partial chunk goes through `tail_costs`:
  // min(c, Cmax) and pad lanes 0xFF, which then stay 0xFF in L as the upper guard of the last
  // disparity; its sums through `tail_sums`.
  const int full = p.nd / 32 * 32;
  const bool aligned = full == p.nd;
  AlignedArray<uint8_t> tail_costs(32, 0xFF);
  alignas(32) uint16_t tail_sums[32];
  const __m256i vcmax = _mm256_set1_epi8(static_cast<char>(p.cmax));
  const __m256i vp1 = _mm256_set1_epi8(static_cast<char>(std::min<uint32_t>(p.p1, 255)));
  const __m256i vp2 = _mm256_set1_epi8(static_cast<char>(p.p2));
  const __m256i vzero = _mm256_setzero_si256();
  const int in_bytes = p.nd;
  const int out_bytes = p.nd * 2;

  for (int i = 0; i < p.height; ++i) {
    const int y = backward ? p.height - 1 - i : i;
    std::lock_guard<std::mutex> lock((*locks)[y]);
    const bool add = (*done)[y] != 0;
    (*done)[y] = 1;
    struct Fence { ~Fence() { _mm_sfence(); } } fence;  // streamed stores before the unlock
    rings.BeginRow(i);
    const uint8_t* in_row = static_cast<const uint8_t*>(p.in->raw()) + static_cast<size_t>(y) * p.width * in_bytes;
    char* out_row = static_cast<char*>(out->raw()) + static_cast<size_t>(y) * p.width * out_bytes;
    for (int j = 0; j < p.width; ++j) {
      const int x = backward ? p.width - 1 - j : j;
      const uint8_t* c8 = in_row + static_cast<size_t>(x) * p.nd;
      for (int k = full; k < p.nd; ++k) {
        tail_costs.get()[k - full] = static_cast<uint8_t>(std::min<uint32_t>(c8[k], p.cmax));
      }
      if (j + kPrefetchPixels < p.width) {
        const int xa = backward ? x - kPrefetchPixels : x + kPrefetchPixels;
        const char* in_ahead = reinterpret_cast<const char*>(in_row) + static_cast<size_t>(xa) * in_bytes;
        for (int b = 0; b < in_bytes; b += 64) _mm_prefetch(in_ahead + b, _MM_HINT_T0);
        if (add) {
          const char* out_ahead = out_row + static_cast<size_t>(xa) * out_bytes;
          for (int b = 0; b < out_bytes; b += 64) _mm_prefetch(out_ahead + b, _MM_HINT_T0);
        }
      }
      typename PathRings<uint8_t, kDirs>::PixelSteps steps;
      rings.template Gather<kAdaptive>(p, backward, y, x, j, &steps);
      const uint8_t* const* lp = steps.prev;
      uint8_t* const* l = steps.cur;
      __m256i vminp[kDirs], vmin[kDirs], vp2_dir[kAdaptive ? kDirs : 1];
#pragma GCC unroll 8
      for (int t = 0; t < kDirs; ++t) {
        if constexpr (kAdaptive) vp2_dir[t] = _mm256_set1_epi8(static_cast<char>(steps.p2[t]));
        vminp[t] = _mm256_set1_epi8(static_cast<char>(steps.prev_min[t]));
        vmin[t] = _mm256_set1_epi8(-1);
      }
      uint16_t* dst16 = reinterpret_cast<uint16_t*>(out_row) + static_cast<size_t>(x) * p.nd;
      for (int k = 0; k < ndp; k += 32) {
        const bool tail = k == full;  // the partial last chunk, if any
        const __m256i cv =
            tail ? _mm256_load_si256(reinterpret_cast<const __m256i*>(tail_costs.get()))
                 : _mm256_min_epu8(_mm256_loadu_si256(reinterpret_cast<const __m256i*>(c8 + k)), vcmax);
        // Direction sums in uint16, lanes interleaved as unpacklo/unpackhi leave them.
        __m256i sum_lo = vzero, sum_hi = vzero;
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
          sum_lo = _mm256_add_epi16(sum_lo, _mm256_unpacklo_epi8(v, vzero));
          sum_hi = _mm256_add_epi16(sum_hi, _mm256_unpackhi_epi8(v, vzero));
        }
        // Back to disparity order: unpacklo holds chunk lanes 0-7 and 16-23, unpackhi 8-15, 24-31.
        const __m256i s0 = _mm256_permute2x128_si256(sum_lo, sum_hi, 0x20);
        const __m256i s1 = _mm256_permute2x128_si256(sum_lo, sum_hi, 0x31);
        if (tail) {
          _mm256_store_si256(reinterpret_cast<__m256i*>(tail_sums), s0);
          _mm256_store_si256(reinterpret_cast<__m256i*>(tail_sums + 16), s1);
          for (int d = 0; d < p.nd - full; ++d) {
            dst16[k + d] = static_cast<uint16_t>((add ? dst16[k + d] : 0) + tail_sums[d]);
          }
          continue;
        }
        __m256i* o = reinterpret_cast<__m256i*>(dst16 + k);
        if (add) {
          _mm256_storeu_si256(o, _mm256_add_epi16(_mm256_loadu_si256(o), s0));
          _mm256_storeu_si256(o + 1, _mm256_add_epi16(_mm256_loadu_si256(o + 1), s1));
        } else if (aligned) {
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
}

template <bool kAdaptive>
void RunSweep8(const Problem& p, bool backward, CostVolume* out, std::vector<std::mutex>* locks,
               std::vector<uint8_t>* done) {
  switch (p.dirs.size()) {
    case 2: FusedSweep8<2, kAdaptive>(p, backward, out, locks, done); break;
    case 4: FusedSweep8<4, kAdaptive>(p, backward, out, locks, done); break;
    default: FusedSweep8<8, kAdaptive>(p, backward, out, locks, done); break;
  }
}

}  // namespace

bool RunFusedSweeps8(const Problem& p, CostVolume* out) {
  if (p.in->type() != CostType::kU8 || out->type() != CostType::kU16 || p.cmax + p.p2 > 255 ||
      p.nd > 1024) {
    return false;
  }
  std::vector<std::mutex> locks(p.height);
  std::vector<uint8_t> done(p.height, 0);
  ParallelFor(0, 2, 1, [&](int b, int e) {
    for (int s = b; s < e; ++s) {
      if (p.adaptive) {
        RunSweep8<true>(p, s == 1, out, &locks, &done);
      } else {
        RunSweep8<false>(p, s == 1, out, &locks, &done);
      }
    }
  });
  return true;
}
#else
bool RunFusedSweeps8(const Problem&, CostVolume*) { return false; }
#endif

}  // namespace stereo::aggregation::sgm_internal
