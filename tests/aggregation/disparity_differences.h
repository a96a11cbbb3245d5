// Exact comparison of two disparity maps for the fused kernel's tests.
#pragma once

#include <cmath>

#include <opencv2/core.hpp>

namespace stereo::aggregation::testing {

// Pixels where a and b differ, NaN equal to NaN (CV_32FC1 maps); -1 if their sizes or types differ.
inline int Differences(const cv::Mat& a, const cv::Mat& b) {
  if (a.size() != b.size() || a.type() != b.type()) return -1;
  int n = 0;
  for (int y = 0; y < a.rows; ++y)
    for (int x = 0; x < a.cols; ++x) {
      const float u = a.at<float>(y, x), v = b.at<float>(y, x);
      n += std::isnan(u) ? !std::isnan(v) : !(u == v);
    }
  return n;
}

}  // namespace stereo::aggregation::testing
