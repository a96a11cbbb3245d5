// Helpers shared by the refinement tests: random maps with holes and NaN-aware exact comparison.
#pragma once

#include <cmath>
#include <cstdint>
#include <random>
#include <string>

#include <gtest/gtest.h>
#include <opencv2/core.hpp>

namespace stereo::refine::testing {

// Random disparities in [lo, hi), a fraction `nan_fraction` NaN. Integer values if `integer`.
inline cv::Mat RandomDisparity(int width, int height, float lo, float hi, double nan_fraction,
                               bool integer, uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> value(lo, hi);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  cv::Mat m(height, width, CV_32FC1);
  for (int y = 0; y < height; ++y) {
    for (int x = 0; x < width; ++x) {
      float d = value(rng);
      if (integer) d = std::floor(d);
      m.at<float>(y, x) = unit(rng) < nan_fraction ? NAN : d;
    }
  }
  return m;
}

// Piecewise-constant blocks (so filters have structure to keep) plus noise and holes.
inline cv::Mat BlockyDisparity(int width, int height, uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_int_distribution<int> level(0, 30), noise(-2, 2);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  cv::Mat m(height, width, CV_32FC1);
  std::vector<int> levels(((width + 15) / 16) * ((height + 15) / 16));
  for (int& l : levels) l = level(rng);
  for (int y = 0; y < height; ++y) {
    for (int x = 0; x < width; ++x) {
      float d = static_cast<float>(levels[(y / 16) * ((width + 15) / 16) + x / 16]);
      if (unit(rng) < 0.2) d += noise(rng) * 0.5f;
      m.at<float>(y, x) = unit(rng) < 0.1 ? NAN : d;
    }
  }
  return m;
}

// Random image, CV_32FC(channels), integer intensities in [0, 255].
inline cv::Mat RandomImage(int width, int height, int channels, uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_int_distribution<int> value(0, 255);
  cv::Mat m(height, width, CV_32FC(channels));
  float* p = m.ptr<float>(0);
  for (size_t i = 0; i < m.total() * channels; ++i) p[i] = static_cast<float>(value(rng));
  return m;
}

// Exact equality of two CV_32FC1 maps, NaN equal to NaN; reports the first difference.
inline ::testing::AssertionResult SameMap(const cv::Mat& a, const cv::Mat& b) {
  if (a.size() != b.size() || a.type() != b.type()) {
    return ::testing::AssertionFailure() << "size/type differ";
  }
  int differences = 0;
  std::string first;
  for (int y = 0; y < a.rows; ++y) {
    for (int x = 0; x < a.cols; ++x) {
      const float u = a.at<float>(y, x), v = b.at<float>(y, x);
      const bool same = (std::isnan(u) && std::isnan(v)) || u == v;
      if (!same && differences++ == 0) {
        first = "(" + std::to_string(x) + "," + std::to_string(y) + "): " + std::to_string(u) +
                " vs " + std::to_string(v);
      }
    }
  }
  if (differences == 0) return ::testing::AssertionSuccess();
  return ::testing::AssertionFailure() << differences << " pixels differ, first at " << first;
}

inline int CountNan(const cv::Mat& m) {
  int n = 0;
  for (int y = 0; y < m.rows; ++y)
    for (int x = 0; x < m.cols; ++x) n += std::isnan(m.at<float>(y, x)) ? 1 : 0;
  return n;
}

}  // namespace stereo::refine::testing
