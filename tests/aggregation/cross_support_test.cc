#include "stereo/aggregation/cross_support.h"

#include <algorithm>
#include <cmath>
#include <random>
#include <vector>

#include <gtest/gtest.h>

#include "stereo/base/error.h"
#include "stereo/base/parallel.h"

namespace stereo::aggregation {
namespace {

// Piecewise-constant colour image with noise, so arms have many different lengths.
Image MakeImage(int width, int height, int channels, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> noise(-3.0f, 3.0f);
  cv::Mat m(height, width, channels == 3 ? CV_32FC3 : CV_32FC1);
  for (int y = 0; y < height; ++y) {
    for (int x = 0; x < width; ++x) {
      for (int c = 0; c < channels; ++c) {
        const float base = static_cast<float>(((x / 13 + y / 9) * (40 + 30 * c)) % 256);
        m.ptr<float>(y)[x * channels + c] = std::clamp(base + noise(rng), 0.0f, 255.0f);
      }
    }
  }
  Image image;
  image.pixels = m;
  return image;
}

float Dc(const cv::Mat& m, int y0, int x0, int y1, int x1) {
  float d = 0.0f;
  for (int c = 0; c < m.channels(); ++c) {
    d = std::max(d, std::fabs(m.ptr<float>(y0)[x0 * m.channels() + c] - m.ptr<float>(y1)[x1 * m.channels() + c]));
  }
  return d;
}

// Textbook: the arm is the largest k such that every pixel 1..k satisfies the three rules.
int NaiveArm(const cv::Mat& m, int y, int x, int dy, int dx, const CrossArmOptions& o) {
  int k = 0;
  while (true) {
    const int n = k + 1, qy = y + dy * n, qx = x + dx * n;
    if (qy < 0 || qy >= m.rows || qx < 0 || qx >= m.cols || n > o.l1) break;
    const bool rule1 = Dc(m, y, x, qy, qx) < o.tau1 && Dc(m, qy, qx, qy - dy, qx - dx) < o.tau1;
    const bool rule3 = n <= o.l2 || Dc(m, y, x, qy, qx) < o.tau2;
    if (!rule1 || !rule3) break;
    k = n;
  }
  return k;
}

TEST(CrossArms, MatchesNaiveRulesOnOddSizes) {
  for (int channels : {1, 3}) {
    const Image image = MakeImage(131, 97, channels, 7 + channels);
    CrossArmOptions o;
    o.l1 = 21;
    o.l2 = 9;
    o.tau1 = 20.0f;
    o.tau2 = 5.0f;
    const CrossArms arms = ComputeCrossArms(image, o);
    ASSERT_EQ(arms.left.type(), CV_16SC1);
    ASSERT_EQ(arms.left.rows, 97);
    ASSERT_EQ(arms.left.cols, 131);
    int mismatches = 0, distinct_long = 0;
    for (int y = 0; y < 97; ++y) {
      for (int x = 0; x < 131; ++x) {
        mismatches += arms.left.at<int16_t>(y, x) != NaiveArm(image.pixels, y, x, 0, -1, o);
        mismatches += arms.right.at<int16_t>(y, x) != NaiveArm(image.pixels, y, x, 0, 1, o);
        mismatches += arms.up.at<int16_t>(y, x) != NaiveArm(image.pixels, y, x, -1, 0, o);
        mismatches += arms.down.at<int16_t>(y, x) != NaiveArm(image.pixels, y, x, 1, 0, o);
        distinct_long += arms.right.at<int16_t>(y, x) > o.l2;
      }
    }
    EXPECT_EQ(mismatches, 0);
    EXPECT_EQ(arms.left.at<int16_t>(0, 0), 0);   // image border
    EXPECT_EQ(arms.up.at<int16_t>(0, 50), 0);
    EXPECT_GT(distinct_long, 100);  // the tau2 rule was exercised
  }
}

// Widths below 8 (scalar path), 8 to 15 (8-pixel blocks, the last one overlapping its
// neighbour), 16 and above (16-pixel blocks on AVX-512, likewise), gray and colour; l1 longer
// than the image and l2 = 0 (the tau2 rule from the first step).
TEST(CrossArms, MatchesNaiveRulesOnNarrowAndBlockEdgeWidths) {
  for (int width : {1, 5, 7, 8, 9, 15, 16, 17, 23, 31, 33}) {
    for (int channels : {1, 3}) {
      const Image image = MakeImage(width, 13, channels, 100 + width * channels);
      for (int l2 : {0, 3}) {
        CrossArmOptions o;
        o.l1 = 30;
        o.l2 = l2;
        o.tau1 = 25.0f;
        o.tau2 = 6.0f;
        const CrossArms arms = ComputeCrossArms(image, o);
        int mismatches = 0;
        for (int y = 0; y < 13; ++y) {
          for (int x = 0; x < width; ++x) {
            mismatches += arms.left.at<int16_t>(y, x) != NaiveArm(image.pixels, y, x, 0, -1, o);
            mismatches += arms.right.at<int16_t>(y, x) != NaiveArm(image.pixels, y, x, 0, 1, o);
            mismatches += arms.up.at<int16_t>(y, x) != NaiveArm(image.pixels, y, x, -1, 0, o);
            mismatches += arms.down.at<int16_t>(y, x) != NaiveArm(image.pixels, y, x, 1, 0, o);
          }
        }
        EXPECT_EQ(mismatches, 0) << "width " << width << " channels " << channels << " l2 " << l2;
      }
    }
  }
}

// Whole-number images (8-bit sources; the byte kernels for widths >= 64 on AVX-512, >= 32 on
// AVX2): widths around their 32- and 64-pixel blocks, integer and fractional thresholds, tau2 above tau1, l2 = 0, and arms longer
// than 255 (l1 = 400 on a smooth ramp); one fractional value sends the image to the float kernel.
TEST(CrossArms, MatchesNaiveRulesOnWholeNumberImages) {
  struct Case {
    int width, height, channels, l1, l2;
    float tau1, tau2;
  };
  for (const Case& t : std::vector<Case>{{32, 9, 3, 20, 5, 20.0f, 6.0f}, {47, 11, 1, 34, 17, 15.0f, 5.0f},
                                         {64, 21, 3, 34, 17, 20.0f, 6.0f}, {65, 19, 1, 21, 0, 20.5f, 6.5f},
                                         {131, 23, 3, 30, 9, 10.0f, 30.0f}, {200, 9, 3, 7, 3, 20.0f, 6.0f},
                                         {127, 70, 1, 60, 5, 255.5f, 0.5f}, {450, 6, 3, 400, 300, 9.0f, 8.0f}}) {
    for (bool fractional : {false, true}) {
      Image image = MakeImage(t.width, t.height, t.channels, 11 + t.width);
      cv::Mat& m = image.pixels;
      for (int y = 0; y < m.rows; ++y) {
        float* row = m.ptr<float>(y);
        for (int i = 0; i < m.cols * t.channels; ++i) {
          // The long-arm case: a ramp of one level per 50 pixels, so arms pass 255 pixels.
          row[i] = t.l1 > 255 ? static_cast<float>((i / t.channels) / 50 + y) : std::round(row[i]);
        }
      }
      if (fractional) m.ptr<float>(t.height / 2)[t.channels * (t.width / 2)] += 0.5f;
      CrossArmOptions o;
      o.l1 = t.l1;
      o.l2 = t.l2;
      o.tau1 = t.tau1;
      o.tau2 = t.tau2;
      const CrossArms arms = ComputeCrossArms(image, o);
      int mismatches = 0, longest = 0;
      for (int y = 0; y < t.height; ++y) {
        for (int x = 0; x < t.width; ++x) {
          mismatches += arms.left.at<int16_t>(y, x) != NaiveArm(m, y, x, 0, -1, o);
          mismatches += arms.right.at<int16_t>(y, x) != NaiveArm(m, y, x, 0, 1, o);
          mismatches += arms.up.at<int16_t>(y, x) != NaiveArm(m, y, x, -1, 0, o);
          mismatches += arms.down.at<int16_t>(y, x) != NaiveArm(m, y, x, 1, 0, o);
          longest = std::max<int>(longest, arms.right.at<int16_t>(y, x));
        }
      }
      EXPECT_EQ(mismatches, 0) << "width " << t.width << " channels " << t.channels << " fractional " << fractional;
      if (t.l1 > 255) {
        EXPECT_GT(longest, 255);
      }
    }
  }
}

TEST(CrossArms, UniformImageGivesMaximumArmsClippedByBorders) {
  Image image;
  image.pixels = cv::Mat(40, 50, CV_32FC1, cv::Scalar(100.0f));
  CrossArmOptions o;  // l1 = 34
  const CrossArms arms = ComputeCrossArms(image, o);
  EXPECT_EQ(arms.left.at<int16_t>(10, 45), 34);
  EXPECT_EQ(arms.right.at<int16_t>(10, 45), 4);
  EXPECT_EQ(arms.up.at<int16_t>(10, 45), 10);
  EXPECT_EQ(arms.down.at<int16_t>(10, 45), 29);
}

TEST(CrossArms, StepEdgeStopsArmsAndThreadsDoNotMatter) {
  const Image image = MakeImage(131, 97, 3, 3);
  CrossArms one, two;
  SetNumThreads(1);
  one = ComputeCrossArms(image, {});
  SetNumThreads(2);
  two = ComputeCrossArms(image, {});
  SetNumThreads(-1);
  EXPECT_EQ(cv::norm(one.left, two.left, cv::NORM_INF), 0.0);
  EXPECT_EQ(cv::norm(one.down, two.down, cv::NORM_INF), 0.0);

  cv::Mat step(5, 20, CV_32FC1, cv::Scalar(0.0f));
  step.colRange(10, 20).setTo(200.0f);
  Image s;
  s.pixels = step;
  const CrossArms a = ComputeCrossArms(s, {});
  EXPECT_EQ(a.right.at<int16_t>(2, 5), 4);  // stops at x = 9, before the edge
  EXPECT_EQ(a.left.at<int16_t>(2, 10), 0);
}

TEST(CrossArms, RejectsInvalidOptions) {
  std::string error;
  CrossArmOptions o;
  o.l2 = 40;
  EXPECT_FALSE(o.IsValid(&error));
  EXPECT_NE(error.find("l2"), std::string::npos);
  o = {};
  o.l1 = 0;
  EXPECT_FALSE(o.IsValid(&error));
  o = {};
  o.tau2 = -1.0f;
  EXPECT_FALSE(o.IsValid(&error));
  EXPECT_THROW(ComputeCrossArms(Image{}, {}), InvalidArgument);
  Image image;
  image.pixels = cv::Mat(3, 3, CV_32FC1, cv::Scalar(0.0f));
  EXPECT_THROW(ComputeCrossArms(image, o), InvalidArgument);
}

}  // namespace
}  // namespace stereo::aggregation
