// The 8-bit form of the cross arms (cross_arm_rows.h, BytePlanes): planes of whole-number
// images as bytes and an AVX-512 row kernel with 64 pixels per vector and the float kernels'
// rules (ArmLengths16 in cross_arm_rows.cc), so the same lengths.
#include <algorithm>
#include <cstdint>
#include <cstdlib>
#include <vector>

#include "cross_arm_rows.h"
#include "stereo/base/parallel.h"
#include "stereo/base/simd_kernel.h"
#include "stereo/core/simd.h"

#ifdef STEREO_SIMD_X86
#include <immintrin.h>

STEREO_IGNORE_GCC105593_BEGIN
#endif

namespace stereo::support::arms_internal {

int Bound(float tau) {
  int n = 0;
  while (n < 256 && static_cast<float>(n) < tau) ++n;
  return n;
}

#ifdef STEREO_SIMD_X86
namespace {

// Lanes i with d_i < bound (bound in 0..256).
STEREO_TARGET_AVX512 inline __mmask64 Below(__m512i d, int bound) {
  if (bound >= 256) return ~__mmask64{0};
  return _mm512_cmplt_epu8_mask(d, _mm512_set1_epi8(static_cast<char>(bound)));
}

// |a - b| per byte.
STEREO_TARGET_AVX512 inline __m512i AbsDiff(__m512i a, __m512i b) {
  return _mm512_sub_epi8(_mm512_max_epu8(a, b), _mm512_min_epu8(a, b));
}

// 16 floats to 16 bytes; *whole stays true while each lane of `lanes` is an integer in [0, 255]
// (ordered compares: false for NaN).
STEREO_TARGET_AVX512 inline __m128i ToBytes(__m512 v, __mmask16 lanes, bool* whole) {
  const __m512i i = _mm512_cvttps_epi32(v);
  const __mmask16 ok = _mm512_cmp_ps_mask(v, _mm512_setzero_ps(), _CMP_GE_OQ) &
                       _mm512_cmp_ps_mask(v, _mm512_set1_ps(255.0f), _CMP_LE_OQ) &
                       _mm512_cmp_ps_mask(_mm512_cvtepi32_ps(i), v, _CMP_EQ_OQ);
  *whole &= (ok & lanes) == lanes;
  return _mm512_cvtepi32_epi8(_mm512_maskz_mov_epi32(ok, i));
}

// One image row into the channel planes (de-interleaved 16 pixels at a time); false when some
// value is not an integer in [0, 255].
template <int C>
STEREO_TARGET_AVX512 bool RowToBytes(const float* src, int width, uint8_t* const* dst) {
  bool whole = true;
  // Lane i of channel c is element 3i + c of the 48 loaded floats (C = 3): two permutes across
  // the three registers. For C < 3 the plain loads below.
  __m512i from_ab[3], from_tc[3];
  if (C == 3) {
    alignas(64) int32_t ab[16], tc[16];
    for (int c = 0; c < 3; ++c) {
      for (int i = 0; i < 16; ++i) {
        const int e = 3 * i + c;
        ab[i] = e < 32 ? e : 0;
        tc[i] = e < 32 ? i : 16 + (e - 32);
      }
      from_ab[c] = _mm512_load_si512(ab);
      from_tc[c] = _mm512_load_si512(tc);
    }
  }
  for (int x = 0; x < width; x += 16) {
    const int n = std::min(16, width - x);
    const __mmask16 lanes = simd::FirstLanes16(n);
    if (C == 3) {
      const float* p = src + 3 * x;
      const int values = 3 * n;
      const __m512 a = _mm512_maskz_loadu_ps(simd::FirstLanes16(values), p);
      const __m512 b = _mm512_maskz_loadu_ps(simd::FirstLanes16(std::max(0, values - 16)), p + 16);
      const __m512 c = _mm512_maskz_loadu_ps(simd::FirstLanes16(std::max(0, values - 32)), p + 32);
      for (int ch = 0; ch < 3; ++ch) {
        const __m512 t = _mm512_permutex2var_ps(a, from_ab[ch], b);
        const __m512 v = _mm512_permutex2var_ps(t, from_tc[ch], c);
        _mm_mask_storeu_epi8(dst[ch] + x, lanes, ToBytes(v, lanes, &whole));
      }
    } else {
      for (int ch = 0; ch < C; ++ch) {
        // C == 2 interleaves too: handled lane by lane (rare).
        __m512 v;
        if (C == 1) {
          v = _mm512_maskz_loadu_ps(lanes, src + x);
        } else {
          alignas(64) float tmp[16] = {};
          for (int i = 0; i < n; ++i) tmp[i] = src[(x + i) * C + ch];
          v = _mm512_load_ps(tmp);
        }
        _mm_mask_storeu_epi8(dst[ch] + x, lanes, ToBytes(v, lanes, &whole));
      }
    }
  }
  return whole;
}

// Largest channel difference of 64 pixel pairs (a's planes against b's, each C rows).
template <int C>
STEREO_TARGET_AVX512 inline __m512i PairDistance64(const uint8_t* const* a, const uint8_t* const* b, int x) {
  __m512i d = AbsDiff(_mm512_loadu_si512(a[0] + x), _mm512_loadu_si512(b[0] + x));
  for (int c = 1; c < C; ++c) d = _mm512_max_epu8(d, AbsDiff(_mm512_loadu_si512(a[c] + x), _mm512_loadu_si512(b[c] + x)));
  return d;
}

// Row y's neighbour distances (loads and stores past the last column stay in the rows'
// padding; those entries are never read by a live lane).
template <int C>
STEREO_TARGET_AVX512 void RowDistances(const BytePlanes& planes, uint8_t* base, int y) {
  const int width = planes.width, height = planes.height;
  auto row = [&](int c, int yy) {
    return base + (static_cast<size_t>(c) * height + yy) * planes.stride + BytePlanes::kPad;
  };
  const uint8_t* here[C];
  const uint8_t* right[C];
  const uint8_t* below[C];
  for (int c = 0; c < C; ++c) {
    here[c] = row(c, y);
    right[c] = here[c] + 1;
    below[c] = y + 1 < height ? row(c, y + 1) : here[c];
  }
  uint8_t* horizontal = row(C, y);
  uint8_t* vertical = row(C + 1, y);
  for (int x = 0; x < width; x += 64) {
    _mm512_storeu_si512(horizontal + x, PairDistance64<C>(here, right, x));
    if (y + 1 < height) _mm512_storeu_si512(vertical + x, PairDistance64<C>(here, below, x));
  }
}

template <int C>
STEREO_TARGET_AVX512 bool BuildPlanes(const cv::Mat& pixels, BytePlanes* planes) {
  const int width = planes->width, height = planes->height;
  uint8_t* base = planes->data.data();
  const int stride = planes->stride;
  auto row = [&](int c, int y) { return base + (static_cast<size_t>(c) * height + y) * stride + BytePlanes::kPad; };
  std::vector<char> whole(height, 1);  // per row: every value an integer in [0, 255]
  ParallelFor(0, height, 16, [&](int y0, int y1) {
    for (int y = y0; y < y1; ++y) {
      uint8_t* dst[C];
      for (int c = 0; c < C; ++c) dst[c] = row(c, y);
      whole[y] = RowToBytes<C>(pixels.ptr<float>(y), width, dst);
    }
  });
  if (!std::all_of(whole.begin(), whole.end(), [](char c) { return c != 0; })) return false;
  // Neighbour distances, 64 at a time (in a function of its own: a lambda carries no target
  // attribute, so it may not hold the intrinsics).
  ParallelFor(0, height, 16, [&](int y0, int y1) {
    for (int y = y0; y < y1; ++y) RowDistances<C>(*planes, base, y);
  });
  return true;
}

// Arms of the 64 pixels (x0..x0+63, y) in direction (dx, dy) into out[x0..x0+63]: the rules of
// cross_arms.h lane by lane. A lane lives while its limit (border and l1) is >= k: for left
// arms lanes i >= k - x0, for right arms lanes i < width - x0 - k, vertical arms all lanes up
// to max_limit.
template <int C>
STEREO_TARGET_AVX512 inline void ArmLengths64(const BytePlanes& planes, int x0, int y, int dx, int dy, int max_limit,
                                              const CrossArmOptions& o, int bound1, int bound2, int16_t* out) {
  __m512i p[C];
  for (int c = 0; c < C; ++c) p[c] = _mm512_loadu_si512(planes.Row(c, y) + x0);
  __m512i length_lo = _mm512_setzero_si512(), length_hi = _mm512_setzero_si512();  // lanes 0-31, 32-63
  __mmask64 alive = ~__mmask64{0};
  for (int k = 1; k <= max_limit && alive != 0; ++k) {
    const int qy = y + dy * k, qx = x0 + dx * k;
    __m512i dp = AbsDiff(p[0], _mm512_loadu_si512(planes.Row(0, qy) + qx));
    for (int c = 1; c < C; ++c) dp = _mm512_max_epu8(dp, AbsDiff(p[c], _mm512_loadu_si512(planes.Row(c, qy) + qx)));
    // The pair (q - step, q): as PairDistances in cross_arm_rows.cc.
    const uint8_t* pair = dx != 0 ? planes.Horizontal(y) + x0 + dx * k - (dx > 0 ? 1 : 0)
                                  : planes.Vertical(y + dy * k - (dy > 0 ? 1 : 0)) + x0;
    const __m512i dq = _mm512_loadu_si512(pair);
    __mmask64 in_range = ~__mmask64{0};
    if (dx < 0 && k > x0) in_range = ~__mmask64{0} << (k - x0);  // k - x0 <= 63 (max_limit)
    if (dx > 0) {
      const int n = planes.width - x0 - k;  // lanes i < n
      in_range = n >= 64 ? ~__mmask64{0} : (n <= 0 ? __mmask64{0} : (~__mmask64{0} >> (64 - n)));
    }
    alive &= Below(dp, k > o.l2 ? bound2 : bound1) & Below(dq, bound1) & in_range;
    const __m512i vk = _mm512_set1_epi16(static_cast<short>(k));
    length_lo = _mm512_mask_mov_epi16(length_lo, static_cast<__mmask32>(alive), vk);
    length_hi = _mm512_mask_mov_epi16(length_hi, static_cast<__mmask32>(alive >> 32), vk);
  }
  _mm512_storeu_si512(out + x0, length_lo);
  _mm512_storeu_si512(out + x0 + 32, length_hi);
}

template <int C>
STEREO_TARGET_AVX512 void ArmRow64(const BytePlanes& planes, int y, const CrossArmOptions& o, int16_t* left,
                                   int16_t* right, int16_t* up, int16_t* down) {
  const int width = planes.width, height = planes.height;
  // Beyond l2 both thresholds apply: d < tau1 and d < tau2 is d < min(tau1, tau2).
  const int bound1 = Bound(o.tau1), bound2 = Bound(std::min(o.tau1, o.tau2));
  const int up_limit = std::min(o.l1, y), down_limit = std::min(o.l1, height - 1 - y);
  for (int xb = 0; xb < width; xb += 64) {
    const int x0 = std::min(xb, width - 64);  // the last block overlaps the previous one
    // The lanes' largest horizontal limits: lane 63's left and lane 0's right.
    ArmLengths64<C>(planes, x0, y, -1, 0, std::min(o.l1, x0 + 63), o, bound1, bound2, left);
    ArmLengths64<C>(planes, x0, y, 1, 0, std::min(o.l1, width - 1 - x0), o, bound1, bound2, right);
    ArmLengths64<C>(planes, x0, y, 0, -1, up_limit, o, bound1, bound2, up);
    ArmLengths64<C>(planes, x0, y, 0, 1, down_limit, o, bound1, bound2, down);
  }
}

}  // namespace

bool BuildBytePlanesAvx512(const cv::Mat& pixels, BytePlanes* planes) {
  planes->width = pixels.cols;
  planes->height = pixels.rows;
  planes->channels = pixels.channels();
  planes->stride = pixels.cols + 2 * BytePlanes::kPad;
  // Resized, not refilled: the pads only feed dead lanes, so whatever they hold is never used.
  planes->data.resize(static_cast<size_t>(planes->channels + 2) * planes->height * planes->stride);
  switch (planes->channels) {
    case 1: return BuildPlanes<1>(pixels, planes);
    case 2: return BuildPlanes<2>(pixels, planes);
    case 3: return BuildPlanes<3>(pixels, planes);
    default: return false;
  }
}

ByteArmRowFn ArmRowBytesAvx512(int channels) {
  switch (channels) {
    case 1: return ArmRow64<1>;
    case 2: return ArmRow64<2>;
    case 3: return ArmRow64<3>;
    default: return nullptr;
  }
}

#else

bool BuildBytePlanesAvx512(const cv::Mat&, BytePlanes*) { return false; }
ByteArmRowFn ArmRowBytesAvx512(int) { return nullptr; }

#endif  // STEREO_SIMD_X86

}  // namespace stereo::support::arms_internal

#ifdef STEREO_SIMD_X86
STEREO_IGNORE_GCC105593_END
#endif
