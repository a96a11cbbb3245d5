// The 8-bit form of the cross arms on AVX2 (cross_arm_rows.h, BytePlanes): 32 pixels per
// vector where the float kernel (ArmRow8) takes 8, with the rules of the AVX-512 byte kernel
// (cross_arm_bytes.cc) lane by lane, so the same lengths. The planes are built by plain loops:
// that is O(W H C) against the arms' O(W H l1).
#include <algorithm>
#include <cstdint>
#include <cstdlib>
#include <vector>

#include "cross_arm_rows.h"
#include "stereo/base/parallel.h"
#include "stereo/core/simd.h"

#ifdef STEREO_SIMD_X86
#include <immintrin.h>

namespace stereo::support::arms_internal {
namespace {

// Whether v is an integer in [0, 255] (false for NaN), as ToBytes of the AVX-512 form decides.
inline bool WholeByte(float v) { return v >= 0.0f && v <= 255.0f && static_cast<float>(static_cast<int>(v)) == v; }

// Row y's colour planes; false when some value is not a whole byte.
bool RowToBytes(const float* src, int width, int channels, uint8_t* const* dst) {
  for (int x = 0; x < width; ++x) {
    for (int c = 0; c < channels; ++c) {
      const float v = src[x * channels + c];
      if (!WholeByte(v)) return false;
      dst[c][x] = static_cast<uint8_t>(v);
    }
  }
  return true;
}

// Largest channel difference of the pixel pair (channel 0 first, then the others).
inline uint8_t PairDistance(const BytePlanes& p, int x0, int y0, int x1, int y1) {
  int d = 0;
  for (int c = 0; c < p.channels; ++c) d = std::max(d, std::abs(p.Row(c, y0)[x0] - p.Row(c, y1)[x1]));
  return static_cast<uint8_t>(d);
}

STEREO_TARGET_AVX2 inline __m256i Load32(const uint8_t* p) {
  return _mm256_loadu_si256(reinterpret_cast<const __m256i*>(p));
}

// Lanes i with d_i < bound (bound in 0..256), as byte masks: d < bound is d <= bound - 1.
STEREO_TARGET_AVX2 inline __m256i Below(__m256i d, int bound) {
  if (bound >= 256) return _mm256_set1_epi8(-1);
  if (bound <= 0) return _mm256_setzero_si256();
  const __m256i top = _mm256_set1_epi8(static_cast<char>(bound - 1));
  return _mm256_cmpeq_epi8(_mm256_max_epu8(d, top), top);
}

STEREO_TARGET_AVX2 inline __m256i AbsDiff(__m256i a, __m256i b) {
  return _mm256_sub_epi8(_mm256_max_epu8(a, b), _mm256_min_epu8(a, b));
}

// Arms of the 32 pixels (x0..x0+31, y) in direction (dx, dy) into out[x0..x0+31]: ArmLengths64
// of the AVX-512 form with 32 lanes.
template <int C>
STEREO_TARGET_AVX2 inline void ArmLengths32(const BytePlanes& planes, int x0, int y, int dx, int dy, int max_limit,
                                            const CrossArmOptions& o, int bound1, int bound2, int16_t* out) {
  const __m256i lane = _mm256_setr_epi8(0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16, 17, 18, 19, 20,
                                        21, 22, 23, 24, 25, 26, 27, 28, 29, 30, 31);
  __m256i p[C];
  for (int c = 0; c < C; ++c) p[c] = Load32(planes.Row(c, y) + x0);
  __m256i length_lo = _mm256_setzero_si256(), length_hi = _mm256_setzero_si256();  // lanes 0-15, 16-31
  __m256i alive = _mm256_set1_epi8(-1);
  for (int k = 1; k <= max_limit; ++k) {
    const int qy = y + dy * k, qx = x0 + dx * k;
    __m256i dp = AbsDiff(p[0], Load32(planes.Row(0, qy) + qx));
    for (int c = 1; c < C; ++c) dp = _mm256_max_epu8(dp, AbsDiff(p[c], Load32(planes.Row(c, qy) + qx)));
    // The pair (q - step, q): as PairDistances in cross_arm_rows.cc.
    const uint8_t* pair = dx != 0 ? planes.Horizontal(y) + x0 + dx * k - (dx > 0 ? 1 : 0)
                                  : planes.Vertical(y + dy * k - (dy > 0 ? 1 : 0)) + x0;
    __m256i live = _mm256_and_si256(Below(dp, k > o.l2 ? bound2 : bound1), Below(Load32(pair), bound1));
    if (dx < 0 && k > x0) {  // lanes i >= k - x0 (<= 31: max_limit)
      live = _mm256_and_si256(live, _mm256_cmpgt_epi8(lane, _mm256_set1_epi8(static_cast<char>(k - x0 - 1))));
    }
    if (dx > 0) {  // lanes i < width - x0 - k
      const int n = std::clamp(planes.width - x0 - k, 0, 32);
      live = _mm256_and_si256(live, _mm256_cmpgt_epi8(_mm256_set1_epi8(static_cast<char>(n)), lane));
    }
    alive = _mm256_and_si256(alive, live);
    if (_mm256_testz_si256(alive, alive)) break;
    const __m256i vk = _mm256_set1_epi16(static_cast<short>(k));
    length_lo = _mm256_blendv_epi8(length_lo, vk, _mm256_cvtepi8_epi16(_mm256_castsi256_si128(alive)));
    length_hi = _mm256_blendv_epi8(length_hi, vk, _mm256_cvtepi8_epi16(_mm256_extracti128_si256(alive, 1)));
  }
  _mm256_storeu_si256(reinterpret_cast<__m256i*>(out + x0), length_lo);
  _mm256_storeu_si256(reinterpret_cast<__m256i*>(out + x0 + 16), length_hi);
}

template <int C>
STEREO_TARGET_AVX2 void ArmRow32(const BytePlanes& planes, int y, const CrossArmOptions& o, int16_t* left,
                                 int16_t* right, int16_t* up, int16_t* down) {
  const int width = planes.width, height = planes.height;
  // Beyond l2 both thresholds apply: d < tau1 and d < tau2 is d < min(tau1, tau2).
  const int bound1 = Bound(o.tau1), bound2 = Bound(std::min(o.tau1, o.tau2));
  const int up_limit = std::min(o.l1, y), down_limit = std::min(o.l1, height - 1 - y);
  for (int xb = 0; xb < width; xb += 32) {
    const int x0 = std::min(xb, width - 32);  // the last block overlaps the previous one
    // The lanes' largest horizontal limits: lane 31's left and lane 0's right.
    ArmLengths32<C>(planes, x0, y, -1, 0, std::min(o.l1, x0 + 31), o, bound1, bound2, left);
    ArmLengths32<C>(planes, x0, y, 1, 0, std::min(o.l1, width - 1 - x0), o, bound1, bound2, right);
    ArmLengths32<C>(planes, x0, y, 0, -1, up_limit, o, bound1, bound2, up);
    ArmLengths32<C>(planes, x0, y, 0, 1, down_limit, o, bound1, bound2, down);
  }
}

}  // namespace

bool BuildBytePlanesAvx2(const cv::Mat& pixels, BytePlanes* planes) {
  const int width = pixels.cols, height = pixels.rows, channels = pixels.channels();
  if (channels > kMaxSimdChannels) return false;
  planes->width = width;
  planes->height = height;
  planes->channels = channels;
  planes->stride = width + 2 * BytePlanes::kPad;
  // Resized, not refilled: the pads only feed dead lanes, so whatever they hold is never used.
  planes->data.resize(static_cast<size_t>(channels + 2) * height * planes->stride);
  auto row = [&](int c, int y) { return const_cast<uint8_t*>(planes->Row(c, y)); };
  std::vector<char> whole(height, 1);
  ParallelFor(0, height, 16, [&](int y0, int y1) {
    for (int y = y0; y < y1; ++y) {
      uint8_t* dst[kMaxSimdChannels];
      for (int c = 0; c < channels; ++c) dst[c] = row(c, y);
      whole[y] = RowToBytes(pixels.ptr<float>(y), width, channels, dst);
    }
  });
  if (!std::all_of(whole.begin(), whole.end(), [](char c) { return c != 0; })) return false;
  // The neighbour distances (entries past the last column or row are never read).
  ParallelFor(0, height, 16, [&](int y0, int y1) {
    for (int y = y0; y < y1; ++y) {
      uint8_t* horizontal = row(channels, y);
      uint8_t* vertical = row(channels + 1, y);
      for (int x = 0; x + 1 < width; ++x) horizontal[x] = PairDistance(*planes, x, y, x + 1, y);
      if (y + 1 < height) {
        for (int x = 0; x < width; ++x) vertical[x] = PairDistance(*planes, x, y, x, y + 1);
      }
    }
  });
  return true;
}

ByteArmRowFn ArmRowBytesAvx2(int channels) {
  switch (channels) {
    case 1: return ArmRow32<1>;
    case 2: return ArmRow32<2>;
    case 3: return ArmRow32<3>;
    default: return nullptr;
  }
}

}  // namespace stereo::support::arms_internal

#else

namespace stereo::support::arms_internal {
bool BuildBytePlanesAvx2(const cv::Mat&, BytePlanes*) { return false; }
ByteArmRowFn ArmRowBytesAvx2(int) { return nullptr; }
}  // namespace stereo::support::arms_internal

#endif
