// Viewing aids. Both maps use one fixed colour scale so that pictures are comparable between
// runs: "jet" as a piecewise-linear function of t in [0, 1],
//   r = clamp(1.5 - |4t - 3|), g = clamp(1.5 - |4t - 2|), b = clamp(1.5 - |4t - 1|),
// which runs dark blue (t = 0) -> blue -> cyan -> yellow -> red -> dark red (t = 1).
#include <algorithm>
#include <cmath>
#include <limits>

#include "stereo/base/error.h"
#include "stereo/core/io.h"

namespace stereo::io {
namespace {

float Clamp01(float v) { return std::min(1.0f, std::max(0.0f, v)); }

cv::Vec3b Jet(float t) {
  t = Clamp01(t);
  const float r = Clamp01(1.5f - std::fabs(4.0f * t - 3.0f));
  const float g = Clamp01(1.5f - std::fabs(4.0f * t - 2.0f));
  const float b = Clamp01(1.5f - std::fabs(4.0f * t - 1.0f));
  auto to_u8 = [](float v) { return static_cast<uchar>(std::lround(v * 255.0f)); };
  return cv::Vec3b(to_u8(b), to_u8(g), to_u8(r));  // BGR
}

void CheckMap(const DisparityMap& map, const char* what) {
  if (map.empty() || map.values.type() != CV_32FC1) {
    throw InvalidArgument(std::string(what) + ": expected a non-empty CV_32FC1 disparity map");
  }
}

}  // namespace

cv::Mat ColorizeDisparity(const DisparityMap& disparity, float min_disparity, float max_disparity) {
  CheckMap(disparity, "ColorizeDisparity");
  if (!(min_disparity < max_disparity)) {
    // Range from the valid values; a map without any stays black.
    min_disparity = std::numeric_limits<float>::infinity();
    max_disparity = -std::numeric_limits<float>::infinity();
    for (int y = 0; y < disparity.height(); ++y) {
      const float* row = disparity.values.ptr<float>(y);
      for (int x = 0; x < disparity.width(); ++x) {
        if (!DisparityMap::IsValid(row[x])) continue;
        min_disparity = std::min(min_disparity, row[x]);
        max_disparity = std::max(max_disparity, row[x]);
      }
    }
  }
  cv::Mat out(disparity.values.size(), CV_8UC3, cv::Scalar(0, 0, 0));
  if (!(min_disparity <= max_disparity)) return out;
  // A constant map is drawn in the middle colour.
  const float span = max_disparity - min_disparity;
  for (int y = 0; y < out.rows; ++y) {
    const float* row = disparity.values.ptr<float>(y);
    cv::Vec3b* dst = out.ptr<cv::Vec3b>(y);
    for (int x = 0; x < out.cols; ++x) {
      if (!DisparityMap::IsValid(row[x])) continue;
      dst[x] = Jet(span > 0.0f ? (row[x] - min_disparity) / span : 0.5f);
    }
  }
  return out;
}

cv::Mat ErrorMap(const DisparityMap& estimate, const DisparityMap& ground_truth, float bad_threshold) {
  CheckMap(estimate, "ErrorMap estimate");
  CheckMap(ground_truth, "ErrorMap ground truth");
  if (estimate.values.size() != ground_truth.values.size()) {
    throw InvalidArgument("ErrorMap: estimate is " + std::to_string(estimate.width()) + "x" +
                          std::to_string(estimate.height()) + " but ground truth is " +
                          std::to_string(ground_truth.width()) + "x" + std::to_string(ground_truth.height()));
  }
  if (!(bad_threshold > 0.0f) || !std::isfinite(bad_threshold)) {
    throw InvalidArgument("ErrorMap: bad_threshold " + std::to_string(bad_threshold) + " must be positive");
  }
  // Error 0 -> t = 0 (dark blue), error = bad_threshold -> t = 0.5, >= 2 * bad_threshold -> dark red.
  cv::Mat out(estimate.values.size(), CV_8UC3, cv::Scalar(0, 0, 0));
  for (int y = 0; y < out.rows; ++y) {
    const float* est = estimate.values.ptr<float>(y);
    const float* gt = ground_truth.values.ptr<float>(y);
    cv::Vec3b* dst = out.ptr<cv::Vec3b>(y);
    for (int x = 0; x < out.cols; ++x) {
      if (!DisparityMap::IsValid(gt[x])) continue;
      if (!DisparityMap::IsValid(est[x])) {
        dst[x] = cv::Vec3b(255, 255, 255);
        continue;
      }
      dst[x] = Jet(std::fabs(est[x] - gt[x]) / (2.0f * bad_threshold));
    }
  }
  return out;
}

}  // namespace stereo::io
