// A 16 x 16 float block transposed in AVX-512 registers: backward-weight's dy^T tiles
// (conv_slab_weight.cc) and the bias gradient's per-position channel vectors (bias_gradient.cc).
#pragma once

#include <immintrin.h>

#include <cstdint>

#include "stereo/base/simd_kernel.h"

namespace stereo::nn::kernels::internal {

STEREO_IGNORE_GCC105593_BEGIN
// r[j] = (src[j], src[src_stride + j], ..., src[15 * src_stride + j]) for j < 16: rows c >= channels
// and positions j >= n (n <= 16) read as zero, and nothing outside them is read.
__attribute__((target("avx512f"))) inline void LoadTransposed16(const float* src, int64_t src_stride, int channels,
                                                                int n, __m512 r[16]) {
  const __mmask16 mask = static_cast<__mmask16>(n >= 16 ? 0xFFFF : (1u << n) - 1u);
  __m512 t[16];
  for (int c = 0; c < 16; ++c) r[c] = c < channels ? _mm512_maskz_loadu_ps(mask, src + c * src_stride) : _mm512_setzero_ps();
  // Within each 128-bit lane: pairs of rows interleaved, then pairs of pairs (4x4 transposes).
  for (int c = 0; c < 16; c += 2) {
    t[c] = _mm512_unpacklo_ps(r[c], r[c + 1]);
    t[c + 1] = _mm512_unpackhi_ps(r[c], r[c + 1]);
  }
  for (int c = 0; c < 16; c += 4) {
    const __m512d t0 = _mm512_castps_pd(t[c]), t1 = _mm512_castps_pd(t[c + 1]);
    const __m512d t2 = _mm512_castps_pd(t[c + 2]), t3 = _mm512_castps_pd(t[c + 3]);
    r[c] = _mm512_castpd_ps(_mm512_unpacklo_pd(t0, t2));
    r[c + 1] = _mm512_castpd_ps(_mm512_unpackhi_pd(t0, t2));
    r[c + 2] = _mm512_castpd_ps(_mm512_unpacklo_pd(t1, t3));
    r[c + 3] = _mm512_castpd_ps(_mm512_unpackhi_pd(t1, t3));
  }
  // Then the 128-bit lanes: r[4q + i] holds positions i, 4 + i, 8 + i, 12 + i of rows 4q..4q+3.
  for (int i = 0; i < 4; ++i) {
    t[i] = _mm512_shuffle_f32x4(r[i], r[4 + i], 0x88);       // positions i, 8 + i of rows 0-7
    t[4 + i] = _mm512_shuffle_f32x4(r[i], r[4 + i], 0xdd);   // 4 + i, 12 + i
    t[8 + i] = _mm512_shuffle_f32x4(r[8 + i], r[12 + i], 0x88);
    t[12 + i] = _mm512_shuffle_f32x4(r[8 + i], r[12 + i], 0xdd);
  }
  for (int i = 0; i < 8; ++i) {
    r[i] = _mm512_shuffle_f32x4(t[i], t[8 + i], 0x88);      // position i (i < 4) or 4 + (i - 4)
    r[8 + i] = _mm512_shuffle_f32x4(t[i], t[8 + i], 0xdd);  // position 8 + i or 12 + (i - 4)
  }
}
STEREO_IGNORE_GCC105593_END

}  // namespace stereo::nn::kernels::internal
