// The AVX2 form of a Birchfield-Tomasi cost row (bt_row.h), chosen at run time where ActiveSimd()
// is avx2 or avx512 (it was inline code under #if __AVX2__ in bt_cost.cc before, so a portable
// build never ran it and a native one ran it under STEREO_SIMD=scalar too). Eight disparities at
// a time, each lane computing exactly BtCells' expression: std::max(a, b) is _mm256_max_ps(b, a)
// and std::min(a, b) is _mm256_min_ps(b, a), also for equal or signed-zero operands, and the
// channel sum starts at 0 and adds in channel order. The tail runs BtCells.
#include "bt_row.h"

#include "stereo/core/simd.h"

#ifdef STEREO_SIMD_X86
#include <immintrin.h>

namespace stereo::costs::bt_internal {
namespace {

template <int C>
STEREO_TARGET_AVX2 void Row(const BtRowInput& in, float* out_row) {
  const size_t width = static_cast<size_t>(in.width);
  const __m256 zero = _mm256_setzero_ps(), count = _mm256_set1_ps(static_cast<float>(C));
  const __m256 limit = _mm256_set1_ps(in.trunc);
  for (int x = 0; x < in.width; ++x) {
    float* out = out_row + static_cast<size_t>(x) * in.num_disparities;
    int kb, ke;
    const float* r = PrepareBtPixel(in, x, out, &kb, &ke);
    __m256 l[C], l_lo[C], l_hi[C];
    for (int c = 0; c < C; ++c) {
      l[c] = _mm256_set1_ps(in.left[c][x]);
      l_lo[c] = _mm256_set1_ps(in.left[C + c][x]);
      l_hi[c] = _mm256_set1_ps(in.left[2 * C + c][x]);
    }
    int k = kb;
    for (; k + 8 <= ke; k += 8) {
      __m256 sum = zero;
      for (int c = 0; c < C; ++c) {
        const __m256 rv = _mm256_loadu_ps(r + c * width + k);
        const __m256 r_lo = _mm256_loadu_ps(r + (C + c) * width + k);
        const __m256 r_hi = _mm256_loadu_ps(r + (2 * C + c) * width + k);
        const __m256 d_lr = _mm256_max_ps(_mm256_max_ps(_mm256_sub_ps(r_lo, l[c]), _mm256_sub_ps(l[c], r_hi)), zero);
        const __m256 d_rl = _mm256_max_ps(_mm256_max_ps(_mm256_sub_ps(l_lo[c], rv), _mm256_sub_ps(rv, l_hi[c])), zero);
        sum = _mm256_add_ps(sum, _mm256_min_ps(d_rl, d_lr));
      }
      _mm256_storeu_ps(out + k, _mm256_min_ps(limit, _mm256_div_ps(sum, count)));
    }
    BtCells(in, x, r, k, ke, out);
  }
}

}  // namespace

bool BtRowAvx2(const BtRowInput& in, float* out_row) {
  if (in.channels == 1) {
    Row<1>(in, out_row);
  } else {
    Row<3>(in, out_row);
  }
  return true;
}

}  // namespace stereo::costs::bt_internal

#else

namespace stereo::costs::bt_internal {
bool BtRowAvx2(const BtRowInput&, float*) { return false; }
}  // namespace stereo::costs::bt_internal

#endif
