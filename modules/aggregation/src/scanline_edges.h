// Private to scanline.cc: the colour-edge flags that choose scanline's penalties (Mei et al.:
// P1 / P2 divided by 1, 4 or 10 for zero, one or two edges), for the left image and, reversed
// by disparity, for the right one.
#pragma once

#include <opencv2/core.hpp>

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <vector>

#include "stereo/base/parallel.h"

namespace stereo::aggregation::scanline_internal {

// Whether the max channel difference of the c-channel pixels a and b is >= tau (C: c when known
// at compile time, else 0).
template <int C>
inline uint8_t ColourEdge(const float* a, const float* b, int c, float tau) {
  const int n = C > 0 ? C : c;
  float d = std::fabs(a[0] - b[0]);
  for (int i = 1; i < n; ++i) d = std::max(d, std::fabs(a[i] - b[i]));
  return d >= tau;
}

// Colour edges: ex(y, x) = 1 when the max channel difference of (y, x) to its left neighbour is
// >= tau, ey(y, x) the same to its upper neighbour; 0 in the first column / row. A step along
// r = (0, +-1) or (+-1, 0) between p and p - r looks up the pixel of the pair that lies to the
// right / below.
struct EdgeFlags {
  int w = 0;
  std::vector<uint8_t> ex, ey;  // H x W
  void Build(const cv::Mat& m, float tau) {
    w = m.cols;
    ex.resize(static_cast<size_t>(m.rows) * m.cols);
    ey.resize(ex.size());
    // Rows in parallel (each writes its own flags), one loop per channel count so that the
    // compiler vectorises it (a flag does not depend on the order of the channel maxima).
    ParallelFor(0, m.rows, 16, [&](int y0, int y1) {
      for (int y = y0; y < y1; ++y) {
        if (m.channels() == 3) BuildRow<3>(m, y, tau);
        else if (m.channels() == 1) BuildRow<1>(m, y, tau);
        else BuildRow<0>(m, y, tau);
      }
    });
  }
  template <int C>
  void BuildRow(const cv::Mat& m, int y, float tau) {
    const int c = m.channels();
    const float* row = m.ptr<float>(y);
    const float* up = m.ptr<float>(y > 0 ? y - 1 : 0);
    uint8_t* fx = &ex[static_cast<size_t>(y) * w];
    uint8_t* fy = &ey[static_cast<size_t>(y) * w];
    fx[0] = 0;
    for (int x = 1; x < w; ++x) fx[x] = ColourEdge<C>(row + x * c, row + (x - 1) * c, c, tau);
    if (y == 0) {
      std::fill(fy, fy + w, uint8_t{0});
      return;
    }
    for (int x = 0; x < w; ++x) fy[x] = ColourEdge<C>(row + x * c, up + x * c, c, tau);
  }
};

// Right-image edge flags seen from a left pixel, reversed so that the flags of consecutive
// disparities are consecutive: Row(y, hi)[k] is the flag at column hi - dmin - k of row y, 0
// where that column is outside the image (the pair is then "no edge" by definition).
struct ReversedFlags {
  int w = 0, stride = 0, offset = 0;
  std::vector<uint8_t> flags;
  void Build(const std::vector<uint8_t>& src, int width, int height, int dmin, int nd) {
    w = width;
    const int j_min = std::min(0, dmin), j_max = std::max(w - 1, w - 2 + dmin + nd);
    offset = -j_min;
    stride = j_max - j_min + 8;  // + 8: whole 8-byte loads at the tail
    flags.assign(static_cast<size_t>(stride) * height, 0);
    for (int y = 0; y < height; ++y) {
      uint8_t* row = &flags[static_cast<size_t>(y) * stride + offset + w - 1];
      for (int x = 0; x < w; ++x) row[-x] = src[static_cast<size_t>(y) * w + x];
    }
  }
  const uint8_t* Row(int y, int hi, int dmin) const {
    return &flags[static_cast<size_t>(y) * stride + offset + w - 1 - hi + dmin];
  }
};

}  // namespace stereo::aggregation::scanline_internal
