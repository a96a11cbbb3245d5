// Evaluation masks in the one form Evaluate takes: CV_8UC1, 255 = non-occluded.
#include <vector>

#include "stereo/base/error.h"
#include "stereo/core/io.h"
#include "stereo/core/metrics.h"

namespace stereo::metrics {
namespace {

constexpr uchar kNonoccluded = 255;
constexpr uchar kOccluded = 128;  // MiddEval3's value for occluded pixels

}  // namespace

cv::Mat ReadMask(const std::string& path) {
  const cv::Mat raw = io::ReadImageRaw(path);
  if (raw.depth() != CV_8U) {
    throw FormatError("'" + path + "': a mask must be an 8-bit image");
  }
  if (raw.channels() == 1) return raw;
  // Palette masks decode to BGR(A); they are only usable when every entry is gray.
  std::vector<cv::Mat> planes;
  cv::split(raw, planes);
  for (int c = 1; c < 3 && c < raw.channels(); ++c) {
    if (cv::countNonZero(planes[c] != planes[0]) != 0) {
      throw FormatError("'" + path + "': mask has " + std::to_string(raw.channels()) +
                        " channels that differ, expected a gray image");
    }
  }
  return planes[0];
}

cv::Mat NonoccludedMaskFromGroundTruth(const DisparityMap& nonoccluded_ground_truth) {
  const cv::Mat& values = nonoccluded_ground_truth.values;
  if (values.empty() || values.type() != CV_32FC1) {
    throw InvalidArgument("NonoccludedMaskFromGroundTruth: expected a non-empty CV_32FC1 disparity map");
  }
  cv::Mat mask(values.size(), CV_8UC1);
  for (int y = 0; y < values.rows; ++y) {
    const float* d = values.ptr<float>(y);
    uchar* m = mask.ptr<uchar>(y);
    for (int x = 0; x < values.cols; ++x) m[x] = DisparityMap::IsValid(d[x]) ? kNonoccluded : kOccluded;
  }
  return mask;
}

cv::Mat NonoccludedMaskFromOcclusion(const cv::Mat& occlusion) {
  if (occlusion.empty() || occlusion.type() != CV_8UC1) {
    throw InvalidArgument("NonoccludedMaskFromOcclusion: expected a non-empty CV_8UC1 occlusion map");
  }
  cv::Mat mask(occlusion.size(), CV_8UC1, cv::Scalar(kNonoccluded));
  mask.setTo(kOccluded, occlusion != 0);
  return mask;
}

}  // namespace stereo::metrics
