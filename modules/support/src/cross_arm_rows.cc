// The AVX2 (8 lanes) and AVX-512 (16 lanes, mask registers) row kernels of the cross arms
// (cross_arm_rows.h), compiled with function target attributes so that a portable build carries
// them and picks one at run time.
#include "cross_arm_rows.h"

#include <algorithm>
#include <cmath>

#include "stereo/base/parallel.h"

#include "stereo/base/simd_kernel.h"
#include "stereo/core/simd.h"
#ifdef STEREO_SIMD_X86
#include <immintrin.h>
#endif

STEREO_IGNORE_GCC105593_BEGIN

namespace stereo::support::arms_internal {

PaddedPlanes::PaddedPlanes(const cv::Mat& pixels, std::vector<float>* storage)
    : width(pixels.cols), height(pixels.rows), channels(pixels.channels()), stride(pixels.cols + 2 * kPad),
      data(*storage) {
  // Resized, not refilled: the pads only feed dead lanes, so whatever they hold is never used.
  data.resize(static_cast<size_t>(channels + 2) * height * stride);
  float* base = data.data();
  auto row = [&](int c, int y) { return base + (static_cast<size_t>(c) * height + y) * stride + kPad; };
  ParallelFor(0, height, 16, [&](int y0, int y1) {
    for (int y = y0; y < y1; ++y) {
      const float* src = pixels.ptr<float>(y);
      for (int c = 0; c < channels; ++c) {
        float* dst = row(c, y);
        for (int x = 0; x < width; ++x) dst[x] = src[x * channels + c];
      }
    }
  });
  // Dc of a pixel pair, as ColourDistance (cross_arms.cc) computes it.
  auto distance = [&](int ya, int xa, int yb, int xb) {
    float d = std::fabs(row(0, ya)[xa] - row(0, yb)[xb]);
    for (int c = 1; c < channels; ++c) {
      const float e = std::fabs(row(c, ya)[xa] - row(c, yb)[xb]);
      d = d < e ? e : d;
    }
    return d;
  };
  ParallelFor(0, height, 16, [&](int y0, int y1) {
    for (int y = y0; y < y1; ++y) {
      float* horizontal = row(channels, y);
      for (int x = 0; x + 1 < width; ++x) horizontal[x] = distance(y, x, y, x + 1);
      if (y + 1 < height) {
        float* vertical = row(channels + 1, y);
        for (int x = 0; x < width; ++x) vertical[x] = distance(y, x, y + 1, x);
      }
    }
  });
}

#ifdef STEREO_SIMD_X86
namespace {

// The distances of the pairs that step k of an arm from (x0, y) in direction (dx, dy) crosses,
// lane i at column x0 + i: the pair (q - step, q) with q = (x0 + i + dx * k, y + dy * k).
inline const float* PairDistances(const PaddedPlanes& planes, int x0, int y, int dx, int dy, int k) {
  if (dx != 0) return planes.Horizontal(y) + x0 + dx * k - (dx > 0 ? 1 : 0);
  return planes.Vertical(y + dy * k - (dy > 0 ? 1 : 0)) + x0;
}

// The colour threshold of step k: tau1, and beyond l2 also tau2 (d < tau1 and d < tau2 is
// d < min(tau1, tau2) for every d, NaN included: both thresholds are numbers).
inline float StepThreshold(const CrossArmOptions& o, int k) {
  return k > o.l2 ? std::min(o.tau1, o.tau2) : o.tau1;
}

// Arms of the 8 pixels (x0..x0+7, y) in direction (dx, dy): the rules of cross_arms.h lane by
// lane. `limit` holds each lane's bound (image border and l1).
template <int C>
STEREO_TARGET_AVX2 inline __m128i ArmLengths8(const PaddedPlanes& planes, int x0, int y, int dx, int dy,
                                              __m256i limit, const CrossArmOptions& o) {
  const __m256 tau1 = _mm256_set1_ps(o.tau1);
  const __m256 sign = _mm256_set1_ps(-0.0f);
  __m256 p[C];
  for (int c = 0; c < C; ++c) p[c] = _mm256_loadu_ps(planes.Row(c, y) + x0);
  __m256i length = _mm256_setzero_si256();
  __m256i alive = _mm256_cmpgt_epi32(limit, _mm256_setzero_si256());
  int max_limit = 0;
  {
    alignas(32) int32_t lim[8];
    _mm256_store_si256(reinterpret_cast<__m256i*>(lim), limit);
    for (int i = 0; i < 8; ++i) max_limit = std::max(max_limit, lim[i]);
  }
  for (int k = 1; k <= max_limit && !_mm256_testz_si256(alive, alive); ++k) {
    const int qy = y + dy * k, qx = x0 + dx * k;
    // Max over channels as the scalar ColourDistance does it: d = |c0|, then d = (d < x) ? x : d,
    // which is _mm256_max_ps(x, d) (it keeps a NaN of channel 0 and drops later ones, like
    // std::max).
    __m256 dp = _mm256_setzero_ps();
    for (int c = 0; c < C; ++c) {
      const __m256 ep = _mm256_andnot_ps(sign, _mm256_sub_ps(p[c], _mm256_loadu_ps(planes.Row(c, qy) + qx)));
      dp = c == 0 ? ep : _mm256_max_ps(ep, dp);
    }
    const __m256 dq = _mm256_loadu_ps(PairDistances(planes, x0, y, dx, dy, k));
    const __m256 ok = _mm256_and_ps(_mm256_cmp_ps(dp, _mm256_set1_ps(StepThreshold(o, k)), _CMP_LT_OQ),
                                    _mm256_cmp_ps(dq, tau1, _CMP_LT_OQ));
    const __m256i in_range = _mm256_cmpgt_epi32(_mm256_add_epi32(limit, _mm256_set1_epi32(1)),
                                                _mm256_set1_epi32(k));
    alive = _mm256_and_si256(alive, _mm256_and_si256(_mm256_castps_si256(ok), in_range));
    length = _mm256_blendv_epi8(length, _mm256_set1_epi32(k), alive);
  }
  // 8 x int32 -> 8 x int16 (values <= l1 <= 1000).
  return _mm_packs_epi32(_mm256_castsi256_si128(length), _mm256_extracti128_si256(length, 1));
}

template <int C>
STEREO_TARGET_AVX2 void ArmRow8(const PaddedPlanes& planes, int y, const CrossArmOptions& o, int16_t* left,
                                int16_t* right, int16_t* up, int16_t* down) {
  const int width = planes.width, height = planes.height;
  const __m256i lane = _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7);
  const __m256i l1 = _mm256_set1_epi32(o.l1);
  const __m256i up_limit = _mm256_set1_epi32(std::min(o.l1, y));
  const __m256i down_limit = _mm256_set1_epi32(std::min(o.l1, height - 1 - y));
  for (int xb = 0; xb < width; xb += 8) {
    const int x0 = std::min(xb, width - 8);  // the last block overlaps the previous one
    const __m256i x = _mm256_add_epi32(_mm256_set1_epi32(x0), lane);
    const __m256i to_right = _mm256_sub_epi32(_mm256_set1_epi32(width - 1), x);
    // (Plain intrinsic calls, no helper lambda: a lambda has no target attribute, so a portable
    // build could not inline the intrinsics into it.)
    _mm_storeu_si128(reinterpret_cast<__m128i*>(left + x0),
                     ArmLengths8<C>(planes, x0, y, -1, 0, _mm256_min_epi32(l1, x), o));
    _mm_storeu_si128(reinterpret_cast<__m128i*>(right + x0),
                     ArmLengths8<C>(planes, x0, y, 1, 0, _mm256_min_epi32(l1, to_right), o));
    _mm_storeu_si128(reinterpret_cast<__m128i*>(up + x0), ArmLengths8<C>(planes, x0, y, 0, -1, up_limit, o));
    _mm_storeu_si128(reinterpret_cast<__m128i*>(down + x0), ArmLengths8<C>(planes, x0, y, 0, 1, down_limit, o));
  }
}

// The 16-lane form of ArmLengths8: the same rules, lanes alive in a mask register.
template <int C>
STEREO_TARGET_AVX512 inline __m256i ArmLengths16(const PaddedPlanes& planes, int x0, int y, int dx, int dy,
                                                 __m512i limit, int max_limit, const CrossArmOptions& o) {
  const __m512 tau1 = _mm512_set1_ps(o.tau1);
  const __m512 sign = _mm512_set1_ps(-0.0f);
  __m512 p[C];
  for (int c = 0; c < C; ++c) p[c] = _mm512_loadu_ps(planes.Row(c, y) + x0);
  __m512i length = _mm512_setzero_si512();
  __mmask16 alive = _mm512_cmpgt_epi32_mask(limit, _mm512_setzero_si512());
  for (int k = 1; k <= max_limit && alive != 0; ++k) {
    const int qy = y + dy * k, qx = x0 + dx * k;
    __m512 dp = _mm512_setzero_ps();
    for (int c = 0; c < C; ++c) {
      const __m512 ep = _mm512_andnot_ps(sign, _mm512_sub_ps(p[c], _mm512_loadu_ps(planes.Row(c, qy) + qx)));
      dp = c == 0 ? ep : _mm512_max_ps(ep, dp);  // as in ArmLengths8
    }
    const __m512 dq = _mm512_loadu_ps(PairDistances(planes, x0, y, dx, dy, k));
    // The step's tests are independent of `alive`, which takes them in one AND: the only
    // dependency carried from step to step (masked compares in a chain cost their latency
    // several times per step).
    const __m512i vk = _mm512_set1_epi32(k);
    const __mmask16 ok = _mm512_cmp_ps_mask(dp, _mm512_set1_ps(StepThreshold(o, k)), _CMP_LT_OQ) &
                         _mm512_cmp_ps_mask(dq, tau1, _CMP_LT_OQ) & _mm512_cmpge_epi32_mask(limit, vk);
    alive &= ok;
    length = _mm512_mask_mov_epi32(length, alive, vk);
  }
  return _mm512_cvtepi32_epi16(length);  // values <= l1 <= 1000
}

template <int C>
STEREO_TARGET_AVX512 void ArmRow16(const PaddedPlanes& planes, int y, const CrossArmOptions& o, int16_t* left,
                                   int16_t* right, int16_t* up, int16_t* down) {
  const int width = planes.width, height = planes.height;
  const __m512i lane = _mm512_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15);
  const __m512i l1 = _mm512_set1_epi32(o.l1);
  const int up_limit = std::min(o.l1, y), down_limit = std::min(o.l1, height - 1 - y);
  for (int xb = 0; xb < width; xb += 16) {
    const int x0 = std::min(xb, width - 16);  // the last block overlaps the previous one
    const __m512i x = _mm512_add_epi32(_mm512_set1_epi32(x0), lane);
    const __m512i to_right = _mm512_sub_epi32(_mm512_set1_epi32(width - 1), x);
    // The lanes' largest horizontal limits: lane 15's left and lane 0's right.
    const int left_max = std::min(o.l1, x0 + 15), right_max = std::min(o.l1, width - 1 - x0);
    _mm256_storeu_si256(reinterpret_cast<__m256i*>(left + x0),
                        ArmLengths16<C>(planes, x0, y, -1, 0, _mm512_min_epi32(l1, x), left_max, o));
    _mm256_storeu_si256(reinterpret_cast<__m256i*>(right + x0),
                        ArmLengths16<C>(planes, x0, y, 1, 0, _mm512_min_epi32(l1, to_right), right_max, o));
    _mm256_storeu_si256(reinterpret_cast<__m256i*>(up + x0),
                        ArmLengths16<C>(planes, x0, y, 0, -1, _mm512_set1_epi32(up_limit), up_limit, o));
    _mm256_storeu_si256(reinterpret_cast<__m256i*>(down + x0),
                        ArmLengths16<C>(planes, x0, y, 0, 1, _mm512_set1_epi32(down_limit), down_limit, o));
  }
}

}  // namespace

ArmRowFn ArmRowAvx2(int channels) {
  switch (channels) {
    case 1: return ArmRow8<1>;
    case 2: return ArmRow8<2>;
    case 3: return ArmRow8<3>;
    default: return nullptr;
  }
}

ArmRowFn ArmRowAvx512(int channels) {
  switch (channels) {
    case 1: return ArmRow16<1>;
    case 2: return ArmRow16<2>;
    case 3: return ArmRow16<3>;
    default: return nullptr;
  }
}

#else

ArmRowFn ArmRowAvx2(int) { return nullptr; }
ArmRowFn ArmRowAvx512(int) { return nullptr; }

#endif  // STEREO_SIMD_X86

}  // namespace stereo::support::arms_internal

STEREO_IGNORE_GCC105593_END
