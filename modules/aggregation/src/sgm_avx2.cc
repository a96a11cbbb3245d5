// AVX2 SGM sweeps for 16-bit path costs (the fast path of sgm.h): 16 disparities per
// instruction, all directions of a pixel per chunk, each row's sums written straight into the
// output. The recursion and the bounds that make uint16 exact are in sgm.h.
#include <algorithm>
#include <cstdlib>
#include <mutex>
#include <type_traits>

#include "stereo/core/simd.h"
#ifdef STEREO_SIMD_X86
#include <immintrin.h>
#endif

#include "sgm_internal.h"
#include "sgm_rings.h"
#include "stereo/base/parallel.h"

namespace stereo::aggregation::sgm_internal {

#ifdef STEREO_SIMD_X86
namespace {

constexpr int kPrefetchPixels = 12;  // prefetch distance along the row (6 and 12 measured equal)

// Costs of pixel (y, x) as uint16 with padded lanes = max, for the fused sweep.
STEREO_TARGET_AVX2 inline void LoadPixelCosts16(const Problem& p, int y, int x, uint16_t* c) {
  int k = 0;
  switch (p.in->type()) {
    case CostType::kU8: {
      const uint8_t* src = p.in->pixel<uint8_t>(y, x);
      const __m128i cmax = _mm_set1_epi8(static_cast<char>(p.cmax));
      for (; k + 16 <= p.nd; k += 16) {
        const __m128i b = _mm_min_epu8(_mm_loadu_si128(reinterpret_cast<const __m128i*>(src + k)), cmax);
        _mm256_store_si256(reinterpret_cast<__m256i*>(c + k), _mm256_cvtepu8_epi16(b));
      }
      for (; k < p.nd; ++k) c[k] = ConvertCost<uint16_t>(src[k], p);
      break;
    }
    case CostType::kU16: {
      const uint16_t* src = p.in->pixel<uint16_t>(y, x);
      for (; k < p.nd; ++k) c[k] = ConvertCost<uint16_t>(src[k], p);
      break;
    }
    case CostType::kF32: {
      const float* src = p.in->pixel<float>(y, x);
      for (; k < p.nd; ++k) c[k] = ConvertCost<uint16_t>(src[k], p);
      break;
    }
  }
  for (; k < p.ndp; ++k) c[k] = 0xFFFF;
}

// The same recursion as Sweep(), for uint16 path costs, with all directions of one pixel done
// together per 16-disparity chunk: the cost chunk is loaded once, the direction sum stays in a
// register and goes straight to the output row, which the sweep holds locked while it works on
// it (the other sweep, arriving second, adds to it).
template <int kDirs, typename SumT, bool kAdaptive>
STEREO_TARGET_AVX2 void FusedSweep16(const Problem& p, bool backward, CostVolume* out, std::vector<std::mutex>* locks,
                  std::vector<uint8_t>* done) {
  PathRings<uint16_t, kDirs> rings(p, p.ndp, kPad);
  alignas(32) uint16_t c[1024 + 16];
  alignas(32) SumT sums[1024 + 16];
  const bool direct = std::is_same_v<SumT, uint16_t> && p.nd % 16 == 0;
  const bool direct_u8 = p.in->type() == CostType::kU8 && p.nd % 16 == 0;
  const __m128i vcmax8 = _mm_set1_epi8(static_cast<char>(std::min<uint32_t>(p.cmax, 255)));
  const int in_bytes = p.nd * static_cast<int>(CostTypeSize(p.in->type()));
  const int out_bytes = p.nd * static_cast<int>(CostTypeSize(out->type()));

  for (int i = 0; i < p.height; ++i) {
    if (i > 0) RowSwept(p);
    const int y = backward ? p.height - 1 - i : i;
    std::lock_guard<std::mutex> lock((*locks)[y]);
    const bool add = (*done)[y] != 0;
    (*done)[y] = 1;
    // Streamed stores are weakly ordered: fence them before the row lock is released.
    struct Fence { ~Fence() { _mm_sfence(); } } fence;
    rings.BeginRow(i);
    // Raw row pointers: the typed accessors check the type on every call (not inlined).
    const char* in_row = static_cast<const char*>(p.in->raw()) + static_cast<size_t>(y) * p.width * in_bytes;
    char* out_row = static_cast<char*>(out->raw()) + static_cast<size_t>(y) * p.width * out_bytes;
    for (int j = 0; j < p.width; ++j) {
      const int x = backward ? p.width - 1 - j : j;
      // uint8 volumes with whole chunks are widened in the chunk loop, others staged in c.
      const uint8_t* c8 = direct_u8 ? reinterpret_cast<const uint8_t*>(in_row) + static_cast<size_t>(x) * p.nd : nullptr;
      if (!direct_u8) LoadPixelCosts16(p, y, x, c);
      // The input and (for the sweep that arrives second) the output row come from DRAM, far
      // from where the hardware prefetcher expects them at a row start: fetch a few pixels ahead.
      if (j + kPrefetchPixels < p.width) {
        const int xa = backward ? x - kPrefetchPixels : x + kPrefetchPixels;
        const char* in_ahead = in_row + static_cast<size_t>(xa) * in_bytes;
        for (int b = 0; b < in_bytes; b += 64) _mm_prefetch(in_ahead + b, _MM_HINT_T0);
        if (add && direct) {
          const char* out_ahead = out_row + static_cast<size_t>(xa) * out_bytes;
          for (int b = 0; b < out_bytes; b += 64) _mm_prefetch(out_ahead + b, _MM_HINT_T0);
        }
      }
      typename PathRings<uint16_t, kDirs>::PixelSteps steps;
      rings.template Gather<kAdaptive>(p, backward, y, x, j, &steps);
      const uint16_t* const* lp = steps.prev;
      uint16_t* const* l = steps.cur;
      // The penalty term min(m, minp + P2) - minp is computed as min(m - minp, P2): equal because
      // every path cost is >= minp, and it cannot wrap. Without adaptive P2 one register holds P2
      // for all directions (fewer spills in the chunk loop: sgm 105 -> 100 ms measured).
      const __m256i vp1 = _mm256_set1_epi16(static_cast<short>(p.p1));
      const __m256i vp2 = _mm256_set1_epi16(static_cast<short>(p.p2));
      __m256i vminp[kDirs], vmin[kDirs], vp2_dir[kAdaptive ? kDirs : 1];
#pragma GCC unroll 8
      for (int t = 0; t < kDirs; ++t) {
        if constexpr (kAdaptive) vp2_dir[t] = _mm256_set1_epi16(static_cast<short>(steps.p2[t]));
        vminp[t] = _mm256_set1_epi16(static_cast<short>(steps.prev_min[t]));
        vmin[t] = _mm256_set1_epi16(-1);
      }
      uint16_t* dst16 = direct ? reinterpret_cast<uint16_t*>(out_row) + static_cast<size_t>(x) * p.nd : nullptr;
      for (int k = 0; k < p.ndp; k += 16) {
        const __m256i cv =
            direct_u8 ? _mm256_cvtepu8_epi16(_mm_min_epu8(
                            _mm_loadu_si128(reinterpret_cast<const __m128i*>(c8 + k)), vcmax8))
                      : _mm256_load_si256(reinterpret_cast<const __m256i*>(c + k));
        __m256i sum = _mm256_setzero_si256();
        __m256i sum_lo = _mm256_setzero_si256(), sum_hi = _mm256_setzero_si256();
#pragma GCC unroll 8
        for (int t = 0; t < kDirs; ++t) {
          const __m256i a = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(lp[t] + k));
          const __m256i b = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(lp[t] + k - 1));
          const __m256i e = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(lp[t] + k + 1));
          __m256i m = _mm256_min_epu16(_mm256_adds_epu16(_mm256_min_epu16(b, e), vp1), a);
          m = _mm256_min_epu16(_mm256_sub_epi16(m, vminp[t]), kAdaptive ? vp2_dir[t] : vp2);
          const __m256i v = _mm256_adds_epu16(cv, m);
          _mm256_storeu_si256(reinterpret_cast<__m256i*>(l[t] + k), v);
          vmin[t] = _mm256_min_epu16(vmin[t], v);
          if constexpr (std::is_same_v<SumT, uint16_t>) {
            sum = _mm256_add_epi16(sum, v);
          } else {
            sum_lo = _mm256_add_epi32(sum_lo, _mm256_cvtepu16_epi32(_mm256_castsi256_si128(v)));
            sum_hi = _mm256_add_epi32(sum_hi, _mm256_cvtepu16_epi32(_mm256_extracti128_si256(v, 1)));
          }
        }
        if constexpr (std::is_same_v<SumT, uint16_t>) {
          if (direct) {
            // dst16 + k is 32-byte aligned (64-byte aligned volume, nd % 16 == 0). The first
            // sweep's row is not read again soon: stream it past the cache (no read-for-ownership).
            __m256i* o = reinterpret_cast<__m256i*>(dst16 + k);
            if (add) {
              _mm256_store_si256(o, _mm256_add_epi16(_mm256_load_si256(o), sum));
            } else {
              _mm256_stream_si256(o, sum);
            }
          } else {
            _mm256_store_si256(reinterpret_cast<__m256i*>(sums + k), sum);
          }
        } else {
          _mm256_store_si256(reinterpret_cast<__m256i*>(sums + k), sum_lo);
          _mm256_store_si256(reinterpret_cast<__m256i*>(sums + k + 8), sum_hi);
        }
      }
#pragma GCC unroll 8
      for (int t = 0; t < kDirs; ++t) {
        const __m128i m8 = _mm_min_epu16(_mm256_castsi256_si128(vmin[t]), _mm256_extracti128_si256(vmin[t], 1));
        *steps.cur_min[t] = static_cast<uint16_t>(_mm_extract_epi16(_mm_minpos_epu16(m8), 0));
      }
      if (direct) continue;
      if (out->type() == CostType::kU16) {
        uint16_t* dst = out->pixel<uint16_t>(y, x);
        for (int k = 0; k < p.nd; ++k) dst[k] = static_cast<uint16_t>((add ? dst[k] : 0) + sums[k]);
      } else {
        float* dst = out->pixel<float>(y, x);
        for (int k = 0; k < p.nd; ++k) {
          dst[k] = add ? dst[k] + static_cast<float>(sums[k]) : static_cast<float>(sums[k]);
        }
      }
    }
  }
  RowSwept(p);
}

