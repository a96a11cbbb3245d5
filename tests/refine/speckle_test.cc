#include <cmath>
#include <vector>

#include <gtest/gtest.h>

#include "stereo/base/error.h"
#include "stereo/core/frame.h"
#include "stereo/refine/speckle.h"
#include "test_util.h"

namespace stereo::refine {
namespace {

using testing::BlockyDisparity;
using testing::SameMap;

// Label propagation (every pixel takes the smallest label of its similar neighbours until
// nothing changes): a different algorithm reaching the same components.
cv::Mat ReferenceSpeckles(int size, float range, const cv::Mat& in) {
  const int w = in.cols, h = in.rows;
  std::vector<int> label(w * h);
  for (int i = 0; i < w * h; ++i) label[i] = i;
  auto similar = [&](int y0, int x0, int y1, int x1) {
    const float a = in.at<float>(y0, x0), b = in.at<float>(y1, x1);
    return !std::isnan(a) && !std::isnan(b) && std::fabs(a - b) <= range;
  };
  bool changed = true;
  while (changed) {
    changed = false;
    for (int y = 0; y < h; ++y) {
      for (int x = 0; x < w; ++x) {
        const int dxs[4] = {-1, 1, 0, 0}, dys[4] = {0, 0, -1, 1};
        for (int k = 0; k < 4; ++k) {
          const int xx = x + dxs[k], yy = y + dys[k];
          if (xx < 0 || xx >= w || yy < 0 || yy >= h || !similar(y, x, yy, xx)) continue;
          if (label[yy * w + xx] < label[y * w + x]) {
            label[y * w + x] = label[yy * w + xx];
            changed = true;
          }
        }
      }
    }
  }
  std::vector<int> count(w * h, 0);
  for (int i = 0; i < w * h; ++i) ++count[label[i]];
  cv::Mat out = in.clone();
  for (int i = 0; i < w * h; ++i) {
    if (count[label[i]] < size) out.at<float>(i / w, i % w) = NAN;
  }
  return out;
}

TEST(Speckle, RemovesFivePixelBlobKeepsFiftyPixelBlob) {
  cv::Mat d(20, 24, CV_32FC1, cv::Scalar(10.0f));
  // 5-pixel plus-shaped blob at d = 30 (one arm 30.5: still the same region with range 1).
  d.at<float>(4, 4) = 30.0f;
  d.at<float>(3, 4) = 30.5f;
  d.at<float>(5, 4) = 30.0f;
  d.at<float>(4, 3) = 30.0f;
  d.at<float>(4, 5) = 30.0f;
  // 50-pixel block at d = 40.
  d(cv::Rect(12, 6, 10, 5)).setTo(40.0f);
  d.at<float>(15, 2) = NAN;  // a hole in the background changes nothing
  cv::Mat outliers(20, 24, CV_8UC1, cv::Scalar(0));
  SpeckleOptions options;
  options.size = 20;
  options.range = 1.0f;
  cv::Mat filtered = d.clone();
  EXPECT_EQ(FilterSpeckles(options, &filtered, &outliers), 5);
  EXPECT_TRUE(std::isnan(filtered.at<float>(4, 4)));
  EXPECT_TRUE(std::isnan(filtered.at<float>(3, 4)));
  EXPECT_EQ(filtered.at<float>(8, 15), 40.0f);
  EXPECT_EQ(filtered.at<float>(0, 0), 10.0f);
  EXPECT_EQ(testing::CountNan(filtered), 6);
  EXPECT_EQ(cv::countNonZero(outliers == kMismatch), 5);
  // size = 50: a region of exactly 50 pixels is not "fewer than 50".
  options.size = 50;
  filtered = d.clone();
  EXPECT_EQ(FilterSpeckles(options, &filtered), 5);
  options.size = 51;
  filtered = d.clone();
  EXPECT_EQ(FilterSpeckles(options, &filtered), 55);
  // range 0.4 splits the 30.5 pixel off the blob; both parts are still removed with size 20.
  options.size = 20;
  options.range = 0.4f;
  filtered = d.clone();
  EXPECT_EQ(FilterSpeckles(options, &filtered), 5);
}

TEST(Speckle, MatchesReferenceOnOddSizes) {
  for (int size : {0, 2, 10, 60, 300}) {
    for (float range : {0.0f, 0.5f, 1.0f, 3.0f}) {
      const cv::Mat d = BlockyDisparity(131, 97, 11);
      cv::Mat fast = d.clone();
      const int removed = FilterSpeckles({size, range}, &fast);
      const cv::Mat slow = ReferenceSpeckles(size, range, d);
      EXPECT_TRUE(SameMap(fast, slow)) << "size " << size << " range " << range;
      EXPECT_EQ(removed, testing::CountNan(fast) - testing::CountNan(d));
      if (size == 10 && range == 1.0f) {
        EXPECT_GT(removed, 50);
      }
    }
  }
}

TEST(Speckle, RejectsBadOptions) {
  std::string error;
  EXPECT_FALSE((SpeckleOptions{-1, 1.0f}.IsValid(&error)));
  EXPECT_NE(error.find("size"), std::string::npos);
  EXPECT_FALSE((SpeckleOptions{10, -0.5f}.IsValid(&error)));
  EXPECT_NE(error.find("range"), std::string::npos);
  cv::Mat wrong_type(4, 4, CV_8UC1);
  EXPECT_THROW(FilterSpeckles({}, &wrong_type), InvalidArgument);
  cv::Mat d(4, 4, CV_32FC1, cv::Scalar(1)), small_outliers(3, 4, CV_8UC1);
  EXPECT_THROW(FilterSpeckles({}, &d, &small_outliers), InvalidArgument);
}

}  // namespace
}  // namespace stereo::refine
