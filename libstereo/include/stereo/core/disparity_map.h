// Disparity maps: float pixels with one invalid value.
//
// Convention (everywhere in the toolkit): disparity d > 0 means the left pixel (x, y) matches the
// right pixel (x - d, y). Invalid / unknown pixels are NaN in memory. Formats convert at the I/O
// boundary only: PFM stores INF, KITTI PNG stores 0, Middlebury 8-bit PNG stores 0.
#pragma once

#include <cmath>
#include <limits>

#include <opencv2/core.hpp>

namespace stereo {

struct DisparityMap {
  static constexpr float kInvalid = std::numeric_limits<float>::quiet_NaN();

  cv::Mat values;      // CV_32FC1, pixels; NaN = invalid.
  cv::Mat confidence;  // Optional CV_32FC1 in [0, 1] (1 = sure); empty when a stage gives none.

  DisparityMap() = default;
  // An all-invalid map of the given size.
  DisparityMap(int width, int height) : values(height, width, CV_32FC1, cv::Scalar(kInvalid)) {}

  static bool IsValid(float d) { return std::isfinite(d); }
  int width() const { return values.cols; }
  int height() const { return values.rows; }
  bool empty() const { return values.empty(); }
  float at(int y, int x) const { return values.at<float>(y, x); }
  float& at(int y, int x) { return values.at<float>(y, x); }
  // Fraction of valid pixels in [0, 1].
  double Density() const;
};

}  // namespace stereo
