// Deterministic test images for the cost-stage tests.
#pragma once

#include <cstdint>
#include <random>

#include <opencv2/core.hpp>

#include "stereo/core/image.h"

namespace stereo::census::testing {

// Uniform random image, 8- or 16-bit source, 1 or 3 channels, converted to the canonical form.
inline Image RandomImage(int width, int height, int channels, int bits, uint32_t seed) {
  std::mt19937 rng(seed);
  cv::Mat m(height, width, CV_MAKETYPE(bits == 16 ? CV_16U : CV_8U, channels));
  const int max_value = bits == 16 ? 65535 : 255;
  std::uniform_int_distribution<int> value(0, max_value);
  for (int y = 0; y < height; ++y) {
    for (int x = 0; x < width * channels; ++x) {
      if (bits == 16) {
        m.ptr<uint16_t>(y)[x] = static_cast<uint16_t>(value(rng));
      } else {
        m.ptr<uint8_t>(y)[x] = static_cast<uint8_t>(value(rng));
      }
    }
  }
  return Image::FromMat(m, "random test image");
}

// A random-texture pair: `right` is `left` shifted so that left (x, y) matches right
// (x - disparity, y); columns with no source are filled with fresh noise.
inline void ShiftedPair(int width, int height, int channels, int disparity, uint32_t seed,
                        Image* left, Image* right) {
  *left = RandomImage(width, height, channels, 8, seed);
  *right = RandomImage(width, height, channels, 8, seed + 1);
  for (int y = 0; y < height; ++y) {
    for (int x = 0; x < width; ++x) {
      const int xl = x + disparity;
      if (xl < 0 || xl >= width) continue;
      for (int c = 0; c < channels; ++c) {
        right->pixels.ptr<float>(y)[x * channels + c] = left->pixels.ptr<float>(y)[xl * channels + c];
      }
    }
  }
}

}  // namespace stereo::census::testing
