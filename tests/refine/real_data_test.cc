// lr_check + fill + median on a real pair (Middlebury 2001 tsukuba) after a deliberately raw
// cv::StereoSGBM (no uniqueness / speckle / LR filtering of its own). Skipped without shared data.
#include <cmath>
#include <cstdio>
#include <filesystem>

#include <gtest/gtest.h>
#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>

#include "stereo/core/io.h"
#include "stereo/refine/refine.h"

namespace stereo::refine {
namespace {

// Raw SGBM disparity (float pixels, invalid -> NaN) of `left` against `right`.
cv::Mat RawSgbm(const cv::Mat& left, const cv::Mat& right, int num_disparities) {
  auto sgbm = cv::StereoSGBM::create(0, num_disparities, 5, 8 * 25, 32 * 25, -1, 0, 0, 0, 0,
                                     cv::StereoSGBM::MODE_SGBM);
  cv::Mat fixed;
  sgbm->compute(left, right, fixed);
  cv::Mat d(fixed.size(), CV_32FC1);
  for (int y = 0; y < d.rows; ++y)
    for (int x = 0; x < d.cols; ++x) {
      const short v = fixed.at<short>(y, x);
      d.at<float>(y, x) = v < 0 ? NAN : v / 16.0f;
    }
  return d;
}

// Fraction of pixels in `mask` (GT known) whose estimate is NaN or off by more than 1 px.
double Bad1(const cv::Mat& estimate, const DisparityMap& gt, const cv::Mat& mask) {
  int bad = 0, total = 0;
  for (int y = 0; y < gt.height(); ++y)
    for (int x = 0; x < gt.width(); ++x) {
      if (!DisparityMap::IsValid(gt.at(y, x)) || mask.at<unsigned char>(y, x) == 0) continue;
      ++total;
      bad += !(std::fabs(estimate.at<float>(y, x) - gt.at(y, x)) <= 1.0f);
    }
  return static_cast<double>(bad) / total;
}

TEST(RefineRealData, TsukubaLrCheckFillMedianLowersBadPixels) {
  const std::string dir = std::string(STEREO_SHARED_DATA_DIR) + "/middlebury2001/tsukuba";
  if (!std::filesystem::exists(dir + "/imL.png")) GTEST_SKIP() << "no shared data at " << dir;
  const Image left = io::ReadImage(dir + "/imL.png"), right = io::ReadImage(dir + "/imR.png");
  const DisparityMap gt = io::ReadScaledPngDisparity(dir + "/groundtruth.png", 16.0f);
  const cv::Mat all = cv::Mat(gt.values.size(), CV_8UC1, cv::Scalar(255));
  const cv::Mat l8 = left.ToU8(), r8 = right.ToU8();
  cv::Mat lf, rf;
  cv::flip(l8, lf, 1);
  cv::flip(r8, rf, 1);

  const cv::Mat raw_left = RawSgbm(l8, r8, 16);
  cv::Mat raw_right;
  cv::flip(RawSgbm(rf, lf, 16), raw_right, 1);
  const double raw = Bad1(raw_left, gt, all);

  StageRegistry registry;
  RegisterRefineStages(&registry);
  auto refine = [&](std::initializer_list<const char*> stages) {
    StereoFrame frame;
    frame.left = left;
    frame.right = right;
    frame.min_disparity = 0;
    frame.max_disparity = 16;
    frame.disparity.values = raw_left.clone();
    frame.disparity_right.values = raw_right.clone();
    for (const char* stage : stages) registry.Create(stage, {})->Run(Context{}, &frame);
    return Bad1(frame.disparity.values, gt, all);
  };
  const double fill = refine({"lr_check", "fill", "median"});
  const double mei = refine({"lr_check", "region_voting", "interpolate", "median"});
  std::printf("tsukuba bad-1 (all GT pixels, NaN = bad): raw SGBM %.4f; lr_check > fill > median "
              "%.4f; lr_check > region_voting > interpolate > median %.4f\n", raw, fill, mei);
  // Measured (OpenCV 4, this build): raw 0.0697, fill chain 0.0557, Mei chain 0.0494.
  EXPECT_GT(raw, 0.05);
  EXPECT_LT(fill, raw - 0.01);
  EXPECT_LT(mei, raw - 0.015);
  EXPECT_LT(fill, 0.062);
  EXPECT_LT(mei, 0.056);
}

}  // namespace
}  // namespace stereo::refine
