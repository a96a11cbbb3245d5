// Private to the fused census > sgm > wta kernel: the state it keeps between its two sweeps (the
// first sweep's uint16 direction sums, W x H x stride values) stored losslessly in 10 bits per
// value, 1.25 bytes instead of 2, so that the kernel's peak memory stays below half of OpenCV
// MODE_HH's (issue 15). The first sweep's sums never reach 1024: each of its kDirs <= 4 path
// costs is <= Cmax + P2 <= 255 (sgm_sweep8.h), so 4 x 255 = 1020 (16 paths keep uint16).
//
// Layout of n values (n a multiple of 32): n low bytes, then n / 32 uint64 words; word g holds
// bit 8 of values 32g .. 32g + 31 in its bits 0-31 and bit 9 in bits 32-63 (two mask registers,
// so packing is two AVX-512 tests and unpacking two masked adds).
#pragma once

#include "stereo/core/simd.h"
#ifdef STEREO_SIMD_X86
#include <immintrin.h>

#include <cstddef>
#include <cstdint>
#include <cstring>

// GCC 12 warns that the 512 -> 256-bit down-convert reads an unset pass-through operand (GCC bug
// 105593); the conversion itself is well defined.
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#pragma GCC diagnostic ignored "-Wuninitialized"

namespace stereo::aggregation::sgm_internal {

// Bytes of n packed values (n % 32 == 0), rounded up to 64 so that consecutive rows stay aligned.
constexpr size_t PackedStateBytes(size_t n) { return (n + n / 32 * 8 + 63) / 64 * 64; }

// Whether `dirs_per_sweep` path costs of at most `max_path_cost` each always sum below 1024.
constexpr bool PackedStateFits(int dirs_per_sweep, uint32_t max_path_cost) {
  return static_cast<uint64_t>(dirs_per_sweep) * max_path_cost <= 1023;
}

// Bits 8 and 9 of 32 uint16 values as the layout's high word.
STEREO_TARGET_AVX512 inline uint64_t PackHigh(__m512i v, __m512i bit8, __m512i bit9) {
  return static_cast<uint64_t>(_mm512_test_epi16_mask(v, bit8)) |
         static_cast<uint64_t>(_mm512_test_epi16_mask(v, bit9)) << 32;
}

// 32 packed values (low bytes, high word) back to uint16.
STEREO_TARGET_AVX512 inline __m512i UnpackGroup(__m256i low, uint64_t high, __m512i bit8, __m512i bit9) {
  __m512i v = _mm512_cvtepu8_epi16(low);
  v = _mm512_mask_add_epi16(v, static_cast<__mmask32>(high), v, bit8);
  return _mm512_mask_add_epi16(v, static_cast<__mmask32>(high >> 32), v, bit9);
}

// Whole-row forms of the layout (the sweeps of sgm_sweep8.h / sgm_sweep8_avx512.h pack and
// unpack chunk by chunk with the helpers here; tests check these against each other).
// src[0, n) (each < 1024) -> dst (PackedStateBytes(n) bytes, 32-byte aligned): the low bytes with
// streamed stores (the other sweep reads them much later); the caller fences (_mm_sfence).
STEREO_TARGET_AVX512 inline void PackStateAvx512(const uint16_t* src, size_t n, uint8_t* dst) {
  uint64_t* high = reinterpret_cast<uint64_t*>(dst + n);
  const __m512i bit8 = _mm512_set1_epi16(0x100), bit9 = _mm512_set1_epi16(0x200);
  for (size_t g = 0; g < n / 32; ++g) {
    const __m512i v = _mm512_loadu_si512(src + 32 * g);
    _mm256_stream_si256(reinterpret_cast<__m256i*>(dst + 32 * g), _mm512_cvtepi16_epi8(v));
    high[g] = PackHigh(v, bit8, bit9);
  }
}

STEREO_TARGET_AVX512 inline void UnpackStateAvx512(const uint8_t* src, size_t n, uint16_t* dst) {
  const uint64_t* high = reinterpret_cast<const uint64_t*>(src + n);
  const __m512i bit8 = _mm512_set1_epi16(0x100), bit9 = _mm512_set1_epi16(0x200);
  for (size_t g = 0; g < n / 32; ++g) {
    const __m256i low = _mm256_load_si256(reinterpret_cast<const __m256i*>(src + 32 * g));
    _mm512_storeu_si512(dst + 32 * g, UnpackGroup(low, high[g], bit8, bit9));
  }
}

// The same layout with AVX2: 32 values per step as two 16-lane halves.
// Bits 8 and 9 of 32 uint16 values (a: values 0-15, b: 16-31) as the layout's high word.
STEREO_TARGET_AVX2 inline uint64_t PackHighAvx2(__m256i a, __m256i b) {
  // Bit 8 (resp. 9) shifted into each word's sign; signed saturation keeps the sign per byte;
  // packs interleaves 128-bit lanes and permute4x64(0xD8) puts the 32 bytes back in order.
  const __m256i s8 = _mm256_permute4x64_epi64(_mm256_packs_epi16(_mm256_slli_epi16(a, 7), _mm256_slli_epi16(b, 7)), 0xD8);
  const __m256i s9 = _mm256_permute4x64_epi64(_mm256_packs_epi16(_mm256_slli_epi16(a, 6), _mm256_slli_epi16(b, 6)), 0xD8);
  return static_cast<uint64_t>(static_cast<uint32_t>(_mm256_movemask_epi8(s8))) |
         static_cast<uint64_t>(static_cast<uint32_t>(_mm256_movemask_epi8(s9))) << 32;
}

STEREO_TARGET_AVX2 inline void PackStateAvx2(const uint16_t* src, size_t n, uint8_t* dst) {
  uint64_t* high = reinterpret_cast<uint64_t*>(dst + n);
  const __m256i low_byte = _mm256_set1_epi16(0xFF);
  for (size_t g = 0; g < n / 32; ++g) {
    const __m256i a = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(src + 32 * g));
    const __m256i b = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(src + 32 * g + 16));
    // packus/packs interleave 128-bit lanes; permute4x64(0xD8) puts the 32 bytes back in order.
    const __m256i lo = _mm256_permute4x64_epi64(
        _mm256_packus_epi16(_mm256_and_si256(a, low_byte), _mm256_and_si256(b, low_byte)), 0xD8);
    _mm256_stream_si256(reinterpret_cast<__m256i*>(dst + 32 * g), lo);
    high[g] = PackHighAvx2(a, b);
  }
}

