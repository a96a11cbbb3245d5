// Naive Census reference shared by the census tests and the sgm-preset integration test.
#pragma once

#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <vector>

#include <opencv2/core.hpp>

#include "stereo/core/image.h"

namespace stereo::census::testing {

// Naive descriptor: a vector of bits, one per comparison, with clamped (replicate) coordinates.
inline float At(const cv::Mat& g, int y, int x) {
  return g.at<float>(std::clamp(y, 0, g.rows - 1), std::clamp(x, 0, g.cols - 1));
}

inline std::vector<bool> NaiveCensusBits(const cv::Mat& g, int y, int x, int w, int h,
                                         bool symmetric) {
  std::vector<bool> bits;
  if (symmetric) {
    for (int i = 0; i < (w * h - 1) / 2; ++i) {
      const int dx = i % w - w / 2, dy = i / w - h / 2;
      bits.push_back(At(g, y + dy, x + dx) < At(g, y - dy, x - dx));
    }
    return bits;
  }
  for (int dy = -h / 2; dy <= h / 2; ++dy)
    for (int dx = -w / 2; dx <= w / 2; ++dx)
      if (dx != 0 || dy != 0) bits.push_back(At(g, y + dy, x + dx) < At(g, y, x));
  return bits;
}

// Naive Hamming volume: count differing bits one by one (descriptors stored one byte per bit).
inline std::vector<uint8_t> NaiveHamming(const Image& l, const Image& r, int min_d, int num_d,
                                         int w, int h, bool symmetric) {
  const cv::Mat lg = l.Gray(), rg = r.Gray();
  const int width = l.width(), height = l.height();
  const size_t n = symmetric ? (w * h - 1) / 2 : w * h - 1;
  std::vector<uint8_t> ld, rd;
  for (int y = 0; y < height; ++y)
    for (int x = 0; x < width; ++x) {
      for (bool b : NaiveCensusBits(lg, y, x, w, h, symmetric)) ld.push_back(b);
      for (bool b : NaiveCensusBits(rg, y, x, w, h, symmetric)) rd.push_back(b);
    }
  std::vector<uint8_t> out;
  for (int y = 0; y < height; ++y)
    for (int x = 0; x < width; ++x)
      for (int k = 0; k < num_d; ++k) {
        const int xr = x - (min_d + k);
        if (xr < 0 || xr >= width) { out.push_back(255); continue; }
        const uint8_t* a = &ld[(static_cast<size_t>(y) * width + x) * n];
        const uint8_t* b = &rd[(static_cast<size_t>(y) * width + xr) * n];
        int count = 0;
        for (size_t i = 0; i < n; ++i) count += a[i] != b[i];
        out.push_back(static_cast<uint8_t>(count));
      }
  return out;
}

}  // namespace stereo::census::testing