template <typename SumT, bool kAdaptive>
void RunSweep(const Problem& p, bool backward, CostVolume* out, std::vector<std::mutex>* locks,
              std::vector<uint8_t>* done) {
  switch (p.dirs.size()) {
    case 2: FusedSweep16<2, SumT, kAdaptive>(p, backward, out, locks, done); break;
    case 4: FusedSweep16<4, SumT, kAdaptive>(p, backward, out, locks, done); break;
    default: FusedSweep16<8, SumT, kAdaptive>(p, backward, out, locks, done); break;
  }
}

template <typename SumT>
void RunFusedSweeps(const Problem& p, CostVolume* out) {
  std::vector<std::mutex> locks(p.height);
  std::vector<uint8_t> done(p.height, 0);
  ParallelFor(0, 2, 1, [&](int b, int e) {
    for (int s = b; s < e; ++s) {
      const bool backward = s == 1;
      if (p.adaptive) {
        RunSweep<SumT, true>(p, backward, out, &locks, &done);
      } else {
        RunSweep<SumT, false>(p, backward, out, &locks, &done);
      }
    }
  });
}
}  // namespace

bool RunFusedSweeps16(const Problem& p, CostVolume* out) {
  if (p.ndp > 1024) return false;
  if (out->type() == CostType::kU16) {
    RunFusedSweeps<uint16_t>(p, out);
  } else {
    RunFusedSweeps<uint32_t>(p, out);
  }
  return true;
}
#else
bool RunFusedSweeps16(const Problem&, CostVolume*) { return false; }
#endif

}  // namespace stereo::aggregation::sgm_internal
