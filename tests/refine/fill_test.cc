#include <cmath>
#include <random>

#include <gtest/gtest.h>

#include "stereo/base/error.h"
#include "stereo/core/frame.h"
#include "stereo/base/parallel.h"
#include "stereo/refine/fill.h"
#include "refine_reference.h"
#include "test_util.h"

namespace stereo::refine {
namespace {

using testing::RandomDisparity;
using testing::RandomImage;
using testing::ReferenceFill;
using testing::SameMap;

cv::Mat Row(std::initializer_list<float> values) {
  cv::Mat m(1, static_cast<int>(values.size()), CV_32FC1);
  int x = 0;
  for (float v : values) m.at<float>(0, x++) = v;
  return m;
}

TEST(Fill, OcclusionsTakeTheBackgroundSide) {
  cv::Mat d = Row({NAN, 5, NAN, NAN, 2, NAN, 9, NAN});
  FillHoles({}, cv::Mat(), cv::Mat(), &d);
  EXPECT_TRUE(SameMap(d, Row({5, 5, 2, 2, 2, 2, 9, 9})));
  cv::Mat all_nan = Row({NAN, NAN, NAN});
  FillHoles({}, cv::Mat(), cv::Mat(), &all_nan);
  EXPECT_EQ(testing::CountNan(all_nan), 3);
}

TEST(Fill, MismatchesUseColourOrLinearInterpolation) {
  const cv::Mat in = Row({1, NAN, NAN, 4, NAN, 8});
  cv::Mat classes(1, 6, CV_8UC1, cv::Scalar(kMismatch));
  classes.at<unsigned char>(0, 4) = kOcclusion;
  const cv::Mat guide = Row({10, 80, 20, 90, 0, 0});  // x=1 looks like x=3, x=2 like x=0
  FillOptions linear;
  linear.mismatch = MismatchFill::kLinear;
  cv::Mat d = in.clone();
  FillHoles(linear, guide, classes, &d);
  EXPECT_TRUE(SameMap(d, Row({1, 2, 3, 4, 4, 8})));
  d = in.clone();
  FillHoles({}, guide, classes, &d);
  EXPECT_TRUE(SameMap(d, Row({1, 4, 1, 4, 4, 8})));
  // only_classified leaves unclassified holes alone.
  classes.at<unsigned char>(0, 4) = kConsistent;
  linear.only_classified = true;
  d = in.clone();
  FillHoles(linear, guide, classes, &d);
  EXPECT_TRUE(SameMap(d, Row({1, 2, 3, 4, NAN, 8})));
}

TEST(Fill, MatchesReferenceOnOddSizes) {
  const cv::Mat in = RandomDisparity(131, 97, -4.0f, 30.0f, 0.3, false, 21);
  cv::Mat classes(97, 131, CV_8UC1);
  std::mt19937 rng(5);
  for (int y = 0; y < 97; ++y)
    for (int x = 0; x < 131; ++x) classes.at<unsigned char>(y, x) = rng() % 3;
  for (int channels : {1, 3}) {
    const cv::Mat guide = RandomImage(131, 97, channels, 9);
    for (MismatchFill m : {MismatchFill::kColor, MismatchFill::kLinear}) {
      for (bool only : {false, true}) {
        FillOptions o;
        o.mismatch = m;
        o.only_classified = only;
        cv::Mat fast = in.clone();
        FillHoles(o, guide, classes, &fast);
        EXPECT_TRUE(SameMap(fast, ReferenceFill(o, guide, classes, in)));
        if (!only) {
          fast = in.clone();
          FillHoles(o, guide, cv::Mat(), &fast);
          EXPECT_TRUE(SameMap(fast, ReferenceFill(o, guide, cv::Mat(), in)));
          EXPECT_EQ(testing::CountNan(fast), 0);
        }
      }
    }
  }
}

TEST(Fill, SameResultForOneAndTwoThreads) {
  const cv::Mat in = RandomDisparity(131, 97, 0.0f, 30.0f, 0.3, false, 22);
  const cv::Mat classes(97, 131, CV_8UC1, cv::Scalar(kMismatch));
  const cv::Mat guide = RandomImage(131, 97, 3, 10);
  cv::Mat a = in.clone(), b = in.clone();
  SetNumThreads(1);
  FillHoles({}, guide, classes, &a);
  SetNumThreads(2);
  FillHoles({}, guide, classes, &b);
  SetNumThreads(-1);
  EXPECT_TRUE(SameMap(a, b));
}

TEST(Fill, RejectsBadInput) {
  FillOptions only;
  only.only_classified = true;
  cv::Mat d = Row({1, NAN, 2});
  EXPECT_THROW(FillHoles(only, cv::Mat(), cv::Mat(), &d), InvalidArgument);
  const cv::Mat classes(1, 3, CV_8UC1, cv::Scalar(kMismatch));
  EXPECT_THROW(FillHoles({}, cv::Mat(), classes, &d), InvalidArgument);  // colour needs a guide
  EXPECT_THROW(FillHoles({}, Row({1, 2}), classes, &d), InvalidArgument);
  EXPECT_THROW(FillHoles({}, cv::Mat(), cv::Mat(1, 4, CV_8UC1), &d), InvalidArgument);
}

}  // namespace
}  // namespace stereo::refine
