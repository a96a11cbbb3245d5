// Hamming-distance cost volume from bit-packed Census descriptors.
//
// For a fixed left pixel x, the right descriptors of consecutive disparities are consecutive in
// a reversed copy of the right row (rrev[W-1-xr] = R[xr]), so each pixel's D costs are computed
// from contiguous loads and written contiguously along D.
#include <algorithm>
#include <cstdint>
#include <cstdlib>
#include <string>
#include <vector>

#include "stereo/base/simd_kernel.h"
#include "stereo/core/simd.h"
#ifdef STEREO_SIMD_X86
#include <immintrin.h>
#endif

#include "stereo/support/cost_common.h"
#include "stereo/census/census_costs.h"
#include "stereo/base/error.h"
#include "stereo/base/parallel.h"
#include "stereo/core/simd.h"

STEREO_IGNORE_GCC105593_BEGIN

namespace stereo::census {
namespace {

constexpr uint64_t kLowNibbles = 0x0f0f0f0f0f0f0f0full;

inline uint8_t Popcount(uint64_t v) { return static_cast<uint8_t>(__builtin_popcountll(v)); }

#ifdef STEREO_SIMD_X86
// dst[j] = src[width - 1 - j] for j in [0, width), 8 words per permute (the scalar loop was ~1 %
// of the fused kernel's time: both sweeps reverse every row).
STEREO_TARGET_AVX512 void ReverseWordsAvx512(const uint64_t* src, int width, uint64_t* dst) {
  const __m512i reverse = _mm512_setr_epi64(7, 6, 5, 4, 3, 2, 1, 0);
  int j = 0;
  for (; j + 8 <= width; j += 8) {
    _mm512_storeu_si512(dst + j, _mm512_permutexvar_epi64(reverse, _mm512_loadu_si512(src + width - 8 - j)));
  }
  for (; j < width; ++j) dst[j] = src[width - 1 - j];
}
#endif

// Reversed right row of every word, with `pad` zero words on each side so that a vector kernel
// may read whole blocks past the valid disparity range (those results are overwritten).
// Plane p (p = word, or 2 * word + nibble half when split) starts at out[p * (width + 2 * pad) + pad].
// `avx512`: the AVX-512 form may run (same words).
void ReversedDescriptorRow(const CensusDescriptors& d, int y, int pad, bool split_nibbles, bool avx512,
                           std::vector<uint64_t>* out) {
  const int width = d.width;
  const size_t plane = static_cast<size_t>(width) + 2 * pad;
  const int planes = d.num_words * (split_nibbles ? 2 : 1);
  // Only grown, never shrunk, and only the pads zeroed: the caller may keep more after the planes
  // (Avx512Row's combs), which a shrink and regrow would zero-fill on every row.
  if (out->size() < plane * planes) out->resize(plane * planes);
  for (int p = 0; p < planes; ++p) {
    uint64_t* at = out->data() + p * plane;
    std::fill(at, at + pad, uint64_t{0});
    std::fill(at + pad + width, at + plane, uint64_t{0});
  }
  for (int w = 0; w < d.num_words; ++w) {
    const uint64_t* src = d.row(w, y);
    if (split_nibbles) {
      uint64_t* lo = out->data() + (2 * w) * plane + pad;
      uint64_t* hi = out->data() + (2 * w + 1) * plane + pad;
      for (int j = 0; j < width; ++j) {
        const uint64_t v = src[width - 1 - j];
        lo[j] = v & kLowNibbles;
        hi[j] = (v >> 4) & kLowNibbles;
      }
    } else {
      uint64_t* dst = out->data() + w * plane + pad;
#ifdef STEREO_SIMD_X86
      if (avx512) {
        ReverseWordsAvx512(src, width, dst);
        continue;
      }
#else
      (void)avx512;
#endif
      for (int j = 0; j < width; ++j) dst[j] = src[width - 1 - j];
    }
  }
}

template <int kWords>
void ScalarPixel(const uint64_t* a, const uint64_t* r, size_t plane, int k_begin, int k_end,
                 uint8_t* out) {
  for (int k = k_begin; k < k_end; ++k) {
    int count = Popcount(a[0] ^ r[k]);
    if (kWords == 2) count += Popcount(a[1] ^ r[plane + k]);
    out[k] = static_cast<uint8_t>(count);
  }
}

#ifdef STEREO_SIMD_X86
// 32 disparities at a time with the nibble-LUT popcount. The right row is stored nibble-split
// (low and high nibbles of every byte in separate planes) so that XOR with the equally split
// left descriptor directly yields pshufb indices. vpsadbw sums the 8 byte counts of each 64-bit
// lane; seven packs and one permute + shuffle put the 32 counts in disparity order.
// Measured on the 2-core Zen 1 build machine: ~1.45x faster than a scalar POPCNT loop.
template <int kWords>
STEREO_TARGET_AVX2 void Avx2Pixel(const uint64_t* a, const uint64_t* r, size_t plane, int num_blocks, uint8_t* out) {
  const __m256i lut = _mm256_setr_epi8(0, 1, 1, 2, 1, 2, 2, 3, 1, 2, 2, 3, 2, 3, 3, 4,
                                       0, 1, 1, 2, 1, 2, 2, 3, 1, 2, 2, 3, 2, 3, 3, 4);
  const __m256i zero = _mm256_setzero_si256();
  const __m256i order = _mm256_setr_epi8(0, 1, 8, 9, 2, 3, 10, 11, 4, 5, 12, 13, 6, 7, 14, 15,
                                         0, 1, 8, 9, 2, 3, 10, 11, 4, 5, 12, 13, 6, 7, 14, 15);
  __m256i al[kWords], ah[kWords];
  for (int w = 0; w < kWords; ++w) {
    al[w] = _mm256_set1_epi64x(static_cast<long long>(a[w] & kLowNibbles));
    ah[w] = _mm256_set1_epi64x(static_cast<long long>((a[w] >> 4) & kLowNibbles));
  }
  for (int block = 0; block < num_blocks; ++block) {
    const int k = 32 * block;
    __m256i s[8];
    // Fully unrolled, so that s[] lives in registers (-O2 does not unroll this on its own).
#pragma GCC unroll 8
    for (int i = 0; i < 8; ++i) {
      __m256i count = zero;
      for (int w = 0; w < kWords; ++w) {
        const uint64_t* lo = r + (2 * w) * plane + k + 4 * i;
        const uint64_t* hi = r + (2 * w + 1) * plane + k + 4 * i;
        const __m256i vl = _mm256_xor_si256(al[w], _mm256_loadu_si256(reinterpret_cast<const __m256i*>(lo)));
        const __m256i vh = _mm256_xor_si256(ah[w], _mm256_loadu_si256(reinterpret_cast<const __m256i*>(hi)));
        count = _mm256_add_epi8(count, _mm256_add_epi8(_mm256_shuffle_epi8(lut, vl), _mm256_shuffle_epi8(lut, vh)));
      }
      s[i] = _mm256_sad_epu8(count, zero);  // lane q: Hamming distance of disparity k + 4i + q
    }
    // vpsadbw zeroes bits 16-63 of each lane, so packus_epi32 of two such vectors keeps every
    // count (as words with a zero word after each), and packus_epi32 of two of those, read as
    // dwords, keeps all of them again: 7 packs for the 32 counts, no shifts or ORs.
    const __m256i q0 = _mm256_packus_epi32(_mm256_packus_epi32(s[0], s[1]), _mm256_packus_epi32(s[2], s[3]));
    const __m256i q1 = _mm256_packus_epi32(_mm256_packus_epi32(s[4], s[5]), _mm256_packus_epi32(s[6], s[7]));
    const __m256i bytes = _mm256_packus_epi16(q0, q1);
    const __m256i sorted = _mm256_shuffle_epi8(_mm256_permute4x64_epi64(bytes, 0xd8), order);
    _mm256_storeu_si256(reinterpret_cast<__m256i*>(out + k), sorted);
  }
}
#endif

#ifdef STEREO_SIMD_X86
#define STEREO_HAMMING_AVX512 1
// The AVX-512 form reads the reversed right row r of each word as "combs": comb[m] holds the 8
// words r[m], r[m + 8], ..., r[m + 56] (lane q = r[m + 8q]). Then the 8 combs m0 .. m0 + 7 hold
// the 64 words r[m0 .. m0 + 63], each comb's popcounts (VPOPCNTQ, <= 128) fit a byte, and
// shifting comb j's counts to byte j of its lane puts all 64 counts in disparity order (byte
// 8q + j = disparity k + 8q + j): one 64-byte store per 64 disparities, no narrowing
// conversions (VPMOVQB is two uops on Zen 4/5 and was the old kernel's limit: 8 of them per 64
// disparities).
constexpr int kCombLanes = 8;

// comb[m] for m in [0, count): r must hold count + 56 readable words. comb[m + 8] is comb[m]
// moved down one lane with r[m + 64] appended, so the row takes one VALIGNQ per comb.
STEREO_TARGET_AVX512 void BuildCombs(const uint64_t* r, size_t count, uint64_t* comb) {
  const size_t first = std::min<size_t>(kCombLanes, count);
  for (size_t m = 0; m < first; ++m) {
    for (int q = 0; q < kCombLanes; ++q) comb[m * kCombLanes + q] = r[m + kCombLanes * q];
  }
  for (size_t m = kCombLanes; m < count; ++m) {
    const __m512i before = _mm512_load_si512(comb + (m - kCombLanes) * kCombLanes);
    const __m512i next = _mm512_set1_epi64(static_cast<long long>(r[m + 56]));
    _mm512_store_si512(comb + m * kCombLanes, _mm512_alignr_epi64(next, before, 1));
  }
}

// All disparities [0, nd) of one pixel from the combs of each word (comb + base the pixel's
// first); the last partial block of 64 through a masked store.
// kChunks > 0: nd == 64 * kChunks, known at compile time (no per-block branch).
template <int kWords, int kChunks = 0>
STEREO_TARGET_AVX512 inline void Avx512Pixel(const uint64_t* a, const uint64_t* const* comb, size_t base, int nd_in,
                                             uint8_t* out) {
  const int nd = kChunks > 0 ? 64 * kChunks : nd_in;
  __m512i va[kWords];
  for (int w = 0; w < kWords; ++w) va[w] = _mm512_set1_epi64(static_cast<long long>(a[w]));
#pragma GCC unroll 8
  for (int k = 0; k < nd; k += 64) {
    __m512i bytes = _mm512_setzero_si512();
#pragma GCC unroll 8
    for (int j = 0; j < kCombLanes; ++j) {
      __m512i count = _mm512_setzero_si512();
      for (int w = 0; w < kWords; ++w) {
        const __m512i v = _mm512_load_si512(comb[w] + (base + k + j) * kCombLanes);
        count = _mm512_add_epi64(count, _mm512_popcnt_epi64(_mm512_xor_si512(va[w], v)));
      }
      bytes = _mm512_or_si512(bytes, _mm512_slli_epi64(count, 8 * j));
    }
    if (k + 64 <= nd) {
      _mm512_storeu_si512(out + k, bytes);
    } else {
      _mm512_mask_storeu_epi8(out + k, ~0ull >> (64 - (nd - k)), bytes);
    }
  }
}

// One row's pixels as Avx512Row hands them to the two loops below (functions, not lambdas, so
// that they carry the AVX-512 target and inline the pixel kernel in a portable build too).
struct PixelRun {
  const uint64_t* left0;
  const uint64_t* left1;  // the left row's words
  const uint64_t* const* comb;
  int pad, width, min_disparity, num_disparities;
  uint8_t* out_row;
  size_t stride;
};

// Pixels [x0, x1) with any valid range: cells outside it set to `worst`.
template <int kWords>
STEREO_TARGET_AVX512 void Avx512BorderPixels(const PixelRun& r, int x0, int x1, uint8_t worst) {
  for (int x = x0; x < x1; ++x) {
    uint8_t* out = r.out_row + x * r.stride;
    int kb, ke;
    support::ValidIndexRange(x, r.width, r.min_disparity, r.num_disparities, &kb, &ke);
    const uint64_t a[2] = {r.left0[x], r.left1[x]};
    // Only the blocks of 64 up to ke: those past it FillOutside would overwrite (at 2964 x 2000,
    // D = 512, the left border's pixels x < D hold x + 1 valid disparities, a sixth of the row).
    const int computed = std::min(r.num_disparities, (ke + 63) / 64 * 64);
    if (kb < ke) Avx512Pixel<kWords>(a, r.comb, r.pad + (r.width - 1 - x + r.min_disparity), computed, out);
    support::FillOutside(out, kb, ke, r.num_disparities, worst);
  }
}

// Pixels [x0, x1) whose every disparity is valid.
template <int kWords, int kChunks>
STEREO_TARGET_AVX512 void Avx512InteriorPixels(const PixelRun& r, int x0, int x1) {
  for (int x = x0; x < x1; ++x) {
    const uint64_t a[2] = {r.left0[x], r.left1[x]};
    Avx512Pixel<kWords, kChunks>(a, r.comb, r.pad + (r.width - 1 - x + r.min_disparity), r.num_disparities,
                                 r.out_row + x * r.stride);
  }
}

template <int kWords>
STEREO_TARGET_AVX512 void Avx512Row(const CensusDescriptors& left, const CensusDescriptors& right, int y,
                                    int min_disparity, int num_disparities, uint8_t worst,
                                    std::vector<uint64_t>* scratch, uint8_t* out_row, size_t stride) {
  const int width = left.width;
  // Every comb a pixel reads (m up to the last block's + 7, lanes up to + 56) inside the row.
  const int pad = (num_disparities + 63) / 64 * 64 + std::abs(min_disparity);
  ReversedDescriptorRow(right, y, pad, false, /*avx512=*/true, scratch);
  const size_t plane = static_cast<size_t>(width) + 2 * pad;
  const size_t count = plane - 56;
  // The combs after the reversed rows, 64-byte aligned (the vector's storage is 16-aligned).
  const size_t reversed = plane * kWords;
  if (scratch->size() < reversed + kWords * count * kCombLanes + kCombLanes) {
    scratch->resize(reversed + kWords * count * kCombLanes + kCombLanes);
  }
  uint64_t* comb_base = scratch->data() + reversed;
  comb_base += (64 - reinterpret_cast<uintptr_t>(comb_base) % 64) % 64 / sizeof(uint64_t);
  const uint64_t* comb[2];
  for (int w = 0; w < kWords; ++w) {
    uint64_t* c = comb_base + w * count * kCombLanes;
    BuildCombs(scratch->data() + w * plane, count, c);
    comb[w] = c;
  }
  const uint64_t* left0 = left.row(0, y);
  const uint64_t* left1 = left.row(kWords - 1, y);
  // Pixels whose every disparity matches inside the right row need no range or fill: their own
  // loop (and for D = 128, 256 and 512 a body without per-block branches).
  const int interior_begin = std::clamp(num_disparities - 1 + min_disparity, 0, width);
  const int interior_end = std::clamp(width + min_disparity, interior_begin, width);
  const PixelRun run{left0, left1, comb, pad, width, min_disparity, num_disparities, out_row, stride};
  Avx512BorderPixels<kWords>(run, 0, interior_begin, worst);
  switch (num_disparities) {
    case 128: Avx512InteriorPixels<kWords, 2>(run, interior_begin, interior_end); break;
    case 256: Avx512InteriorPixels<kWords, 4>(run, interior_begin, interior_end); break;
    case 512: Avx512InteriorPixels<kWords, 8>(run, interior_begin, interior_end); break;
    default: Avx512InteriorPixels<kWords, 0>(run, interior_begin, interior_end); break;
  }
  Avx512BorderPixels<kWords>(run, interior_end, width, worst);
}
#endif

// Which kernel the rows use: the widest this file was compiled with that ActiveSimd allows.
enum class HammingPath { kScalar, kAvx2, kAvx512 };
HammingPath ChooseHammingPath() {
  const SimdLevel level = ActiveSimd();
#ifdef STEREO_HAMMING_AVX512
  if (level == SimdLevel::kAvx512) return HammingPath::kAvx512;
#endif
#ifdef STEREO_SIMD_X86
  if (static_cast<int>(level) >= static_cast<int>(SimdLevel::kAvx2)) return HammingPath::kAvx2;
#endif
  (void)level;
  return HammingPath::kScalar;
}

#ifdef STEREO_SIMD_X86
// The AVX2 path's pixels of a row, rrev its reversed nibble-split right row: a function with the
// AVX2 target of its own, so that Avx2Pixel (and POPCNT in the tail) is inlined into the loop in
// a portable build too, where the default target of HammingRow could not inline it (a call per
// pixel: the portable AVX2 Hamming rows took ~20 % more time than the native ones).
template <int kWords>
STEREO_TARGET_AVX2 void Avx2Pixels(const CensusDescriptors& left, int y, int min_disparity, int num_disparities,
                                   uint8_t worst, const uint64_t* rrev, int pad, uint8_t* out_row, size_t stride) {
  const int width = left.width;
  const size_t plane = static_cast<size_t>(width) + 2 * pad;
  const int num_blocks = num_disparities / 32;
  for (int x = 0; x < width; ++x) {
    uint8_t* out = out_row + x * stride;
    int kb, ke;
    support::ValidIndexRange(x, width, min_disparity, num_disparities, &kb, &ke);
    const uint64_t* r = rrev + pad + (width - 1 - x + min_disparity);
    const uint64_t a[2] = {left.row(0, y)[x], left.row(kWords - 1, y)[x]};
    int vector_end = 32 * num_blocks;
    if (kb < ke && ke - kb >= 32) {
      Avx2Pixel<kWords>(a, r, plane, num_blocks, out);
    } else {
      vector_end = 0;
    }
    // The scalar tail reads the unsplit descriptor, rebuilt from the two nibble planes.
    for (int k = std::max(kb, vector_end); k < ke; ++k) {
      int count = 0;
      for (int w = 0; w < kWords; ++w) {
        const uint64_t v = r[(2 * w) * plane + k] | (r[(2 * w + 1) * plane + k] << 4);
        count += Popcount(a[w] ^ v);
      }
      out[k] = static_cast<uint8_t>(count);
    }
    support::FillOutside(out, kb, ke, num_disparities, worst);
  }
}
#endif

template <int kWords>
void HammingRow(const CensusDescriptors& left, const CensusDescriptors& right, int y,
                int min_disparity, int num_disparities, uint8_t worst, std::vector<uint64_t>* rrev,
                uint8_t* out_row, size_t stride) {
  static const HammingPath path = ChooseHammingPath();
#ifdef STEREO_HAMMING_AVX512
  if (path == HammingPath::kAvx512) {
    Avx512Row<kWords>(left, right, y, min_disparity, num_disparities, worst, rrev, out_row, stride);
    return;
  }
#endif
  const int width = left.width;
  const int pad = num_disparities + std::abs(min_disparity);
  ReversedDescriptorRow(right, y, pad, path == HammingPath::kAvx2, /*avx512=*/false, rrev);
#ifdef STEREO_SIMD_X86
  if (path == HammingPath::kAvx2) {
    Avx2Pixels<kWords>(left, y, min_disparity, num_disparities, worst, rrev->data(), pad, out_row, stride);
    return;
  }
#endif
  const size_t plane = static_cast<size_t>(width) + 2 * pad;
  for (int x = 0; x < width; ++x) {
    uint8_t* out = out_row + x * stride;
    int kb, ke;
    support::ValidIndexRange(x, width, min_disparity, num_disparities, &kb, &ke);
    const uint64_t* r = rrev->data() + pad + (width - 1 - x + min_disparity);
    const uint64_t a[2] = {left.row(0, y)[x], left.row(kWords - 1, y)[x]};
    ScalarPixel<kWords>(a, r, plane, kb, ke, out);
    support::FillOutside(out, kb, ke, num_disparities, worst);
  }
}

}  // namespace

void HammingCostRow(const CensusDescriptors& left, const CensusDescriptors& right, int y,
                    int min_disparity, int num_disparities, uint8_t* out_row,
                    std::vector<uint64_t>* scratch, int stride) {
  constexpr uint8_t kWorst = 255;  // CostVolume::WorstValue() of a uint8 volume
  const size_t pitch = stride > 0 ? static_cast<size_t>(stride) : static_cast<size_t>(num_disparities);
  if (left.num_words == 1) {
    HammingRow<1>(left, right, y, min_disparity, num_disparities, kWorst, scratch, out_row, pitch);
  } else {
    HammingRow<2>(left, right, y, min_disparity, num_disparities, kWorst, scratch, out_row, pitch);
  }
}

void HammingCostVolume(const Context& context, const CensusDescriptors& left,
                       const CensusDescriptors& right, int min_disparity, int num_disparities,
                       CostVolume* cost) {
  if (left.width != right.width || left.height != right.height || left.num_bits != right.num_bits ||
      left.num_words != right.num_words || left.num_words < 1 || left.num_words > 2 ||
      left.bits.size() != static_cast<size_t>(left.num_words) * left.width * left.height ||
      right.bits.size() != left.bits.size()) {
    throw InvalidArgument("Hamming cost: left descriptors " + std::to_string(left.width) + "x" +
                          std::to_string(left.height) + "x" + std::to_string(left.num_bits) +
                          " bits and right " + std::to_string(right.width) + "x" +
                          std::to_string(right.height) + "x" + std::to_string(right.num_bits) +
                          " bits; expected equal, non-empty, 1 or 2 words");
  }
  if (num_disparities <= 0) {
    throw InvalidArgument("Hamming cost: disparity range must hold at least one level, got " +
                          std::to_string(num_disparities));
  }
  support::PrepareVolume(context, left.width, left.height, min_disparity, num_disparities, CostType::kU8,
                "census", cost);
  // No Hamming distance exceeds the descriptor length: consumers (SGM) need not scan for it.
  cost->set_cost_bound(left.num_bits);
  uint8_t* data = cost->data<uint8_t>();
  const size_t row = static_cast<size_t>(left.width) * num_disparities;
  ParallelFor(0, left.height, support::kRowGrain, [&](int y0, int y1) {
    std::vector<uint64_t> rrev;
    for (int y = y0; y < y1; ++y) {
      HammingCostRow(left, right, y, min_disparity, num_disparities, data + y * row, &rrev);
    }
  });
}

}  // namespace stereo::census

STEREO_IGNORE_GCC105593_END
