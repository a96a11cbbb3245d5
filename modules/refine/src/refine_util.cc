#include "refine_util.h"

#include "stereo/base/error.h"

namespace stereo::refine::internal {
namespace {

std::string SizeText(const cv::Mat& m) {
  return std::to_string(m.cols) + "x" + std::to_string(m.rows);
}

}  // namespace

void CheckDisparityMat(const cv::Mat& map, const std::string& stage, const std::string& what) {
  if (map.empty()) {
    throw InvalidArgument(stage + ": " + what + " is empty; an earlier stage must produce it");
  }
  if (map.type() != CV_32FC1) {
    throw InvalidArgument(stage + ": " + what + " must be CV_32FC1 (float, NaN = invalid), got type " +
                          std::to_string(map.type()));
  }
}

void CheckSize(const cv::Mat& map, int width, int height, const std::string& stage,
               const std::string& what) {
  if (map.cols != width || map.rows != height) {
    throw InvalidArgument(stage + ": " + what + " is " + SizeText(map) + ", expected " +
                          std::to_string(width) + "x" + std::to_string(height));
  }
}

void CheckOutliers(const cv::Mat& outliers, int width, int height, const std::string& stage) {
  if (outliers.empty()) return;
  if (outliers.type() != CV_8UC1) {
    throw InvalidArgument(stage + ": outliers must be CV_8UC1 (0/1/2 classes), got type " +
                          std::to_string(outliers.type()));
  }
  CheckSize(outliers, width, height, stage, "outliers");
}

void CheckGuide(const cv::Mat& guide, int width, int height, const std::string& stage) {
  if (guide.empty()) throw InvalidArgument(stage + ": the guide (left) image is empty");
  if (guide.type() != CV_32FC1 && guide.type() != CV_32FC3) {
    throw InvalidArgument(stage + ": the guide image must be CV_32FC1 or CV_32FC3 (canonical Image), got type " +
                          std::to_string(guide.type()));
  }
  CheckSize(guide, width, height, stage, "the guide (left) image");
}

}  // namespace stereo::refine::internal
