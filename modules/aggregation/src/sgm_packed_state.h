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

// The same layout with AVX2: one 32-value group per step. The sweep (sgm_sweep8.h) hands a group
// over as bytes: its low bytes (value order) and "high bytes" h = bits 8 and 9 of each value (0..3,
// value order); the whole-row forms below as uint16 halves (a: values 0-15, b: 16-31).
// The layout's high word of a group from its high bytes: bit 0 (resp. 1) of each byte moved to its
// bit 7 by a 16-bit shift (a byte's bit 7 then comes from that byte alone: all movemask reads).
STEREO_TARGET_AVX2 inline uint64_t HighWordAvx2(__m256i h) {
  const uint32_t m8 = static_cast<uint32_t>(_mm256_movemask_epi8(_mm256_slli_epi16(h, 7)));
  const uint32_t m9 = static_cast<uint32_t>(_mm256_movemask_epi8(_mm256_slli_epi16(h, 6)));
  return static_cast<uint64_t>(m8) | static_cast<uint64_t>(m9) << 32;
}

// A group's low bytes and high bytes into the layout: low bytes at `low` (streamed when `stream`:
// 32 bytes, low 32-byte aligned; else the first low_bytes, a multiple of 8 in 8..32: below 32 a
// 16- and/or an 8-byte store, cheaper than vpmaskmovq on some AMD cores), the high word streamed
// to *high (a plain store would first read its line from DRAM); the caller fences (_mm_sfence).
STEREO_TARGET_AVX2 inline void StoreGroupBytesAvx2(__m256i lo, __m256i h, uint8_t* low, int low_bytes, bool stream,
                                                   uint64_t* high) {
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
  _mm_stream_si64(reinterpret_cast<long long*>(high), static_cast<long long>(HighWordAvx2(h)));
}

// 32 uint16 values < 1024 in "unpacked order" (as _mm256_unpacklo / unpackhi_epi8 leave a byte
// vector's lanes: lo = values 0-7 and 16-23, hi = 8-15 and 24-31) into the layout, as above:
// packus of such a pair is already in value order (no cross-lane permute).
STEREO_TARGET_AVX2 inline void StoreGroupUnpackedAvx2(__m256i lo, __m256i hi, uint8_t* low, int low_bytes,
                                                      bool stream, uint64_t* high) {
  const __m256i low_byte = _mm256_set1_epi16(0xFF);
  const __m256i bytes = _mm256_packus_epi16(_mm256_and_si256(lo, low_byte), _mm256_and_si256(hi, low_byte));
  const __m256i h = _mm256_packus_epi16(_mm256_srli_epi16(lo, 8), _mm256_srli_epi16(hi, 8));
  StoreGroupBytesAvx2(bytes, h, low, low_bytes, stream, high);
}

// Values 0-15 and 16-31 (a, b) to unpacked order and back (the same swap of 128-bit lanes).
STEREO_TARGET_AVX2 inline void SwapMiddleLanesAvx2(__m256i a, __m256i b, __m256i* lo, __m256i* hi) {
  *lo = _mm256_permute2x128_si256(a, b, 0x20);
  *hi = _mm256_permute2x128_si256(a, b, 0x31);
}

// A group's 32 values (a: 0-15, b: 16-31) into the layout (StoreGroupBytesAvx2's stores).
STEREO_TARGET_AVX2 inline void StoreGroupAvx2(__m256i a, __m256i b, uint8_t* low, int low_bytes, bool stream,
                                              uint64_t* high) {
  __m256i lo, hi;
  SwapMiddleLanesAvx2(a, b, &lo, &hi);
  StoreGroupUnpackedAvx2(lo, hi, low, low_bytes, stream, high);
}

// StoreGroupBytesAvx2 read back: the low bytes (lanes < low_bytes exact; reads no byte of `low`
// past low_bytes) and the high bytes (0..3) of the group whose word is *high.
STEREO_TARGET_AVX2 inline void LoadGroupBytesAvx2(const uint8_t* low, int low_bytes, const uint64_t* high,
                                                  __m256i* lo, __m256i* h) {
  const __m128i* in = reinterpret_cast<const __m128i*>(low);
  if (low_bytes >= 32) {
    *lo = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(low));
  } else if (low_bytes >= 16) {
    const __m128i upper = low_bytes > 16 ? _mm_loadl_epi64(in + 1) : _mm_setzero_si128();
    *lo = _mm256_inserti128_si256(_mm256_castsi128_si256(_mm_loadu_si128(in)), upper, 1);
  } else {
    *lo = _mm256_inserti128_si256(_mm256_castsi128_si256(_mm_loadl_epi64(in)), _mm_setzero_si128(), 1);
  }
  // Byte i takes byte i / 8 (bit 8 of values 8 (i / 8) ..) and byte 4 + i / 8 (bit 9) of the
  // word, which pshufb finds in each 128-bit lane's copy, and tests bit i % 8 of them.
  const __m256i word = _mm256_set1_epi64x(static_cast<long long>(*high));
  const __m256i of8 = _mm256_setr_epi8(0, 0, 0, 0, 0, 0, 0, 0, 1, 1, 1, 1, 1, 1, 1, 1,
                                       2, 2, 2, 2, 2, 2, 2, 2, 3, 3, 3, 3, 3, 3, 3, 3);
  const __m256i of9 = _mm256_add_epi8(of8, _mm256_set1_epi8(4));
  const __m256i bit = _mm256_set1_epi64x(static_cast<long long>(0x8040201008040201ull));
  const __m256i b8 = _mm256_min_epu8(_mm256_and_si256(_mm256_shuffle_epi8(word, of8), bit), _mm256_set1_epi8(1));
  const __m256i b9 = _mm256_cmpeq_epi8(_mm256_and_si256(_mm256_shuffle_epi8(word, of9), bit), bit);
  *h = _mm256_or_si256(b8, _mm256_and_si256(b9, _mm256_set1_epi8(2)));
}

// The same as uint16 values in unpacked order (see StoreGroupUnpackedAvx2).
STEREO_TARGET_AVX2 inline void LoadGroupUnpackedAvx2(const uint8_t* low, int low_bytes, const uint64_t* high,
                                                     __m256i* lo, __m256i* hi) {
  __m256i bytes, h;
  LoadGroupBytesAvx2(low, low_bytes, high, &bytes, &h);
  *lo = _mm256_unpacklo_epi8(bytes, h);
  *hi = _mm256_unpackhi_epi8(bytes, h);
}

// StoreGroupAvx2 read back: lanes < low_bytes exact; reads no byte of `low` past low_bytes.
STEREO_TARGET_AVX2 inline void LoadGroupAvx2(const uint8_t* low, int low_bytes, const uint64_t* high, __m256i* a,
                                             __m256i* b) {
  __m256i lo, hi;
  LoadGroupUnpackedAvx2(low, low_bytes, high, &lo, &hi);
  SwapMiddleLanesAvx2(lo, hi, a, b);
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
      LoadGroupAvx2(src + c.low, c.low_bytes, high + c.high, &a, &b);
      __m256i* o = reinterpret_cast<__m256i*>(dst + x * dst_stride + k);
      _mm256_storeu_si256(o, a);
      _mm256_storeu_si256(o + 1, b);
    }
  }
}

}  // namespace stereo::aggregation::sgm_internal

STEREO_IGNORE_GCC105593_END
#endif  // STEREO_SIMD_X86
