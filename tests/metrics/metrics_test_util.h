// Builders for tiny hand-computed maps.
#pragma once

#include <initializer_list>
#include <limits>
#include <vector>

#include "stereo/core/disparity_map.h"

namespace stereo::metrics::testing {

constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();

// Rows of values, top to bottom.
inline DisparityMap MapOf(std::initializer_list<std::initializer_list<float>> rows) {
  const int height = static_cast<int>(rows.size());
  const int width = static_cast<int>(rows.begin()->size());
  DisparityMap map(width, height);
  int y = 0;
  for (const auto& row : rows) {
    int x = 0;
    for (float v : row) map.at(y, x++) = v;
    ++y;
  }
  return map;
}

inline cv::Mat MaskOf(std::initializer_list<std::initializer_list<int>> rows) {
  cv::Mat mask(static_cast<int>(rows.size()), static_cast<int>(rows.begin()->size()), CV_8UC1);
  int y = 0;
  for (const auto& row : rows) {
    int x = 0;
    for (int v : row) mask.at<uchar>(y, x++) = static_cast<uchar>(v);
    ++y;
  }
  return mask;
}

}  // namespace stereo::metrics::testing
