#include <cmath>

#include <gtest/gtest.h>

#include "stereo/base/error.h"
#include "stereo/core/frame.h"
#include "stereo/base/parallel.h"
#include "stereo/refine/lr_check.h"
#include "refine_reference.h"
#include "test_util.h"

namespace stereo::refine {
namespace {

using testing::RandomDisparity;
using testing::ReferenceLrCheck;
using testing::SameMap;

TEST(LrCheck, HandMadeOcclusionAndMismatch) {
  // Background d=2, a foreground object d=4 at left x=6..9 (right x=2..5). Left x=4,5 are hidden
  // in the right view (occlusion), x=0,1 leave the image; x=10 is a wrong match (mismatch) and
  // x=11 was already invalid but its true match exists (mismatch).
  const float left_values[12] = {2, 2, 2, 2, 2, 2, 4, 4, 4, 4, 7, NAN};
  const float right_values[12] = {2, 2, 4, 4, 4, 4, 2, 2, 2, 2, 2, 2};
  cv::Mat left(1, 12, CV_32FC1), right(1, 12, CV_32FC1), classes;
  for (int x = 0; x < 12; ++x) {
    left.at<float>(0, x) = left_values[x];
    right.at<float>(0, x) = right_values[x];
  }
  LrCheckOptions options;
  options.max_diff = 0.0f;
  LeftRightCheck(options, right, 0, 8, &left, &classes);
  const unsigned char expected_classes[12] = {1, 1, 0, 0, 1, 1, 0, 0, 0, 0, 2, 2};
  for (int x = 0; x < 12; ++x) {
    EXPECT_EQ(classes.at<unsigned char>(0, x), expected_classes[x]) << "x=" << x;
    if (expected_classes[x] == 0) {
      EXPECT_EQ(left.at<float>(0, x), left_values[x]) << "x=" << x;
    } else {
      EXPECT_TRUE(std::isnan(left.at<float>(0, x))) << "x=" << x;
    }
  }
}

TEST(LrCheck, MatchesReferenceOnOddSizesAndNegativeRange) {
  for (bool integer : {true, false}) {
    for (float max_diff : {0.0f, 0.5f, 1.0f, 2.5f}) {
      const cv::Mat left = RandomDisparity(131, 97, -3.0f, 17.0f, 0.05, integer, 7);
      // A right map close to the left one, so that many pixels pass.
      cv::Mat right = RandomDisparity(131, 97, -3.0f, 17.0f, 0.05, integer, 8);
      for (int y = 0; y < 97; ++y)
        for (int x = 0; x < 131; x += 2) right.at<float>(y, x) = left.at<float>(y, x);
      // Extreme values (as a learned stage may emit) on both sides.
      right.at<float>(5, 7) = 1e30f;
      right.at<float>(6, 8) = -1e30f;
      cv::Mat fast = left.clone(), slow = left.clone(), fast_classes, slow_classes;
      fast.at<float>(7, 9) = slow.at<float>(7, 9) = 1e30f;
      fast.at<float>(8, 9) = slow.at<float>(8, 9) = -1e30f;
      LrCheckOptions options;
      options.max_diff = max_diff;
      LeftRightCheck(options, right, -3, 17, &fast, &fast_classes);
      ReferenceLrCheck(max_diff, right, -3, 17, &slow, &slow_classes);
      EXPECT_TRUE(SameMap(fast, slow)) << "max_diff " << max_diff << " integer " << integer;
      EXPECT_EQ(cv::countNonZero(fast_classes != slow_classes), 0);
      // Float maps never hit an integer candidate exactly, so max_diff = 0 finds no mismatch.
      if (integer || max_diff >= 0.5f) {
        EXPECT_GT(cv::countNonZero(fast_classes == kMismatch), 100);
      }
      EXPECT_GT(cv::countNonZero(fast_classes == kOcclusion), 10);
      EXPECT_GT(cv::countNonZero(fast_classes == kConsistent), 100);
    }
  }
}

// Row tails of the 16- and 8-lane forms (widths around multiples of 16), a range wider than the
// images, a max_diff from 0 to 40 (up to 83 candidates per right pixel), NaN and +-Inf.
TEST(LrCheck, MatchesReferenceOnRowTailsAndWideRanges) {
  for (int width : {1, 15, 16, 17, 31, 33, 250}) {
    for (bool integer : {true, false}) {
      for (float max_diff : {0.0f, 0.5f, 1.0f, 3.5f, 40.0f}) {
        const int height = 3;
        const cv::Mat left = RandomDisparity(width, height, -5.0f, 70.0f, 0.05, integer, 11 + width);
        // The right view of the same scene where left pixels land inside it, plus noise.
        cv::Mat right = RandomDisparity(width, height, -5.0f, 70.0f, 0.05, integer, 12 + width);
        for (int y = 0; y < height; ++y) {
          for (int x = 0; x < width; ++x) {
            const float d = left.at<float>(y, x);
            const float xr = std::round(x - d);
            if (!std::isnan(d) && xr >= 0 && xr < width && (x % 3) != 0) right.at<float>(y, static_cast<int>(xr)) = d;
          }
        }
        right.at<float>(0, 0) = INFINITY;
        right.at<float>(height - 1, width - 1) = -INFINITY;
        cv::Mat fast = left.clone(), slow = left.clone(), fast_classes, slow_classes;
        fast.at<float>(1, width / 2) = slow.at<float>(1, width / 2) = INFINITY;
        LrCheckOptions options;
        options.max_diff = max_diff;
        LeftRightCheck(options, right, -5, 70, &fast, &fast_classes);
        ReferenceLrCheck(max_diff, right, -5, 70, &slow, &slow_classes);
        const std::string where = "width " + std::to_string(width) + " max_diff " + std::to_string(max_diff) +
                                  " integer " + std::to_string(integer);
        EXPECT_TRUE(SameMap(fast, slow)) << where;
        EXPECT_EQ(cv::countNonZero(fast_classes != slow_classes), 0) << where;
        if (width >= 31) {
          EXPECT_GT(cv::countNonZero(fast_classes == kConsistent), width / 3) << where;
          EXPECT_GT(cv::countNonZero(fast_classes != kConsistent), 0) << where;
        }
      }
    }
  }
}

TEST(LrCheck, SameResultForOneAndTwoThreads) {
  const cv::Mat left = RandomDisparity(131, 97, 0.0f, 20.0f, 0.05, true, 3);
  const cv::Mat right = RandomDisparity(131, 97, 0.0f, 20.0f, 0.05, true, 4);
  cv::Mat a = left.clone(), b = left.clone(), ca, cb;
  SetNumThreads(1);
  LeftRightCheck({}, right, 0, 20, &a, &ca);
  SetNumThreads(2);
  LeftRightCheck({}, right, 0, 20, &b, &cb);
  SetNumThreads(-1);
  EXPECT_TRUE(SameMap(a, b));
  EXPECT_EQ(cv::countNonZero(ca != cb), 0);
}

TEST(LrCheck, RejectsBadInput) {
  std::string error;
  LrCheckOptions bad;
  bad.max_diff = -1.0f;
  EXPECT_FALSE(bad.IsValid(&error));
  EXPECT_NE(error.find("max_diff"), std::string::npos);
  bad.max_diff = NAN;
  EXPECT_FALSE(bad.IsValid(&error));
  EXPECT_TRUE(LrCheckOptions{}.IsValid(&error));

  cv::Mat left(5, 6, CV_32FC1, cv::Scalar(1)), classes;
  EXPECT_THROW(LeftRightCheck({}, cv::Mat(), 0, 4, &left, &classes), InvalidArgument);
  EXPECT_THROW(LeftRightCheck({}, cv::Mat(5, 7, CV_32FC1), 0, 4, &left, &classes), InvalidArgument);
  EXPECT_THROW(LeftRightCheck({}, cv::Mat(5, 6, CV_8UC1), 0, 4, &left, &classes), InvalidArgument);
  EXPECT_THROW(LeftRightCheck({}, left.clone(), 4, 4, &left, &classes), InvalidArgument);

  StereoFrame frame;
  frame.left.pixels = cv::Mat(5, 6, CV_32FC1, cv::Scalar(0));
  frame.right = frame.left;
  frame.disparity.values = left.clone();
  EXPECT_THROW(LrCheckStage({}).Run({}, &frame), InvalidArgument);  // no disparity_right
  frame.disparity_right.values = left.clone();
  LrCheckStage({}).Run({}, &frame);
  EXPECT_EQ(frame.outliers.type(), CV_8UC1);
  // d = 1 everywhere: only x = 0 leaves the image.
  EXPECT_EQ(cv::countNonZero(frame.outliers), 5);
}

}  // namespace
}  // namespace stereo::refine
