#include "stereo/support/cost_common.h"

#include <cmath>

#include "stereo/base/error.h"

namespace stereo::support {

void CheckPair(const Image& left, const Image& right, int num_disparities, const std::string& stage) {
  if (left.empty() || right.empty()) {
    throw InvalidArgument(stage + ": left or right image is empty");
  }
  if (left.width() != right.width() || left.height() != right.height()) {
    throw InvalidArgument(stage + ": left image is " + std::to_string(left.width()) + "x" +
                          std::to_string(left.height()) + " but right image is " +
                          std::to_string(right.width()) + "x" + std::to_string(right.height()) +
                          "; expected the same size");
  }
  if (left.pixels.type() != right.pixels.type() ||
      (left.pixels.type() != CV_32FC1 && left.pixels.type() != CV_32FC3)) {
    throw InvalidArgument(stage + ": expected canonical float images with the same 1 or 3 channels, got " +
                          std::to_string(left.channels()) + " and " + std::to_string(right.channels()) +
                          " channels (use Image::FromMat)");
  }
  if (num_disparities <= 0) {
    throw InvalidArgument(stage + ": disparity range must hold at least one level, got " +
                          std::to_string(num_disparities));
  }
}

void CheckWindow(const Image& image, int w, int h, const std::string& stage) {
  if (image.width() < w || image.height() < h) {
    throw InvalidArgument(stage + ": image of " + std::to_string(image.width()) + "x" +
                          std::to_string(image.height()) + " is smaller than the " + std::to_string(w) +
                          "x" + std::to_string(h) + " window");
  }
}

void PrepareVolume(const Context& context, int width, int height, int min_disparity,
                   int num_disparities, CostType type, const std::string& stage, CostVolume* cost) {
  const size_t bytes = static_cast<size_t>(width) * height * num_disparities * CostTypeSize(type);
  CheckMemoryBudget(context, bytes,
                    stage + " cost volume " + std::to_string(width) + "x" + std::to_string(height) +
                        "x" + std::to_string(num_disparities) + " " + CostTypeName(type));
  cost->Reset(width, height, min_disparity, num_disparities, type, Polarity::kCost);
}

std::vector<cv::Mat> Planes(const Image& image) {
  std::vector<cv::Mat> planes;
  cv::split(image.pixels, planes);
  return planes;
}

void ReversedRows(const std::vector<cv::Mat>& planes, int y, std::vector<float>* out) {
  const int width = planes.empty() ? 0 : planes[0].cols;
  out->resize(planes.size() * width);
  for (size_t p = 0; p < planes.size(); ++p) {
    const float* src = planes[p].ptr<float>(y);
    float* dst = out->data() + p * width;
    for (int j = 0; j < width; ++j) dst[j] = src[width - 1 - j];
  }
}

}  // namespace stereo::support
