// Private to the fused census > sgm > wta kernel: the state it keeps between its two sweeps (the
// first sweep's uint16 direction sums, W x H x stride values) stored losslessly in 10 bits per
// value, 1.25 bytes instead of 2, so that the kernel's peak memory stays below half of OpenCV
// MODE_HH's (issue 15). The first sweep's sums never reach 1024: each of its kDirs <= 4 path
// costs is <= Cmax + P2 <= 255 (sgm_sweep8.h), so 4 x 255 = 1020 (16 paths keep uint16).
//
// Layout of one row of `pixels` pixels with nd values each (PackedStateLayout): first every
// pixel's low bytes, pixel x's at x * low_stride (nd rounded up to 8, so that a pixel pads at most
// 7 bytes: D = 70 takes 96 bytes a pixel, not the 120 of a 32-lane stride), then the high words,
// pixel x's group g (values 32g .. 32g + 31) at word x * groups + g; a word holds bit 8 of its
// values in bits 0-31 and bit 9 in bits 32-63 (two mask registers, so packing is two AVX-512
// tests and unpacking two masked adds). Values past nd in a pixel's last group are unspecified
// (the writers store there what their lanes hold, or nothing); readers must not use them. When
// nd rounded up to 8 is a multiple of 32 (e.g. D = 128) every pixel starts 32-byte aligned and the
// sweeps stream their stores, except the 64-lane sweep's D = 128 / 256 / 512 bodies, which store
// whole vectors plainly (measured cheaper, sgm_sweep8_avx512.h).
#pragma once

#include "stereo/base/simd_kernel.h"
#include "stereo/core/simd.h"
#ifdef STEREO_SIMD_X86
#include <immintrin.h>

#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <cstring>

STEREO_IGNORE_GCC105593_BEGIN

