#include <algorithm>
#include <cmath>
#include <vector>

#include <gtest/gtest.h>

#include "stereo/base/error.h"
#include "stereo/base/parallel.h"
#include "stereo/refine/median.h"
#include "stereo/refine/weighted_median.h"
#include "refine_reference.h"
#include "test_util.h"

namespace stereo::refine {
namespace {

using testing::BlockyDisparity;
using testing::RandomImage;
using testing::ReferenceMedian;
using testing::SameMap;

// Same definition as weighted_median.h, written as plainly as possible (insertion sort).
cv::Mat ReferenceWeightedMedian(const WeightedMedianOptions& o, const cv::Mat& g, const cv::Mat& in) {
  cv::Mat out(in.size(), CV_32FC1);
  const int ch = g.channels(), r = o.radius;
  for (int y = 0; y < in.rows; ++y) {
    for (int x = 0; x < in.cols; ++x) {
      if (!o.fill_holes && std::isnan(in.at<float>(y, x))) { out.at<float>(y, x) = NAN; continue; }
      std::vector<std::pair<float, double>> s;
      for (int yy = y - r; yy <= y + r; ++yy) {
        for (int xx = x - r; xx <= x + r; ++xx) {
          if (yy < 0 || yy >= in.rows || xx < 0 || xx >= in.cols || std::isnan(in.at<float>(yy, xx))) continue;
          double c2 = 0;
          for (int c = 0; c < ch; ++c) {
            const double diff = static_cast<double>(g.ptr<float>(yy)[xx * ch + c]) - g.ptr<float>(y)[x * ch + c];
            c2 += diff * diff;
          }
          const double s2 = (xx - x) * (xx - x) + (yy - y) * (yy - y);
          const double w = std::exp(-c2 * (1.0 / (2.0 * o.sigma_color * o.sigma_color)) -
                                    s2 * (1.0 / (2.0 * o.sigma_space * o.sigma_space)));
          auto item = std::make_pair(in.at<float>(yy, xx), w);
          size_t pos = s.size();
          s.push_back(item);
          while (pos > 0 && item < s[pos - 1]) { s[pos] = s[pos - 1]; --pos; }
          s[pos] = item;
        }
      }
      float m = NAN;
      double total = 0, cum = 0;
      for (auto& e : s) total += e.second;
      for (auto& e : s) { cum += e.second; if (2 * cum >= total) { m = e.first; break; } }
      out.at<float>(y, x) = m;
    }
  }
  return out;
}

TEST(Median, HandMadeFiveByFive) {
  cv::Mat d(5, 5, CV_32FC1);
  for (int i = 0; i < 25; ++i) d.at<float>(i / 5, i % 5) = static_cast<float>(i + 1);
  cv::Mat m = MedianFilter({3, false}, d);
  EXPECT_EQ(m.at<float>(2, 2), 13.0f);
  EXPECT_EQ(m.at<float>(0, 0), 4.0f);   // {1, 2, 6, 7}: (2 + 6) / 2
  EXPECT_EQ(m.at<float>(4, 2), 20.5f);  // {17, 18, 19, 22, 23, 24}: (19 + 22) / 2
  d.at<float>(1, 1) = NAN;
  m = MedianFilter({3, false}, d);
  EXPECT_EQ(m.at<float>(2, 2), 13.5f);  // {8, 9, 12, 13, 14, 17, 18, 19}
  EXPECT_TRUE(std::isnan(m.at<float>(1, 1)));
  m = MedianFilter({3, true}, d);
  EXPECT_EQ(m.at<float>(1, 1), 7.0f);   // {1, 2, 3, 6, 8, 11, 12, 13}: (6 + 8) / 2
  m = MedianFilter({5, false}, d);
  EXPECT_EQ(m.at<float>(2, 2), 13.5f);  // 1..25 without 7: (13 + 14) / 2
  EXPECT_EQ(m.at<float>(0, 0), 7.0f);   // {1, 2, 3, 6, 8, 11, 12, 13}: (6 + 8) / 2
}

TEST(Median, MatchesReferenceOnOddSizes) {
  const cv::Mat d = BlockyDisparity(131, 97, 31);
  for (int k : {3, 5}) {
    for (bool fill : {false, true}) {
      EXPECT_TRUE(SameMap(MedianFilter({k, fill}, d), ReferenceMedian(k, fill, d)))
          << "k " << k << " fill " << fill;
    }
  }
  SetNumThreads(1);
  const cv::Mat a = MedianFilter({5, true}, d);
  SetNumThreads(2);
  const cv::Mat b = MedianFilter({5, true}, d);
  SetNumThreads(-1);
  EXPECT_TRUE(SameMap(a, b));
  EXPECT_LT(testing::CountNan(MedianFilter({3, true}, d)), testing::CountNan(d) / 20);
}

// Dense maps take the selection networks (8 pixels per block with AVX2, 16 with AVX-512; the
// suite reruns under STEREO_SIMD=avx2 and scalar); a few NaN values (those blocks then go pixel
// by pixel) and widths around both block sizes check the seams.
TEST(Median, DenseMapsMatchReferenceAcrossBlockSeams) {
  for (int width : {9, 12, 13, 20, 21, 23, 24, 37, 131}) {
    cv::Mat d = testing::RandomDisparity(width, 23, -4.0f, 60.0f, 0.0, false, 40 + width);
    cv::Mat sparse = d.clone();
    sparse.at<float>(5, width / 2) = NAN;
    sparse.at<float>(11, width - 1) = NAN;
    sparse.at<float>(17, 0) = NAN;
    for (int k : {3, 5}) {
      for (bool fill : {false, true}) {
        EXPECT_TRUE(SameMap(MedianFilter({k, fill}, d), ReferenceMedian(k, fill, d)))
            << "dense width " << width << " k " << k << " fill " << fill;
        EXPECT_TRUE(SameMap(MedianFilter({k, fill}, sparse), ReferenceMedian(k, fill, sparse)))
            << "sparse width " << width << " k " << k << " fill " << fill;
      }
    }
  }
}

TEST(Median, RejectsBadOptions) {
  std::string error;
  for (int k : {-3, 0, 1, 2, 4, 7}) {
    EXPECT_FALSE((MedianOptions{k, false}.IsValid(&error))) << k;
    EXPECT_NE(error.find("3 or 5"), std::string::npos);
  }
  EXPECT_THROW(MedianFilter({4, false}, cv::Mat(3, 3, CV_32FC1)), InvalidArgument);
  EXPECT_THROW(MedianFilter({3, false}, cv::Mat()), InvalidArgument);
}

TEST(WeightedMedian, MatchesReferenceOnOddSizes) {
  const cv::Mat d = BlockyDisparity(131, 97, 41);
  for (int channels : {1, 3}) {
    const cv::Mat g = RandomImage(131, 97, channels, 42);
    for (bool fill : {false, true}) {
      WeightedMedianOptions o;
      o.radius = 3;
      o.sigma_color = 30.0f;
      o.sigma_space = 2.5f;
      o.fill_holes = fill;
      EXPECT_TRUE(SameMap(WeightedMedianFilter(o, g, d), ReferenceWeightedMedian(o, g, d)));
    }
  }
  const cv::Mat g = RandomImage(131, 97, 3, 43);
  SetNumThreads(1);
  const cv::Mat a = WeightedMedianFilter({}, g, d);
  SetNumThreads(2);
  const cv::Mat b = WeightedMedianFilter({}, g, d);
  SetNumThreads(-1);
  EXPECT_TRUE(SameMap(a, b));
}

TEST(WeightedMedian, FollowsTheGuideEdge) {
  // Guide: dark left half, bright right half. Disparity: 3 on the left, 9 on the right, but the
  // disparity edge is two columns too far right. The guided median puts it back on the image edge;
  // a plain median could not.
  cv::Mat g(21, 21, CV_32FC1, cv::Scalar(20.0f));
  g(cv::Rect(10, 0, 11, 21)).setTo(200.0f);
  cv::Mat d(21, 21, CV_32FC1, cv::Scalar(3.0f));
  d(cv::Rect(12, 0, 9, 21)).setTo(9.0f);
  WeightedMedianOptions o;
  o.radius = 4;
  const cv::Mat out = WeightedMedianFilter(o, g, d);
  EXPECT_EQ(out.at<float>(10, 9), 3.0f);
  EXPECT_EQ(out.at<float>(10, 10), 9.0f);
  EXPECT_EQ(out.at<float>(10, 11), 9.0f);
  EXPECT_EQ(out.at<float>(10, 14), 9.0f);
  // With a uniform guide and huge sigma_space all weights are ~1: the lower median.
  o.sigma_space = 1e4f;
  const cv::Mat flat = WeightedMedianFilter(o, cv::Mat(21, 21, CV_32FC1, cv::Scalar(0.0f)), d);
  EXPECT_EQ(flat.at<float>(10, 11), 3.0f);  // 45 of 81 neighbours say 3
}

TEST(WeightedMedian, RejectsBadOptions) {
  std::string error;
  WeightedMedianOptions o;
  o.radius = 0;
  EXPECT_FALSE(o.IsValid(&error));
  EXPECT_NE(error.find("r must"), std::string::npos);
  o = {};
  o.sigma_color = 0.0f;
  EXPECT_FALSE(o.IsValid(&error));
  o = {};
  o.sigma_space = -1.0f;
  EXPECT_FALSE(o.IsValid(&error));
  EXPECT_THROW(WeightedMedianFilter({}, cv::Mat(4, 5, CV_32FC1), cv::Mat(4, 4, CV_32FC1)), InvalidArgument);
  EXPECT_THROW(WeightedMedianFilter({}, cv::Mat(4, 4, CV_8UC1), cv::Mat(4, 4, CV_32FC1)), InvalidArgument);
}

}  // namespace
}  // namespace stereo::refine
