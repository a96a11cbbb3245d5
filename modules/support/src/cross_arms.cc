#include "stereo/support/cross_arms.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <vector>

#include "cross_arm_rows.h"
#include "stereo/base/error.h"
#include "stereo/base/parallel.h"
#include "stereo/core/options.h"
#include "stereo/core/simd.h"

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
  // The widest vector form this CPU (and STEREO_SIMD) allows whose lanes fit the width; the
  // same lengths as the scalar loop below.
  arms_internal::ArmRowFn row_fn = nullptr;
  if (channels <= arms_internal::kMaxSimdChannels) {
    const SimdLevel level = ActiveSimd();
    if (level == SimdLevel::kAvx512 && width >= 16) row_fn = arms_internal::ArmRowAvx512(channels);
    if (row_fn == nullptr && level >= SimdLevel::kAvx2 && width >= 8) row_fn = arms_internal::ArmRowAvx2(channels);
  }
  // Whole-number images (8-bit sources): the 8-bit kernels, 64 pixels per vector on AVX-512,
  // 32 on AVX2 (where the float kernel takes 16 or 8); same lengths.
  arms_internal::ByteArmRowFn byte_fn = nullptr;
  bool (*build_bytes)(const cv::Mat&, arms_internal::BytePlanes*) = nullptr;
  if (row_fn != nullptr && ActiveSimd() == SimdLevel::kAvx512 && width >= 64) {
    byte_fn = arms_internal::ArmRowBytesAvx512(channels);
    build_bytes = arms_internal::BuildBytePlanesAvx512;
  } else if (row_fn != nullptr && ActiveSimd() >= SimdLevel::kAvx2 && width >= 32) {
    byte_fn = arms_internal::ArmRowBytesAvx2(channels);
    build_bytes = arms_internal::BuildBytePlanesAvx2;
  }
  if (byte_fn != nullptr) {
    static thread_local std::vector<uint8_t> byte_storage;  // kept: see PaddedPlanes
    arms_internal::BytePlanes bytes(&byte_storage);
    if (build_bytes(pixels, &bytes)) {
      ParallelFor(0, height, 16, [&](int y0, int y1) {
        for (int y = y0; y < y1; ++y) {
          byte_fn(bytes, y, options, arms.left.ptr<int16_t>(y), arms.right.ptr<int16_t>(y),
                  arms.up.ptr<int16_t>(y), arms.down.ptr<int16_t>(y));
        }
      });
      return;
    }
  }
  static thread_local std::vector<float> padded_storage;  // kept: see PaddedPlanes
  const arms_internal::PaddedPlanes planes(row_fn != nullptr ? pixels : cv::Mat(), &padded_storage);
  ParallelFor(0, height, 16, [&](int y0, int y1) {
    for (int y = y0; y < y1; ++y) {
      const float* row = pixels.ptr<float>(y);
      int16_t* left = arms.left.ptr<int16_t>(y);
      int16_t* right = arms.right.ptr<int16_t>(y);
      int16_t* up = arms.up.ptr<int16_t>(y);
      int16_t* down = arms.down.ptr<int16_t>(y);
      if (row_fn != nullptr) {
        row_fn(planes, y, options, left, right, up, down);
        continue;
      }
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
