// The selection networks of median_blocks.h: Batcher's odd-even merge sort pruned to the
// comparators that can move a value into the median's position, applied to 8 (AVX2) or 16
// (AVX-512) pixels at once.
#include "median_blocks.h"

#include <algorithm>
#include <cstdint>

#include "stereo/base/simd_kernel.h"
#include "stereo/core/simd.h"
#ifdef STEREO_SIMD_X86
#include <immintrin.h>
#endif

STEREO_IGNORE_GCC105593_BEGIN

namespace stereo::refine::median_internal {

#ifdef STEREO_SIMD_X86
namespace {

// A selection network for the median of n <= 32 values: Batcher's odd-even merge sort of 32
// inputs, with the inputs >= n taken as +inf (so comparators touching them are no-ops and
// dropped), then pruned backwards to the comparators that can move a value into position n / 2.
// Min and max are exact, so the median equals the one nth_element picks.
struct Network {
  int size = 0;
  int8_t lo[256] = {}, hi[256] = {};
};

// The same pruned to the comparators that can move a value into position a or b (both order
// statistics of an even count's median).
constexpr Network SelectionNetwork(int n, int a, int b) {
  Network all;
  constexpr int kInputs = 32;
  for (int p = 1; p < kInputs; p <<= 1) {
    for (int k = p; k >= 1; k >>= 1) {
      for (int j = k % p; j + k < kInputs; j += 2 * k) {
        for (int i = 0; i < k && i + j + k < kInputs; ++i) {
          if ((i + j) / (2 * p) == (i + j + k) / (2 * p) && i + j + k < n) {
            all.lo[all.size] = static_cast<int8_t>(i + j);
            all.hi[all.size] = static_cast<int8_t>(i + j + k);
            ++all.size;
          }
        }
      }
    }
  }
  bool needed[kInputs] = {};
  needed[a] = needed[b] = true;
  bool keep[256] = {};
  for (int c = all.size - 1; c >= 0; --c) {
    if (needed[all.lo[c]] || needed[all.hi[c]]) {
      keep[c] = true;
      needed[all.lo[c]] = needed[all.hi[c]] = true;
    }
  }
  Network pruned;
  for (int c = 0; c < all.size; ++c) {
    if (!keep[c]) continue;
    pruned.lo[pruned.size] = all.lo[c];
    pruned.hi[pruned.size] = all.hi[c];
    ++pruned.size;
  }
  return pruned;
}

constexpr Network MedianNetwork(int n) { return SelectionNetwork(n, n / 2, n / 2); }

template <int N>
struct NetworkOf {
  static constexpr Network kNet = MedianNetwork(N);
};

// For an even count the two middle values (n / 2 - 1 and n / 2), for an odd one the middle.
template <int N>
struct MiddleNetworkOf {
  static constexpr Network kNet = SelectionNetwork(N, N % 2 == 0 ? N / 2 - 1 : N / 2, N / 2);
};

// The comparators run fully unrolled, so every index is a constant and the K * K values stay
// in registers.
template <int K>
STEREO_TARGET_AVX2 bool MedianBlock8(const cv::Mat& disparity, int x0, int y, float* out) {
  constexpr int r = K / 2, n = K * K;
  constexpr const Network& net = NetworkOf<n>::kNet;
  __m256 v[n];
  __m256 finite = _mm256_castsi256_ps(_mm256_set1_epi32(-1));
  for (int dy = 0; dy < K; ++dy) {
    const float* row = disparity.ptr<float>(y - r + dy) + x0 - r;
    for (int dx = 0; dx < K; ++dx) {
      const __m256 value = _mm256_loadu_ps(row + dx);
      v[dy * K + dx] = value;
      // value - value is 0 for finite values, NaN for NaN and +-inf.
      finite = _mm256_and_ps(finite, _mm256_cmp_ps(_mm256_sub_ps(value, value), _mm256_setzero_ps(), _CMP_EQ_OQ));
    }
  }
  if (_mm256_movemask_ps(finite) != 0xFF) return false;
#pragma GCC unroll 256
  for (int c = 0; c < net.size; ++c) {
    const __m256 a = v[net.lo[c]], b = v[net.hi[c]];
    v[net.lo[c]] = _mm256_min_ps(a, b);
    v[net.hi[c]] = _mm256_max_ps(a, b);
  }
  _mm256_storeu_ps(out, v[n / 2]);
  return true;
}

// The median of the kRows x K windows (rows y_lo .. y_lo + kRows - 1) of 16 pixels from x0, by
// the compare-exchanges of kNet (the full median network, or one pruned to the one or two middle
// positions); an even n = kRows * K takes the mean of the two middle values as the scalar path
// does ((below + mid) / 2). False where a window holds a value that is not finite.
template <int K, int kRows, const Network& kNet>
STEREO_TARGET_AVX512 bool WindowMedianAvx512(const cv::Mat& disparity, int x0, int y_lo, float* out) {
  constexpr int r = K / 2, n = kRows * K;
  __m512 v[n];
  __mmask16 finite = 0xFFFF;
  for (int dy = 0; dy < kRows; ++dy) {
    const float* row = disparity.ptr<float>(y_lo + dy) + x0 - r;
    for (int dx = 0; dx < K; ++dx) {
      const __m512 value = _mm512_loadu_ps(row + dx);
      v[dy * K + dx] = value;
      finite = _mm512_mask_cmp_ps_mask(finite, _mm512_sub_ps(value, value), _mm512_setzero_ps(), _CMP_EQ_OQ);
    }
  }
  if (finite != 0xFFFF) return false;
#pragma GCC unroll 256
  for (int c = 0; c < kNet.size; ++c) {
    const __m512 a = v[kNet.lo[c]], b = v[kNet.hi[c]];
    v[kNet.lo[c]] = _mm512_min_ps(a, b);
    v[kNet.hi[c]] = _mm512_max_ps(a, b);
  }
  const __m512 median = n % 2 == 1 ? v[n / 2] : _mm512_div_ps(_mm512_add_ps(v[n / 2 - 1], v[n / 2]), _mm512_set1_ps(2.0f));
  _mm512_storeu_ps(out, median);
  return true;
}

// A whole K x K window: the full median network.
template <int K>
STEREO_TARGET_AVX512 bool MedianBlock16(const cv::Mat& disparity, int x0, int y, float* out) {
  return WindowMedianAvx512<K, K, NetworkOf<K * K>::kNet>(disparity, x0, y - K / 2, out);
}

// A window clipped to kRows rows from y_lo (rows at the image's top or bottom): the network
// pruned to the middle.
template <int K, int kRows>
STEREO_TARGET_AVX512 bool ClippedBlockAvx512(const cv::Mat& disparity, int x0, int y_lo, float* out) {
  return WindowMedianAvx512<K, kRows, MiddleNetworkOf<kRows * K>::kNet>(disparity, x0, y_lo, out);
}

template <int K>
STEREO_TARGET_AVX512 bool BorderBlockAvx512(const cv::Mat& disparity, int x0, int y, float* out) {
  constexpr int r = K / 2;
  const int y_lo = std::max(0, y - r), rows = std::min(disparity.rows - 1, y + r) - y_lo + 1;
  switch (rows) {
    case 1: return ClippedBlockAvx512<K, 1>(disparity, x0, y_lo, out);
    case 2: return ClippedBlockAvx512<K, 2>(disparity, x0, y_lo, out);
    case 3: return ClippedBlockAvx512<K, 3>(disparity, x0, y_lo, out);
    case 4: if constexpr (K >= 5) return ClippedBlockAvx512<K, 4>(disparity, x0, y_lo, out); break;
    case 5: if constexpr (K >= 5) return ClippedBlockAvx512<K, 5>(disparity, x0, y_lo, out); break;
    default: break;
  }
  return false;
}

}  // namespace

MedianBlock PickMedianBorderBlock(int kernel) {
  if (kernel != 3 && kernel != 5) return {};
  if (ActiveSimd() == SimdLevel::kAvx512) return {kernel == 3 ? BorderBlockAvx512<3> : BorderBlockAvx512<5>, 16};
  return {};
}

MedianBlock PickMedianBlock(int kernel) {
  if (kernel != 3 && kernel != 5) return {};
  const SimdLevel level = ActiveSimd();
  if (level == SimdLevel::kAvx512) return {kernel == 3 ? MedianBlock16<3> : MedianBlock16<5>, 16};
  if (level == SimdLevel::kAvx2) return {kernel == 3 ? MedianBlock8<3> : MedianBlock8<5>, 8};
  return {};
}

#else

MedianBlock PickMedianBlock(int) { return {}; }
MedianBlock PickMedianBorderBlock(int) { return {}; }

#endif  // STEREO_SIMD_X86

}  // namespace stereo::refine::median_internal

STEREO_IGNORE_GCC105593_END