// `value` in the 16-bit lanes whose bit is set in the 16-bit mask m, 0 elsewhere.
STEREO_TARGET_AVX2 inline __m256i ExpandMask16(uint32_t m, __m256i bits, __m256i value) {
  const __m256i set = _mm256_cmpeq_epi16(_mm256_and_si256(_mm256_set1_epi16(static_cast<short>(m)), bits), bits);
  return _mm256_and_si256(set, value);
}

STEREO_TARGET_AVX2 inline void UnpackStateAvx2(const uint8_t* src, size_t n, uint16_t* dst) {
  const uint64_t* high = reinterpret_cast<const uint64_t*>(src + n);
  const __m256i bits = _mm256_setr_epi16(1, 2, 4, 8, 16, 32, 64, 128, 256, 512, 1024, 2048, 4096, 8192,
                                         16384, static_cast<short>(32768));
  const __m256i bit8 = _mm256_set1_epi16(0x100), bit9 = _mm256_set1_epi16(0x200);
  for (size_t g = 0; g < n / 32; ++g) {
    const uint64_t h = high[g];
    const uint32_t m8 = static_cast<uint32_t>(h), m9 = static_cast<uint32_t>(h >> 32);
    const __m128i* lo = reinterpret_cast<const __m128i*>(src + 32 * g);
    __m256i a = _mm256_cvtepu8_epi16(_mm_load_si128(lo));
    __m256i b = _mm256_cvtepu8_epi16(_mm_load_si128(lo + 1));
    a = _mm256_or_si256(a, _mm256_or_si256(ExpandMask16(m8 & 0xFFFF, bits, bit8), ExpandMask16(m9 & 0xFFFF, bits, bit9)));
    b = _mm256_or_si256(b, _mm256_or_si256(ExpandMask16(m8 >> 16, bits, bit8), ExpandMask16(m9 >> 16, bits, bit9)));
    _mm256_storeu_si256(reinterpret_cast<__m256i*>(dst + 32 * g), a);
    _mm256_storeu_si256(reinterpret_cast<__m256i*>(dst + 32 * g + 16), b);
  }
}

}  // namespace stereo::aggregation::sgm_internal

#pragma GCC diagnostic pop
#endif  // STEREO_SIMD_X86