namespace stereo::aggregation::sgm_internal {

// Where a chunk of a pixel's values lies in a packed row: its first low byte and high word, and
// the pixel's low bytes from there on, capped at the chunk's lanes.
struct PackedChunk {
  size_t low, high;
  int low_bytes;
};

// Where a row's values lie (see above).
struct PackedStateLayout {
  constexpr PackedStateLayout(size_t pixels_in, int nd_in)
      : pixels(pixels_in), nd(nd_in), low_stride((static_cast<size_t>(nd_in) + 7) / 8 * 8),
        groups((static_cast<size_t>(nd_in) + 31) / 32) {}
  size_t pixels;
  int nd;             // values per pixel, >= 1
  size_t low_stride;  // low bytes per pixel: nd rounded up to 8
  size_t groups;      // high words per pixel: nd rounded up to 32, / 32
  // Byte offset of the high words (a multiple of 8).
  constexpr size_t HighOffset() const { return pixels * low_stride; }
  // The row's bytes, rounded up to 64 so that consecutive rows stay 64-byte aligned.
  constexpr size_t Bytes() const { return (pixels * (low_stride + 8 * groups) + 63) / 64 * 64; }
  // The chunk of `lanes` values (32 or 64) from value k (a multiple of 32) of pixel x; high is a
  // word index from HighOffset().
  constexpr PackedChunk Chunk(size_t x, size_t k, size_t lanes) const {
    return {x * low_stride + k, x * groups + k / 32, static_cast<int>(std::min(lanes, low_stride - k))};
  }
};

// Bytes of one packed row of `pixels` pixels with nd values each.
constexpr size_t PackedStateBytes(size_t pixels, int nd) { return PackedStateLayout(pixels, nd).Bytes(); }

// Whether `dirs_per_sweep` path costs of at most `max_path_cost` each always sum below 1024.
constexpr bool PackedStateFits(int dirs_per_sweep, uint32_t max_path_cost) {
  return static_cast<uint64_t>(dirs_per_sweep) * max_path_cost <= 1023;
}

// 32 packed values (low bytes, high word) back to uint16.
STEREO_TARGET_AVX512 inline __m512i UnpackGroup(__m256i low, uint64_t high, __m512i bit8, __m512i bit9) {
  __m512i v = _mm512_cvtepu8_epi16(low);
  v = _mm512_mask_add_epi16(v, static_cast<__mmask32>(high), v, bit8);
  return _mm512_mask_add_epi16(v, static_cast<__mmask32>(high >> 32), v, bit9);
}

// 64 values of a pixel (s0: values k .. k + 31, s1: k + 32 .. k + 63, k a multiple of 64) into
// the layout: `low` = where value k's low byte goes, `high` = the word of its group; low_bytes =
// the pixel's low bytes from k on, capped at 64 (>= 1). `stream`: the 64 low bytes with a
// streamed store (low 64-byte aligned; the caller fences), else a store masked to low_bytes, so
// that the next pixel's bytes are never touched. The second group's word is written only where
// the pixel has one (low_bytes > 32). The high words are always streamed (the caller fences): as
// 8-byte plain stores next to the low bytes' they measured dearer (64-lane sweep, D = 192,
// 1500 pixels: first sweep 62 against 49 ms).
// This form takes the values as their low bytes and bits 8 and 9 as masks (lane i = value k + i),
// as the 64-lane sweep adds them in 8 bits; StoreChunk64 below takes uint16 values.
STEREO_TARGET_AVX512 inline void StoreChunk64Bytes(__m512i low_bytes_of, __mmask64 bit8, __mmask64 bit9, uint8_t* low,
                                                   int low_bytes, bool stream, uint64_t* high) {
  if (stream) {
    _mm512_stream_si512(reinterpret_cast<__m512i*>(low), low_bytes_of);
  } else if (low_bytes >= 64) {
    _mm512_storeu_si512(low, low_bytes_of);
  } else {
    _mm512_mask_storeu_epi8(low, ~0ull >> (64 - low_bytes), low_bytes_of);
  }
  // kunpackd keeps the low 32 bits of each mask: bit 8 in the word's bits 0-31, bit 9 in 32-63.
  _mm_stream_si64(reinterpret_cast<long long*>(high), static_cast<long long>(_cvtmask64_u64(_mm512_kunpackd(bit9, bit8))));
  if (low_bytes > 32) {
    const uint64_t word = _cvtmask64_u64(_mm512_kunpackd(_kshiftri_mask64(bit9, 32), _kshiftri_mask64(bit8, 32)));
    _mm_stream_si64(reinterpret_cast<long long*>(high + 1), static_cast<long long>(word));
  }
}

// StoreChunk64Bytes' two high words, gathered in a register instead of stored one by one:
// `line` shifted down by two words with the chunk's bit 8 and bit 9 masks in its top lanes (6:
// bit 8, 7: bit 9). After four chunks, HighWordsLine turns `line` into the four chunks' eight
// high words in order (after two, its lanes 4-7 hold two chunks' four words), so that a pixel's
// high words take one vector store instead of two 8-byte stores a chunk.
STEREO_TARGET_AVX512 inline __m512i ShiftInHighMasks(__m512i line, __mmask64 bit8, __mmask64 bit9) {
  const __m128i masks = _mm_insert_epi64(_mm_cvtsi64_si128(static_cast<long long>(_cvtmask64_u64(bit8))),
                                         static_cast<long long>(_cvtmask64_u64(bit9)), 1);
  return _mm512_alignr_epi64(_mm512_castsi128_si512(masks), line, 2);
}

// ShiftInHighMasks' register after four chunks as their high words: each 128-bit lane's dwords
// (bit 8 low, high, bit 9 low, high) -> (bit 8 low, bit 9 low | bit 8 high, bit 9 high).
STEREO_TARGET_AVX512 inline __m512i HighWordsLine(__m512i line) {
  return _mm512_shuffle_epi32(line, _MM_PERM_DBCA);
}

STEREO_TARGET_AVX512 inline void StoreChunk64(__m512i s0, __m512i s1, uint8_t* low, int low_bytes, bool stream,
                                              uint64_t* high) {
  const __m512i bit8 = _mm512_set1_epi16(0x100), bit9 = _mm512_set1_epi16(0x200);
  const __m512i lo = _mm512_inserti64x4(_mm512_castsi256_si512(_mm512_cvtepi16_epi8(s0)), _mm512_cvtepi16_epi8(s1), 1);
  const __mmask64 m8 = _mm512_kunpackd(_mm512_test_epi16_mask(s1, bit8), _mm512_test_epi16_mask(s0, bit8));
  const __mmask64 m9 = _mm512_kunpackd(_mm512_test_epi16_mask(s1, bit9), _mm512_test_epi16_mask(s0, bit9));
  StoreChunk64Bytes(lo, m8, m9, low, low_bytes, stream, high);
}

// StoreChunk64 read back: the values of its lanes < low_bytes (a1 = 0 when low_bytes <= 32). Reads
// no byte of `low` past low_bytes, no word past the pixel's groups.
STEREO_TARGET_AVX512 inline void LoadChunk64(const uint8_t* low, int low_bytes, const uint64_t* high, __m512i* a0,
                                             __m512i* a1) {
  const __m512i bit8 = _mm512_set1_epi16(0x100), bit9 = _mm512_set1_epi16(0x200);
  const __m512i lo = low_bytes >= 64 ? _mm512_loadu_si512(low) : _mm512_maskz_loadu_epi8(~0ull >> (64 - low_bytes), low);
  *a0 = UnpackGroup(_mm512_castsi512_si256(lo), high[0], bit8, bit9);
  *a1 = low_bytes > 32 ? UnpackGroup(_mm512_extracti64x4_epi64(lo, 1), high[1], bit8, bit9) : _mm512_setzero_si512();
}

// The same layout with AVX2: one 32-value group per step as two 16-lane halves.
// Bits 8 and 9 of 32 uint16 values (a: values 0-15, b: 16-31) as the layout's high word.
STEREO_TARGET_AVX2 inline uint64_t PackHighAvx2(__m256i a, __m256i b) {
  // Bit 8 (resp. 9) shifted into each word's sign; signed saturation keeps the sign per byte;
  // packs interleaves 128-bit lanes and permute4x64(0xD8) puts the 32 bytes back in order.
  const __m256i s8 = _mm256_permute4x64_epi64(_mm256_packs_epi16(_mm256_slli_epi16(a, 7), _mm256_slli_epi16(b, 7)), 0xD8);
  const __m256i s9 = _mm256_permute4x64_epi64(_mm256_packs_epi16(_mm256_slli_epi16(a, 6), _mm256_slli_epi16(b, 6)), 0xD8);
  return static_cast<uint64_t>(static_cast<uint32_t>(_mm256_movemask_epi8(s8))) |
         static_cast<uint64_t>(static_cast<uint32_t>(_mm256_movemask_epi8(s9))) << 32;
}

// A group's 32 values (a: 0-15, b: 16-31) into the layout: low bytes at `low` (streamed when
// `stream`: 32 bytes, low 32-byte aligned; else the first low_bytes, a multiple of 8 in 8..32:
// below 32 a 16- and/or an 8-byte store, cheaper than vpmaskmovq on some AMD cores), the high
// word streamed to *high; the caller fences (_mm_sfence).
STEREO_TARGET_AVX2 inline void StoreGroupAvx2(__m256i a, __m256i b, uint8_t* low, int low_bytes, bool stream,
                                              uint64_t* high) {
  const __m256i low_byte = _mm256_set1_epi16(0xFF);
  // packus interleaves 128-bit lanes; permute4x64(0xD8) puts the 32 bytes back in order.
  const __m256i lo = _mm256_permute4x64_epi64(
      _mm256_packus_epi16(_mm256_and_si256(a, low_byte), _mm256_and_si256(b, low_byte)), 0xD8);
  if (stream) {
    _mm256_stream_si256(reinterpret_cast<__m256i*>(low), lo);
  } else if (low_bytes >= 32) {
    _mm256_storeu_si256(reinterpret_cast<__m256i*>(low), lo);
  } else {
    __m128i* out = reinterpret_cast<__m128i*>(low);
    if (low_bytes >= 16) {
      _mm_storeu_si128(out, _mm256_castsi256_si128(lo));
      if (low_bytes > 16) _mm_storel_epi64(out + 1, _mm256_extracti128_si256(lo, 1));
    } else {
      _mm_storel_epi64(out, _mm256_castsi256_si128(lo));
    }
  }
  _mm_stream_si64(reinterpret_cast<long long*>(high), static_cast<long long>(PackHighAvx2(a, b)));
}

// `value` in the 16-bit lanes whose bit is set in the 16-bit mask m, 0 elsewhere.
STEREO_TARGET_AVX2 inline __m256i ExpandMask16(uint32_t m, __m256i bits, __m256i value) {
  const __m256i set = _mm256_cmpeq_epi16(_mm256_and_si256(_mm256_set1_epi16(static_cast<short>(m)), bits), bits);
  return _mm256_and_si256(set, value);
}

// StoreGroupAvx2 read back: lanes < low_bytes exact; reads no byte of `low` past low_bytes.
STEREO_TARGET_AVX2 inline void LoadGroupAvx2(const uint8_t* low, int low_bytes, uint64_t high, __m256i* a,
                                             __m256i* b) {
  const __m256i bits = _mm256_setr_epi16(1, 2, 4, 8, 16, 32, 64, 128, 256, 512, 1024, 2048, 4096, 8192,
                                         16384, static_cast<short>(32768));
  const __m256i bit8 = _mm256_set1_epi16(0x100), bit9 = _mm256_set1_epi16(0x200);
  const __m128i* in = reinterpret_cast<const __m128i*>(low);
  __m128i lo0, lo1 = _mm_setzero_si128();
  if (low_bytes >= 32) {
    lo0 = _mm_loadu_si128(in);
    lo1 = _mm_loadu_si128(in + 1);
  } else if (low_bytes >= 16) {
    lo0 = _mm_loadu_si128(in);
    if (low_bytes > 16) lo1 = _mm_loadl_epi64(in + 1);
  } else {
    lo0 = _mm_loadl_epi64(in);
  }
  const uint32_t m8 = static_cast<uint32_t>(high), m9 = static_cast<uint32_t>(high >> 32);
  *a = _mm256_or_si256(_mm256_cvtepu8_epi16(lo0),
                       _mm256_or_si256(ExpandMask16(m8 & 0xFFFF, bits, bit8), ExpandMask16(m9 & 0xFFFF, bits, bit9)));
  *b = _mm256_or_si256(_mm256_cvtepu8_epi16(lo1),
                       _mm256_or_si256(ExpandMask16(m8 >> 16, bits, bit8), ExpandMask16(m9 >> 16, bits, bit9)));
}

// Whole-row forms of the layout, through the chunk helpers the sweeps (sgm_sweep8.h,
// sgm_sweep8_avx512.h) use; tests check them against each other and the sweeps against them
// (LoadChunk64 is checked through the 64-lane sweep's packed rows).
// src: `layout.pixels` pixels of values < 1024, pixel x's at src + x * src_stride (src_stride >=
// layout.groups * 32; lanes past nd are packed too, as the sweeps pack their guard lanes) ->
// dst (layout.Bytes() bytes, 64-byte aligned). Fenced before it returns.
STEREO_TARGET_AVX512 inline void PackStateAvx512(const uint16_t* src, size_t src_stride, const PackedStateLayout& layout,
                                                 uint8_t* dst) {
  uint64_t* high = reinterpret_cast<uint64_t*>(dst + layout.HighOffset());
  for (size_t x = 0; x < layout.pixels; ++x) {
    for (size_t k = 0; k < layout.groups * 32; k += 64) {
      const uint16_t* v = src + x * src_stride + k;
      const PackedChunk c = layout.Chunk(x, k, 64);
      const __m512i s1 = c.low_bytes > 32 ? _mm512_loadu_si512(v + 32) : _mm512_setzero_si512();
      StoreChunk64(_mm512_loadu_si512(v), s1, dst + c.low, c.low_bytes, false, high + c.high);
    }
  }
  _mm_sfence();  // the high words are streamed
}

STEREO_TARGET_AVX2 inline void PackStateAvx2(const uint16_t* src, size_t src_stride, const PackedStateLayout& layout,
                                             uint8_t* dst) {
  uint64_t* high = reinterpret_cast<uint64_t*>(dst + layout.HighOffset());
  for (size_t x = 0; x < layout.pixels; ++x) {
    for (size_t k = 0; k < layout.groups * 32; k += 32) {
      const __m256i* v = reinterpret_cast<const __m256i*>(src + x * src_stride + k);
      const PackedChunk c = layout.Chunk(x, k, 32);
      StoreGroupAvx2(_mm256_loadu_si256(v), _mm256_loadu_si256(v + 1), dst + c.low, c.low_bytes, false, high + c.high);
    }
  }
  _mm_sfence();  // the high words are streamed
}

// dst: pixel x's values at dst + x * dst_stride (dst_stride >= layout.groups * 32); lanes < nd are
// the packed values, lanes up to groups * 32 unspecified.
STEREO_TARGET_AVX2 inline void UnpackStateAvx2(const uint8_t* src, const PackedStateLayout& layout, uint16_t* dst,
                                               size_t dst_stride) {
  const uint64_t* high = reinterpret_cast<const uint64_t*>(src + layout.HighOffset());
  for (size_t x = 0; x < layout.pixels; ++x) {
    for (size_t k = 0; k < layout.groups * 32; k += 32) {
      const PackedChunk c = layout.Chunk(x, k, 32);
      __m256i a, b;
      LoadGroupAvx2(src + c.low, c.low_bytes, high[c.high], &a, &b);
      __m256i* o = reinterpret_cast<__m256i*>(dst + x * dst_stride + k);
      _mm256_storeu_si256(o, a);
      _mm256_storeu_si256(o + 1, b);
    }
  }
}

}  // namespace stereo::aggregation::sgm_internal

STEREO_IGNORE_GCC105593_END
#endif  // STEREO_SIMD_X86
