// Private helpers shared by the refinement stages: argument checks and guide-image access.
#pragma once

#include <string>

#include <opencv2/core.hpp>

#include "stereo/core/image.h"

namespace stereo::refine::internal {

// Rows per ParallelFor chunk. Fixed, so chunk boundaries (and results) never depend on threads.
constexpr int kRowGrain = 8;

// Throws InvalidArgument unless `map` is a non-empty CV_32FC1 matrix. `what` names it.
void CheckDisparityMat(const cv::Mat& map, const std::string& stage, const std::string& what);
// Throws InvalidArgument unless `map` is width x height.
void CheckSize(const cv::Mat& map, int width, int height, const std::string& stage,
               const std::string& what);
// Throws InvalidArgument unless `outliers` is empty or a CV_8UC1 matrix of width x height.
void CheckOutliers(const cv::Mat& outliers, int width, int height, const std::string& stage);
// Throws InvalidArgument unless `guide` is a CV_32FC1 / CV_32FC3 matrix of width x height.
void CheckGuide(const cv::Mat& guide, int width, int height, const std::string& stage);

// Sum over channels of |a - b| between guide pixels (y0, x0) and (y1, x1) (8-bit scale).
inline float ColorL1(const cv::Mat& guide, int y0, int x0, int y1, int x1) {
  const int c = guide.channels();
  const float* a = guide.ptr<float>(y0) + x0 * c;
  const float* b = guide.ptr<float>(y1) + x1 * c;
  float sum = 0.0f;
  for (int k = 0; k < c; ++k) sum += a[k] > b[k] ? a[k] - b[k] : b[k] - a[k];
  return sum;
}

}  // namespace stereo::refine::internal
