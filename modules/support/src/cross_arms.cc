#include "stereo/support/cross_arms.h"

#if defined(__AVX2__)
#include <immintrin.h>
#endif

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <vector>

#include "stereo/base/error.h"
#include "stereo/core/options.h"
#include "stereo/base/parallel.h"

namespace stereo::support {

bool CrossArmOptions::IsValid(std::string* error) const {
  if (l1 < 1 || l1 > 1000) {
    *error = "l1 (maximum arm length) must be in 1..1000, got " + std::to_string(l1);
    return false;
  }
  if (l2 < 0 || l2 > l1) {
    *error = "l2 must be in 0..l1 (" + std::to_string(l1) + "), got " + std::to_string(l2);
    return false;
  }
  if (!(tau1 > 0.0f) || !(tau2 > 0.0f)) {
    *error = "tau1 and tau2 must be > 0, got tau1=" + std::to_string(tau1) +
             " tau2=" + std::to_string(tau2);
    return false;
  }
  return true;
}

namespace {

// Max channel difference between pixels a and b (pointers to `channels` floats).
inline float ColourDistance(const float* a, const float* b, int channels) {
  float d = std::fabs(a[0] - b[0]);
  for (int c = 1; c < channels; ++c) d = std::max(d, std::fabs(a[c] - b[c]));
  return d;
}

// Length of the arm starting at `p` and stepping by `step` floats, at most `limit` steps.
inline int ArmLength(const float* p, std::ptrdiff_t step, int limit, int channels,
                     const CrossArmOptions& o) {
  int length = 0;
  const float* prev = p;
  for (int k = 1; k <= limit; ++k) {
    const float* q = p + step * k;
    const float dp = ColourDistance(p, q, channels);
    if (!(dp < o.tau1) || !(ColourDistance(q, prev, channels) < o.tau1)) break;
    if (k > o.l2 && !(dp < o.tau2)) break;
    length = k;
    prev = q;
  }
  return length;
}

// Channel planes of a row-major image, each row padded by 8 floats on both sides so that the
// 8-wide loads of horizontal arms never leave the buffer (a block's steps stop at its lanes'
// largest limit, so loads reach at most 7 pixels beyond the image; those lanes are dead).
// The planes live in `storage`, which a caller keeps between calls: a fresh buffer of that size
// costs page faults on first touch (several MB per colour image).
struct PaddedPlanes {
  int width = 0, height = 0, channels = 0, pad = 0, stride = 0;
  std::vector<float>& data;  // [(c * height + y) * stride + pad + x]
  PaddedPlanes(const cv::Mat& pixels, std::vector<float>* storage)
      : width(pixels.cols), height(pixels.rows), channels(pixels.channels()), pad(8),
        stride(pixels.cols + 16), data(*storage) {
    data.assign(static_cast<size_t>(channels) * height * stride, 0.0f);
    for (int y = 0; y < height; ++y) {
      const float* row = pixels.ptr<float>(y);
      for (int c = 0; c < channels; ++c) {
        float* dst = Row(c, y);
        for (int x = 0; x < width; ++x) dst[x] = row[x * channels + c];
      }
    }
  }
  float* Row(int c, int y) { return &data[(static_cast<size_t>(c) * height + y) * stride + pad]; }
  const float* Row(int c, int y) const {
    return &data[(static_cast<size_t>(c) * height + y) * stride + pad];
  }
};

#if defined(__AVX2__)
constexpr int kMaxChannels = 3;

// Arms of the 8 pixels (x0..x0+7, y) in direction (dx, dy): the same rules as ArmLength, lane by
// lane. `limit` holds each lane's bound (image border and l1). Comparisons are the scalar ones
// (ordered: a NaN colour stops the arm), so the lengths are identical.
__m128i ArmLengths8(const PaddedPlanes& planes, int x0, int y, int dx, int dy, __m256i limit,
                    const CrossArmOptions& o) {
  const int channels = planes.channels;
  const __m256 tau1 = _mm256_set1_ps(o.tau1), tau2 = _mm256_set1_ps(o.tau2);
  const __m256 sign = _mm256_set1_ps(-0.0f);
  __m256 p[kMaxChannels], prev[kMaxChannels];
  for (int c = 0; c < channels; ++c) prev[c] = p[c] = _mm256_loadu_ps(planes.Row(c, y) + x0);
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
    // Max over channels as ColourDistance does it: d = |c0|, then d = (d < x) ? x : d, which is
    // _mm256_max_ps(x, d) (it keeps a NaN of channel 0 and drops later ones, like std::max).
    __m256 dp = _mm256_setzero_ps(), dq = _mm256_setzero_ps();
    for (int c = 0; c < channels; ++c) {
      const __m256 q = _mm256_loadu_ps(planes.Row(c, qy) + qx);
      const __m256 ep = _mm256_andnot_ps(sign, _mm256_sub_ps(p[c], q));
      const __m256 eq = _mm256_andnot_ps(sign, _mm256_sub_ps(q, prev[c]));
      dp = c == 0 ? ep : _mm256_max_ps(ep, dp);
      dq = c == 0 ? eq : _mm256_max_ps(eq, dq);
      prev[c] = q;
    }
    __m256 ok = _mm256_and_ps(_mm256_cmp_ps(dp, tau1, _CMP_LT_OQ), _mm256_cmp_ps(dq, tau1, _CMP_LT_OQ));
    if (k > o.l2) ok = _mm256_and_ps(ok, _mm256_cmp_ps(dp, tau2, _CMP_LT_OQ));
    const __m256i in_range = _mm256_cmpgt_epi32(_mm256_add_epi32(limit, _mm256_set1_epi32(1)),
                                                _mm256_set1_epi32(k));
    alive = _mm256_and_si256(alive, _mm256_and_si256(_mm256_castps_si256(ok), in_range));
    length = _mm256_blendv_epi8(length, _mm256_set1_epi32(k), alive);
  }
  // 8 x int32 -> 8 x int16 (values <= l1 <= 1000).
  return _mm_packs_epi32(_mm256_castsi256_si128(length), _mm256_extracti128_si256(length, 1));
}

#endif  // __AVX2__

}  // namespace

