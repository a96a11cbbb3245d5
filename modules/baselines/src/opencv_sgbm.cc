// opencv_sgbm: cv::StereoSGBM wrapped as an optimisation stage.
#include "stereo/baselines/opencv_sgbm.h"

#include <cmath>
#include <cstdint>
#include <string>

#include <opencv2/calib3d.hpp>

#include "stereo/support/cost_common.h"
#include "stereo/base/error.h"

namespace stereo::baselines {
namespace {

int CvMode(OpenCvSgbmOptions::Mode mode) {
  switch (mode) {
    case OpenCvSgbmOptions::Mode::kSgbm: return cv::StereoSGBM::MODE_SGBM;
    case OpenCvSgbmOptions::Mode::kHh: return cv::StereoSGBM::MODE_HH;
    case OpenCvSgbmOptions::Mode::kThreeWay: return cv::StereoSGBM::MODE_SGBM_3WAY;
    case OpenCvSgbmOptions::Mode::kHh4: return cv::StereoSGBM::MODE_HH4;
  }
  return cv::StereoSGBM::MODE_SGBM;
}

}  // namespace

int OpenCvNumDisparities(int num_disparities) { return (num_disparities + 15) / 16 * 16; }

bool OpenCvSgbmOptions::IsValid(std::string* error) const {
  if (!Schema().Check(*this, error)) return false;
  if (p1 > 0 && p2 > 0 && p2 <= p1) {
    *error = "p2 must be greater than p1, got p1=" + std::to_string(p1) + " p2=" + std::to_string(p2);
    return false;
  }
  return true;
}

void OpenCvSgbmStage::Run(const Context& context, StereoFrame* frame) const {
  support::CheckPair(frame->left, frame->right, frame->num_disparities(), "opencv_sgbm");
  support::CheckWindow(frame->left, options_.block_size, options_.block_size, "opencv_sgbm");
  ThrowIfInvalid(options_, "opencv_sgbm");
  const int width = frame->left.width(), height = frame->left.height();
  const int cn = frame->left.channels();
  const int min_d = frame->min_disparity, max_d = frame->max_disparity;
  const int num_d = OpenCvNumDisparities(frame->num_disparities());
  const int area = options_.block_size * options_.block_size;
  const int p1 = options_.p1 > 0 ? options_.p1 : 8 * cn * area;
  const int p2 = options_.p2 > 0 ? options_.p2 : 32 * cn * area;
  if (p2 <= p1) {
    throw InvalidArgument("opencv_sgbm: p2 must be greater than p1 after defaults, got p1=" +
                          std::to_string(p1) + " p2=" + std::to_string(p2));
  }
  // OpenCV's own buffers: the full H x W x D int16 cost and path sums for hh, a few rows otherwise.
  const size_t per_row = static_cast<size_t>(width + 2) * num_d * sizeof(int16_t);
  const size_t bytes = options_.mode == OpenCvSgbmOptions::Mode::kHh
                           ? 2 * per_row * height
                           : per_row * (options_.block_size + 16);
  CheckMemoryBudget(context, bytes, "opencv_sgbm buffers " + std::to_string(width) + "x" +
                                        std::to_string(height) + "x" + std::to_string(num_d));

  cv::Ptr<cv::StereoSGBM> sgbm = cv::StereoSGBM::create(
      min_d, num_d, options_.block_size, p1, p2, options_.disp12_max_diff, options_.pre_filter_cap,
      options_.uniqueness_ratio, options_.speckle_window_size, options_.speckle_range,
      CvMode(options_.mode));
  cv::Mat fixed;
  try {
    sgbm->compute(frame->left.ToU8(), frame->right.ToU8(), fixed);
  } catch (const cv::Exception& e) {
    throw InvalidArgument("opencv_sgbm: cv::StereoSGBM rejected the input: " + e.msg);
  }
  if (fixed.type() != CV_16SC1 || fixed.rows != height || fixed.cols != width) {
    throw Error("opencv_sgbm: unexpected output from cv::StereoSGBM");
  }
  const int invalid = (min_d - 1) * 16;  // cv::StereoSGBM's marker for "no disparity"
  DisparityMap out(width, height);
  for (int y = 0; y < height; ++y) {
    const int16_t* src = fixed.ptr<int16_t>(y);
    float* dst = out.values.ptr<float>(y);
    for (int x = 0; x < width; ++x) {
      const float d = src[x] / 16.0f;
      // Values outside the requested range come from the rounded-up search or the marker.
      dst[x] = (src[x] == invalid || d < min_d || d >= max_d) ? DisparityMap::kInvalid : d;
    }
  }
  frame->disparity = std::move(out);
}

}  // namespace stereo::baselines
