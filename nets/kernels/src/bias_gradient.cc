// The float bias gradient on AVX-512: 16 channels per vector pair, each lane the same in-order
// double sum as BiasGradient's scalar loop (conv3d.cc), so the same bits.
#include <immintrin.h>

#include <algorithm>
#include <cstdint>

#include "conv_internal.h"
#include "stereo/base/parallel.h"
#include "stereo/base/simd_kernel.h"
#include "transpose16.h"

namespace stereo::nn::kernels::internal {
namespace {

constexpr int kBiasBlock = 16;  // channels per vector pair (and per parallel chunk)

STEREO_IGNORE_GCC105593_BEGIN
// dbias[k0 + c] for c < min(16, k - k0): positions in blocks of 16 transposed so that each one is a
// vector of the 16 channels, converted to double and added in position order (image by image).
__attribute__((target("avx512f"))) void SumChannelBlock(int n, int k, int64_t pixels, const float* dy, int k0,
                                                        float* dbias) {
  const int channels = std::min(kBiasBlock, k - k0);
  __m512d lo = _mm512_setzero_pd(), hi = _mm512_setzero_pd();
  for (int ni = 0; ni < n; ++ni) {
    const float* src = dy + (int64_t(ni) * k + k0) * pixels;
    for (int64_t p0 = 0; p0 < pixels; p0 += 16) {
      const int count = int(std::min<int64_t>(16, pixels - p0));
      __m512 r[16];
      LoadTransposed16(src + p0, pixels, channels, count, r);
      for (int j = 0; j < count; ++j) {
        lo = _mm512_add_pd(lo, _mm512_cvtps_pd(_mm512_castps512_ps256(r[j])));
        hi = _mm512_add_pd(hi, _mm512_cvtps_pd(_mm256_castpd_ps(_mm512_extractf64x4_pd(_mm512_castps_pd(r[j]), 1))));
      }
    }
  }
  double sum[kBiasBlock];
  _mm512_storeu_pd(sum, lo);
  _mm512_storeu_pd(sum + 8, hi);
  for (int c = 0; c < channels; ++c) dbias[k0 + c] = float(sum[c]);
}
STEREO_IGNORE_GCC105593_END

}  // namespace

void BiasGradientAvx512(int n, int k, int64_t pixels, const float* dy, float* dbias) {
  ParallelFor(0, (k + kBiasBlock - 1) / kBiasBlock, 1, [&](int block_begin, int block_end) {
    for (int b = block_begin; b < block_end; ++b) SumChannelBlock(n, k, pixels, dy, b * kBiasBlock, dbias);
  });
}

}  // namespace stereo::nn::kernels::internal