CrossArms ComputeCrossArms(const Image& image, const CrossArmOptions& options) {
  CrossArms arms;
  ComputeCrossArms(image, options, &arms);
  return arms;
}

void ComputeCrossArms(const Image& image, const CrossArmOptions& options, CrossArms* out) {
  ThrowIfInvalid(options, "cross arms");
  if (image.empty()) throw InvalidArgument("cross arms: the image is empty");
  cv::Mat pixels = image.pixels;
  if (pixels.depth() != CV_32F) throw InvalidArgument("cross arms: expected a CV_32F image");
  if (!pixels.isContinuous()) pixels = pixels.clone();
  const int width = pixels.cols, height = pixels.rows, channels = pixels.channels();
  CrossArms& arms = *out;
  arms.left.create(height, width, CV_16SC1);
  arms.right.create(height, width, CV_16SC1);
  arms.up.create(height, width, CV_16SC1);
  arms.down.create(height, width, CV_16SC1);
  const std::ptrdiff_t row_step = static_cast<std::ptrdiff_t>(width) * channels;
#if defined(__AVX2__)
  const bool simd = width >= 8 && channels <= kMaxChannels;
  static thread_local std::vector<float> padded_storage;  // kept: see PaddedPlanes
  const PaddedPlanes planes(simd ? pixels : cv::Mat(), &padded_storage);
#endif
  ParallelFor(0, height, 16, [&](int y0, int y1) {
    for (int y = y0; y < y1; ++y) {
      const float* row = pixels.ptr<float>(y);
      int16_t* left = arms.left.ptr<int16_t>(y);
      int16_t* right = arms.right.ptr<int16_t>(y);
      int16_t* up = arms.up.ptr<int16_t>(y);
      int16_t* down = arms.down.ptr<int16_t>(y);
#if defined(__AVX2__)
      if (simd) {
        const __m256i lane = _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7);
        const __m256i l1 = _mm256_set1_epi32(options.l1);
        for (int xb = 0; xb < width; xb += 8) {
          const int x0 = std::min(xb, width - 8);  // the last block overlaps the previous one
          const __m256i x = _mm256_add_epi32(_mm256_set1_epi32(x0), lane);
          const __m256i to_right = _mm256_sub_epi32(_mm256_set1_epi32(width - 1), x);
          auto store = [](int16_t* dst, __m128i v) {
            _mm_storeu_si128(reinterpret_cast<__m128i*>(dst), v);
          };
          store(left + x0, ArmLengths8(planes, x0, y, -1, 0, _mm256_min_epi32(l1, x), options));
          store(right + x0, ArmLengths8(planes, x0, y, 1, 0, _mm256_min_epi32(l1, to_right), options));
          store(up + x0, ArmLengths8(planes, x0, y, 0, -1, _mm256_set1_epi32(std::min(options.l1, y)), options));
          store(down + x0, ArmLengths8(planes, x0, y, 0, 1,
                                       _mm256_set1_epi32(std::min(options.l1, height - 1 - y)), options));
        }
        continue;
      }
#endif
      for (int x = 0; x < width; ++x) {
        const float* p = row + x * channels;
        left[x] = static_cast<int16_t>(ArmLength(p, -channels, std::min(options.l1, x), channels, options));
        right[x] = static_cast<int16_t>(
            ArmLength(p, channels, std::min(options.l1, width - 1 - x), channels, options));
        up[x] = static_cast<int16_t>(ArmLength(p, -row_step, std::min(options.l1, y), channels, options));
        down[x] = static_cast<int16_t>(
            ArmLength(p, row_step, std::min(options.l1, height - 1 - y), channels, options));
      }
    }
  });
}

}  // namespace stereo::support
