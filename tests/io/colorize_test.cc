#include <limits>

#include <gtest/gtest.h>

#include "stereo/base/error.h"
#include "stereo/core/io.h"

namespace stereo::io {
namespace {

TEST(Colorize, JetScaleEndpointsAndInvalidBlack) {
  DisparityMap map(4, 1);
  map.at(0, 0) = 0.0f;   // t = 0: dark blue (0, 0, 0.5 -> 128)
  map.at(0, 1) = 5.0f;   // t = 0.5: g = 1, r = b = 0.5
  map.at(0, 2) = 10.0f;  // t = 1: dark red
  const cv::Mat c = ColorizeDisparity(map, 0.0f, 10.0f);
  ASSERT_EQ(c.type(), CV_8UC3);
  EXPECT_EQ(c.at<cv::Vec3b>(0, 0), cv::Vec3b(128, 0, 0));  // BGR
  EXPECT_EQ(c.at<cv::Vec3b>(0, 1), cv::Vec3b(128, 255, 128));
  EXPECT_EQ(c.at<cv::Vec3b>(0, 2), cv::Vec3b(0, 0, 128));
  EXPECT_EQ(c.at<cv::Vec3b>(0, 3), cv::Vec3b(0, 0, 0));
  // Automatic range: the same picture, since the valid values span [0, 10].
  EXPECT_EQ(cv::norm(ColorizeDisparity(map), c, cv::NORM_INF), 0.0);
  EXPECT_EQ(cv::countNonZero(ColorizeDisparity(DisparityMap(3, 3)).reshape(1)), 0);
}

TEST(ErrorMap, ThresholdIsTheMiddleOfTheScale) {
  DisparityMap gt(4, 1), est(4, 1);
  gt.at(0, 0) = 5.0f; est.at(0, 0) = 5.0f;   // error 0
  gt.at(0, 1) = 5.0f; est.at(0, 1) = 7.0f;   // error = threshold (2)
  gt.at(0, 2) = 5.0f;                        // invalid estimate: white
  est.at(0, 3) = 1.0f;                       // no GT: black
  const cv::Mat m = ErrorMap(est, gt, 2.0f);
  EXPECT_EQ(m.at<cv::Vec3b>(0, 0), cv::Vec3b(128, 0, 0));
  EXPECT_EQ(m.at<cv::Vec3b>(0, 1), cv::Vec3b(128, 255, 128));
  EXPECT_EQ(m.at<cv::Vec3b>(0, 2), cv::Vec3b(255, 255, 255));
  EXPECT_EQ(m.at<cv::Vec3b>(0, 3), cv::Vec3b(0, 0, 0));
  EXPECT_THROW(ErrorMap(est, gt, 0.0f), InvalidArgument);
  EXPECT_THROW(ErrorMap(est, DisparityMap(3, 1), 1.0f), InvalidArgument);
}

}  // namespace
}  // namespace stereo::io
