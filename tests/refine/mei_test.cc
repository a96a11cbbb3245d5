// region_voting, interpolate and discontinuity: the Mei et al. 2011 refinement steps.
#include <cmath>
#include <map>
#include <random>
#include <tuple>
#include <vector>

#include <gtest/gtest.h>

#include "stereo/support/cross_arms.h"
#include "stereo/base/error.h"
#include "stereo/core/frame.h"
#include "stereo/base/parallel.h"
#include "stereo/refine/discontinuity.h"
#include "stereo/refine/interpolate.h"
#include "stereo/refine/region_voting.h"
#include "test_util.h"

namespace stereo::refine {
namespace {

using testing::BlockyDisparity;
using testing::RandomDisparity;
using testing::RandomImage;
using testing::SameMap;

// ---- region voting ---------------------------------------------------------------------------

cv::Mat ReferenceVoting(const RegionVotingOptions& o, const support::CrossArms& arms, int min_d,
                        int max_d, const cv::Mat& in, cv::Mat* classes) {
  cv::Mat cur = in.clone();
  for (int it = 0; it < o.iterations; ++it) {
    const cv::Mat prev = cur.clone();
    for (int y = 0; y < in.rows; ++y) {
      for (int x = 0; x < in.cols; ++x) {
        if (!std::isnan(prev.at<float>(y, x))) continue;
        std::map<int, std::pair<int, double>> bins;  // rounded d -> (votes, sum)
        int total = 0;
        for (int yy = y - arms.up.at<short>(y, x); yy <= y + arms.down.at<short>(y, x); ++yy) {
          for (int xx = x - arms.left.at<short>(yy, x); xx <= x + arms.right.at<short>(yy, x); ++xx) {
            const float d = prev.at<float>(yy, xx);
            if (std::isnan(d)) continue;
            const int r = static_cast<int>(std::round(d));
            if (r < min_d || r >= max_d) continue;
            bins[r].first++;
            bins[r].second += d;
            ++total;
          }
        }
        int best = 0, best_votes = -1;
        for (auto& [r, v] : bins) if (v.first > best_votes) { best = r; best_votes = v.first; }
        if (total > o.tau_s && best_votes > o.tau_h * static_cast<double>(total)) {
          cur.at<float>(y, x) = static_cast<float>(bins[best].second / best_votes);
          if (classes) classes->at<unsigned char>(y, x) = kConsistent;
        }
      }
    }
  }
  return cur;
}

TEST(RegionVoting, FillsHoleInsideAUniformRegion) {
  // Uniform image: the arms cover the whole 15x15 map, so every hole sees all valid pixels.
  const Image image = Image::FromMat(cv::Mat(15, 15, CV_8UC1, cv::Scalar(100)), "flat");
  const auto arms = support::ComputeCrossArms(image, {});
  cv::Mat d(15, 15, CV_32FC1, cv::Scalar(5.0f));
  d(cv::Rect(0, 0, 15, 5)).setTo(9.0f);  // 75 votes for 9, 149 for 5 (the hole does not vote)
  d.at<float>(7, 7) = NAN;
  cv::Mat classes(15, 15, CV_8UC1, cv::Scalar(0));
  classes.at<unsigned char>(7, 7) = kMismatch;
  cv::Mat out = d.clone();
  EXPECT_EQ(RegionVoting({}, arms, 0, 16, &out, &classes), 1);
  EXPECT_EQ(out.at<float>(7, 7), 5.0f);
  EXPECT_EQ(classes.at<unsigned char>(7, 7), kConsistent);
  // 149/224 = 0.665 of the votes: not enough for tau_h = 0.7.
  RegionVotingOptions strict;
  strict.tau_h = 0.7f;
  out = d.clone();
  EXPECT_EQ(RegionVoting(strict, arms, 0, 16, &out, nullptr), 0);
  EXPECT_TRUE(std::isnan(out.at<float>(7, 7)));
  // Votes outside [min, max) do not count: with range [0, 6) only the 5s vote.
  strict.tau_h = 0.99f;
  out = d.clone();
  EXPECT_EQ(RegionVoting(strict, arms, 0, 6, &out, nullptr), 1);
  EXPECT_EQ(out.at<float>(7, 7), 5.0f);
}

TEST(RegionVoting, MatchesReferenceOnOddSizes) {
  cv::Mat gray(97, 131, CV_8UC1);
  for (int y = 0; y < 97; ++y)
    for (int x = 0; x < 131; ++x) gray.at<unsigned char>(y, x) = static_cast<unsigned char>(((x / 13) * 37 + (y / 11) * 71) % 256);
  const Image image = Image::FromMat(gray, "blocks");
  const auto arms = support::ComputeCrossArms(image, {});
  for (bool integer : {true, false}) {
    cv::Mat in = RandomDisparity(131, 97, -3.0f, 9.0f, 0.4, integer, 51);
    if (!integer) {
      // Exact halves (also negative ones) round away from zero into their bin.
      for (int i = 0; i < static_cast<int>(in.total()); i += 7) {
        float& v = in.ptr<float>()[i];
        if (!std::isnan(v)) v = std::floor(v) + 0.5f;
      }
    }
    RegionVotingOptions o;
    o.tau_s = 5;
    o.tau_h = 0.1f;
    cv::Mat fast = in.clone(), fast_classes(97, 131, CV_8UC1, cv::Scalar(kMismatch));
    cv::Mat slow_classes = fast_classes.clone();
    const int filled = RegionVoting(o, arms, -3, 9, &fast, &fast_classes);
    const cv::Mat slow = ReferenceVoting(o, arms, -3, 9, in, &slow_classes);
    EXPECT_TRUE(SameMap(fast, slow));
    EXPECT_EQ(cv::countNonZero(fast_classes != slow_classes), 0);
    EXPECT_GT(filled, 1000);
    EXPECT_EQ(filled, testing::CountNan(in) - testing::CountNan(fast));
  }
  {
    // Mei's voting thresholds, a uniform guide with arms of 8 and a 30x30 hole: it takes
    // several rounds to reach the hole's centre.
    const auto wide = support::ComputeCrossArms(
        Image::FromMat(cv::Mat(97, 131, CV_8UC1, cv::Scalar(90)), "flat"), {8, 4, 20.0f, 6.0f});
    cv::Mat in = RandomDisparity(131, 97, 6.0f, 7.9f, 0.2, true, 53);
    in(cv::Rect(20, 10, 30, 30)).setTo(NAN);
    cv::Mat fast = in.clone();
    const int filled = RegionVoting({}, wide, 0, 32, &fast, nullptr);
    EXPECT_TRUE(SameMap(fast, ReferenceVoting({}, wide, 0, 32, in, nullptr)));
    EXPECT_GT(filled, 2000);
    RegionVotingOptions one;
    one.iterations = 1;
    cv::Mat once = in.clone();
    EXPECT_LT(RegionVoting(one, wide, 0, 32, &once, nullptr), filled);
  }
  const cv::Mat in = RandomDisparity(131, 97, 0.0f, 9.0f, 0.4, true, 52);
  cv::Mat a = in.clone(), b = in.clone();
  SetNumThreads(1);
  RegionVoting({}, arms, 0, 9, &a, nullptr);
  SetNumThreads(2);
  RegionVoting({}, arms, 0, 9, &b, nullptr);
  SetNumThreads(-1);
  EXPECT_TRUE(SameMap(a, b));
}

// Wide ranges (130 and 300 bins: the winner scan's blocks and tails), rows narrower and wider
// than a vector block, runs of equal bins and values outside the range.
TEST(RegionVoting, MatchesReferenceWithWideRangesAndRuns) {
  std::mt19937 rng(61);
  for (const auto& [width, height, min_d, max_d] :
       std::vector<std::tuple<int, int, int, int>>{{53, 29, -4, 126}, {7, 11, 0, 300}, {33, 17, 10, 140}}) {
    cv::Mat gray(height, width, CV_8UC1);
    for (int y = 0; y < height; ++y)
      for (int x = 0; x < width; ++x) gray.at<unsigned char>(y, x) = static_cast<unsigned char>(((x / 9) * 53 + (y / 5) * 29) % 256);
    const auto arms = support::ComputeCrossArms(Image::FromMat(gray, "blocks"), {12, 6, 20.0f, 6.0f});
    for (bool integer : {true, false}) {
      // Runs of 1-6 equal values along each row.
      std::uniform_int_distribution<int> level(min_d - 6, max_d + 5), run(1, 6), kind(0, 19);
      cv::Mat in(height, width, CV_32FC1);
      for (int y = 0; y < height; ++y) {
        for (int x = 0; x < width;) {
          const int k = kind(rng);
          float v = static_cast<float>(level(rng));
          if (k < 6) v = NAN;
          if (!integer && k >= 8 && k < 12) v += (k - 10) * 0.25f;  // -0.5, -0.25, 0, 0.25
          for (int n = run(rng); n > 0 && x < width; --n, ++x) in.at<float>(y, x) = v;
        }
      }
      RegionVotingOptions o;
      o.tau_s = 3;
      o.tau_h = 0.2f;
      cv::Mat fast = in.clone(), fast_classes(height, width, CV_8UC1, cv::Scalar(kMismatch));
      cv::Mat slow_classes = fast_classes.clone();
      const int filled = RegionVoting(o, arms, min_d, max_d, &fast, &fast_classes);
      const cv::Mat slow = ReferenceVoting(o, arms, min_d, max_d, in, &slow_classes);
      EXPECT_TRUE(SameMap(fast, slow)) << width << "x" << height << " integer " << integer;
      EXPECT_EQ(cv::countNonZero(fast_classes != slow_classes), 0);
      EXPECT_GT(filled, width * height / 20);
    }
  }
}

// A map taller than two of the vote's row bands (64 rows) with holes across the bands' edges
// that take several rounds to close: a hole's region reads rows of the neighbouring band, and a
// round's changes in one band must reach the next round's regions in the other (the filled rows
// of each band decide which rows' tables and change sums are renewed).
TEST(RegionVoting, MatchesReferenceAcrossRowBands) {
  const auto wide = support::ComputeCrossArms(
      Image::FromMat(cv::Mat(157, 83, CV_8UC1, cv::Scalar(120)), "flat"), {9, 4, 20.0f, 6.0f});
  for (bool integer : {true, false}) {
    cv::Mat in = RandomDisparity(83, 157, 3.0f, 5.9f, 0.25, integer, 57);
    in(cv::Rect(10, 50, 24, 30)).setTo(NAN);   // across rows 63 / 64
    in(cv::Rect(40, 110, 30, 35)).setTo(NAN);  // across rows 127 / 128
    in(cv::Rect(70, 0, 13, 157)).setTo(NAN);   // every band, the right edge
    RegionVotingOptions o;
    o.tau_s = 8;
    o.tau_h = 0.3f;
    o.iterations = 6;
    cv::Mat fast = in.clone(), fast_classes(157, 83, CV_8UC1, cv::Scalar(kOcclusion));
    cv::Mat slow_classes = fast_classes.clone();
    const int filled = RegionVoting(o, wide, 0, 16, &fast, &fast_classes);
    const cv::Mat slow = ReferenceVoting(o, wide, 0, 16, in, &slow_classes);
    EXPECT_TRUE(SameMap(fast, slow)) << "integer " << integer;
    EXPECT_EQ(cv::countNonZero(fast_classes != slow_classes), 0);
    EXPECT_EQ(filled, testing::CountNan(in) - testing::CountNan(fast));
    EXPECT_GT(filled, 2500);
    // More than one round did work: one round alone fills less.
    RegionVotingOptions one = o;
    one.iterations = 1;
    cv::Mat once = in.clone();
    EXPECT_LT(RegionVoting(one, wide, 0, 16, &once, nullptr), filled);
  }
}

// A stage keeps its RegionVotingBuffers between frames, so every matrix the vote reads must be
// written first in each call: buffers of the right size filled with junk (what an earlier frame or
// a fresh allocation may leave) must give the map of fresh buffers.
TEST(RegionVoting, ReusedBuffersHoldingJunkGiveTheSameMap) {
  const auto arms = support::ComputeCrossArms(
      Image::FromMat(cv::Mat(61, 47, CV_8UC1, cv::Scalar(90)), "flat"), {9, 4, 20.0f, 6.0f});
  cv::Mat in = RandomDisparity(47, 61, 2.0f, 7.9f, 0.3, true, 91);
  in(cv::Rect(0, 10, 12, 20)).setTo(NAN);  // regions starting at column 0, filled over rounds
  RegionVotingOptions o;
  o.tau_s = 8;
  o.tau_h = 0.3f;
  o.iterations = 4;
  cv::Mat fresh = in.clone();
  const int filled = RegionVoting(o, arms, 0, 16, &fresh, nullptr);
  ASSERT_GT(filled, 200);
  for (int junk : {0, 7, -12345, 1 << 20}) {
    RegionVotingBuffers buffers;
    for (cv::Mat* m : {&buffers.changed, &buffers.voters}) {
      m->create(61, 48, CV_32SC1);
      m->setTo(junk);
    }
    for (cv::Mat* m : {&buffers.bins, &buffers.run_of, &buffers.run_last, &buffers.run_bin}) {
      m->create(61, 47, CV_32SC1);
      m->setTo(junk);
    }
    cv::Mat reused = in.clone();
    EXPECT_EQ(RegionVoting(o, arms, 0, 16, &reused, nullptr, &buffers), filled) << "junk " << junk;
    EXPECT_TRUE(SameMap(reused, fresh)) << "junk " << junk;
  }
}

TEST(RegionVoting, RejectsBadOptions) {
  std::string error;
  RegionVotingOptions o;
  o.tau_h = 1.0f;
  EXPECT_FALSE(o.IsValid(&error));
  EXPECT_NE(error.find("tau_h"), std::string::npos);
  o = {};
  o.tau_s = -1;
  EXPECT_FALSE(o.IsValid(&error));
  o = {};
  o.iterations = 0;
  EXPECT_FALSE(o.IsValid(&error));
  o = {};
  o.l2 = 40;  // > l1: rejected by the cross-arm rules
  EXPECT_FALSE(o.IsValid(&error));
  support::CrossArms arms;
  cv::Mat d(4, 4, CV_32FC1, cv::Scalar(1));
  EXPECT_THROW(RegionVoting({}, arms, 0, 4, &d, nullptr), InvalidArgument);
}

// ---- interpolate -----------------------------------------------------------------------------

cv::Mat ReferenceInterpolate(const InterpolateOptions& o, const cv::Mat& g, const cv::Mat& classes,
                             const cv::Mat& in) {
  const int dirs[16][2] = {{1, 0}, {2, 1}, {1, 1}, {1, 2}, {0, 1}, {-1, 2}, {-1, 1}, {-2, 1},
                           {-1, 0}, {-2, -1}, {-1, -1}, {-1, -2}, {0, -1}, {1, -2}, {1, -1}, {2, -1}};
  cv::Mat out = in.clone();
  for (int y = 0; y < in.rows; ++y) {
    for (int x = 0; x < in.cols; ++x) {
      if (!std::isnan(in.at<float>(y, x))) continue;
      const int cls = classes.empty() ? static_cast<int>(kOcclusion) : classes.at<unsigned char>(y, x);
      if (o.only_classified && cls == kConsistent) continue;
      float best = NAN, best_c = 0;
      for (auto& dir : dirs) {
        for (int t = 1; t <= o.max_steps; ++t) {
          const int xx = x + t * dir[0], yy = y + t * dir[1];
          if (xx < 0 || yy < 0 || xx >= in.cols || yy >= in.rows) break;
          const float d = in.at<float>(yy, xx);
          if (std::isnan(d)) continue;
          float c = 0;
          for (int k = 0; k < g.channels() && cls == kMismatch; ++k)
            c += std::fabs(g.ptr<float>(y)[x * g.channels() + k] - g.ptr<float>(yy)[xx * g.channels() + k]);
          if (cls == kMismatch) {
            if (std::isnan(best) || c < best_c || (c == best_c && d < best)) { best = d; best_c = c; }
          } else if (std::isnan(best) || d < best) {
            best = d;
          }
          break;
        }
      }
      out.at<float>(y, x) = best;
    }
  }
  return out;
}

TEST(Interpolate, OcclusionTakesLowestMismatchTakesClosestColour) {
  // Left half d = 3 (dark), right half d = 8 (bright); the hole at (4, 4) is bright.
  cv::Mat d(9, 9, CV_32FC1, cv::Scalar(3.0f)), g(9, 9, CV_32FC1, cv::Scalar(10.0f));
  d(cv::Rect(4, 0, 5, 9)).setTo(8.0f);
  g(cv::Rect(4, 0, 5, 9)).setTo(200.0f);
  d.at<float>(4, 4) = NAN;
  cv::Mat occluded = d.clone();
  InterpolateOutliers({}, g, cv::Mat(), &occluded);
  EXPECT_EQ(occluded.at<float>(4, 4), 3.0f);
  cv::Mat classes(9, 9, CV_8UC1, cv::Scalar(kConsistent));
  classes.at<unsigned char>(4, 4) = kMismatch;
  cv::Mat mismatched = d.clone();
  InterpolateOutliers({}, g, classes, &mismatched);
  EXPECT_EQ(mismatched.at<float>(4, 4), 8.0f);
  // An unclassified hole is left alone with only_classified.
  classes.at<unsigned char>(4, 4) = kConsistent;
  InterpolateOptions only;
  only.only_classified = true;
  cv::Mat untouched = d.clone();
  InterpolateOutliers(only, g, classes, &untouched);
  EXPECT_TRUE(std::isnan(untouched.at<float>(4, 4)));
  EXPECT_THROW(InterpolateOutliers(only, g, cv::Mat(), &untouched), InvalidArgument);
}

// Rays longer than an int16 step count (an image 40000 pixels wide): the one valid pixel at
// x = 0 reaches every hole of the row within max_steps, and none beyond it.
TEST(Interpolate, RaysLongerThanInt16Steps) {
  cv::Mat row(1, 40000, CV_32FC1, cv::Scalar(NAN));
  row.at<float>(0, 0) = 5.0f;
  InterpolateOptions far;
  far.max_steps = 100000;
  cv::Mat all = row.clone();
  InterpolateOutliers(far, cv::Mat(), cv::Mat(), &all);
  EXPECT_EQ(testing::CountNan(all), 0);
  EXPECT_EQ(all.at<float>(0, 39999), 5.0f);
  InterpolateOptions near;
  near.max_steps = 1000;
  cv::Mat some = row.clone();
  InterpolateOutliers(near, cv::Mat(), cv::Mat(), &some);
  EXPECT_EQ(testing::CountNan(some), 40000 - 1001);
  EXPECT_EQ(some.at<float>(0, 1000), 5.0f);
  EXPECT_TRUE(std::isnan(some.at<float>(0, 1001)));
}

TEST(Interpolate, MatchesReferenceOnOddSizes) {
  const cv::Mat in = RandomDisparity(131, 97, -5.0f, 30.0f, 0.6, false, 61);
  cv::Mat classes(97, 131, CV_8UC1);
  std::mt19937 rng(62);
  for (int y = 0; y < 97; ++y)
    for (int x = 0; x < 131; ++x) classes.at<unsigned char>(y, x) = rng() % 3;
  for (int channels : {1, 3}) {
    const cv::Mat g = RandomImage(131, 97, channels, 63);
    for (int steps : {1, 3, 1000}) {
      for (bool only : {false, true}) {
        InterpolateOptions o{steps, only};
        cv::Mat fast = in.clone();
        InterpolateOutliers(o, g, classes, &fast);
        EXPECT_TRUE(SameMap(fast, ReferenceInterpolate(o, g, classes, in)));
      }
    }
  }
  cv::Mat a = in.clone(), b = in.clone();
  const cv::Mat g = RandomImage(131, 97, 3, 64);
  SetNumThreads(1);
  InterpolateOutliers({}, g, classes, &a);
  SetNumThreads(2);
  InterpolateOutliers({}, g, classes, &b);
  SetNumThreads(-1);
  EXPECT_TRUE(SameMap(a, b));
  EXPECT_EQ(testing::CountNan(a), 0);
  // A single valid pixel: only the pixels on its 16 rays see it.
  cv::Mat lonely(97, 131, CV_32FC1, cv::Scalar(NAN));
  lonely.at<float>(40, 60) = 7.0f;
  cv::Mat filled = lonely.clone();
  InterpolateOutliers({}, cv::Mat(), cv::Mat(), &filled);
  EXPECT_TRUE(SameMap(filled, ReferenceInterpolate({}, g, cv::Mat(), lonely)));
  EXPECT_EQ(filled.at<float>(40, 0), 7.0f);
  EXPECT_EQ(filled.at<float>(20, 20), 7.0f);  // (60, 40) - 20 * (2, 1)
  EXPECT_TRUE(std::isnan(filled.at<float>(41, 0)));
  std::string error;
  EXPECT_FALSE((InterpolateOptions{0, false}.IsValid(&error)));
  EXPECT_NE(error.find("max_steps"), std::string::npos);
}

// ---- discontinuity ---------------------------------------------------------------------------

cv::Mat ReferenceDiscontinuity(float t, const CostVolume& cost, const cv::Mat& in) {
  const bool low = cost.polarity() == Polarity::kCost;
  auto cost_at = [&](int y, int x, float d, double* c) {
    const int k = static_cast<int>(std::round(d)) - cost.min_disparity();
    if (k < 0 || k >= cost.num_disparities()) return false;
    *c = cost.Get(y, x, k);
    return true;
  };
  cv::Mat cur = in.clone();
  for (int pass = 0; pass < 2; ++pass) {
    const cv::Mat prev = cur.clone();
    const int dx = pass == 0 ? 1 : 0, dy = pass == 0 ? 0 : 1;
    for (int y = 0; y < in.rows; ++y) {
      for (int x = 0; x < in.cols; ++x) {
        const float d = prev.at<float>(y, x);
        if (std::isnan(d)) continue;
        double best;
        if (!cost_at(y, x, d, &best)) best = cost.WorstValue();
        float best_d = d;
        for (int s = -1; s <= 1; s += 2) {
          const int xx = x + s * dx, yy = y + s * dy;
          if (xx < 0 || yy < 0 || xx >= in.cols || yy >= in.rows) continue;
          const float e = prev.at<float>(yy, xx);
          double c;
          if (std::isnan(e) || !(std::fabs(e - d) > t) || !cost_at(y, x, e, &c)) continue;
          if (low ? c < best : c > best) { best = c; best_d = e; }
        }
        cur.at<float>(y, x) = best_d;
      }
    }
  }
  return cur;
}

TEST(Discontinuity, MovesEdgeToTheBetterCostAndHonoursPolarity) {
  // One row: d = 2 2 2 6 6 6; pixel 2's cost prefers 6, so the edge moves left by one.
  cv::Mat d(1, 6, CV_32FC1, cv::Scalar(2.0f));
  d(cv::Rect(3, 0, 3, 1)).setTo(6.0f);
  CostVolume cost(6, 1, 0, 8, CostType::kF32, Polarity::kCost);
  cost.Fill(10.0);
  cost.at<float>(0, 2, 6) = 1.0f;
  cv::Mat out = d.clone();
  AdjustDiscontinuities({}, cost, &out);
  const float expected[6] = {2, 2, 6, 6, 6, 6};
  for (int x = 0; x < 6; ++x) EXPECT_EQ(out.at<float>(0, x), expected[x]) << x;
  // As a similarity (higher is better) pixel 2 keeps 2 (its own 10 beats 1 for d = 6), and
  // pixel 3 (own 10) moves to 2 because its similarity at d = 2 is 50.
  CostVolume similarity(6, 1, 0, 8, CostType::kF32, Polarity::kSimilarity);
  similarity.Fill(10.0);
  similarity.at<float>(0, 2, 6) = 1.0f;
  similarity.at<float>(0, 3, 2) = 50.0f;
  out = d.clone();
  AdjustDiscontinuities({}, similarity, &out);
  const float expected_similarity[6] = {2, 2, 2, 2, 6, 6};
  for (int x = 0; x < 6; ++x) EXPECT_EQ(out.at<float>(0, x), expected_similarity[x]) << x;
}

TEST(Discontinuity, MatchesReferenceOnOddSizes) {
  // uint8 (generic reads) and float32 (the direct-read path) volumes.
  for (const auto& [polarity, type] : {std::pair{Polarity::kCost, CostType::kU8},
                                       std::pair{Polarity::kSimilarity, CostType::kU8},
                                       std::pair{Polarity::kCost, CostType::kF32},
                                       std::pair{Polarity::kSimilarity, CostType::kF32}}) {
    CostVolume cost(131, 97, -2, 13, type, polarity);
    std::mt19937 rng(71);
    for (size_t i = 0; i < cost.num_elements(); ++i) {
      if (type == CostType::kU8) cost.data<uint8_t>()[i] = rng() % 64;
      else cost.data<float>()[i] = static_cast<float>(rng() % 64) * 0.37f;
    }
    const cv::Mat in = RandomDisparity(131, 97, -4.0f, 13.0f, 0.1, false, 72);  // some out of range
    for (float t : {0.0f, 1.0f, 4.0f}) {
      cv::Mat fast = in.clone();
      AdjustDiscontinuities({t}, cost, &fast);
      const cv::Mat slow = ReferenceDiscontinuity(t, cost, in);
      EXPECT_TRUE(SameMap(fast, slow)) << "t " << t;
      EXPECT_GT(cv::countNonZero(fast != in), 1000);
    }
    cv::Mat a = in.clone(), b = in.clone();
    SetNumThreads(1);
    AdjustDiscontinuities({}, cost, &a);
    SetNumThreads(2);
    AdjustDiscontinuities({}, cost, &b);
    SetNumThreads(-1);
    EXPECT_TRUE(SameMap(a, b));
  }
  // Rows narrower than and just past one 16-pixel block (the AVX-512 edge scan's tails; the
  // suite runs again under STEREO_SIMD=scalar), values outside the range among them.
  for (const int width : {7, 17, 33}) {
    CostVolume cost(width, 9, 0, 8, CostType::kF32, Polarity::kCost);
    std::mt19937 rng(73);
    for (size_t i = 0; i < cost.num_elements(); ++i) cost.data<float>()[i] = static_cast<float>(rng() % 50);
    cv::Mat in = RandomDisparity(width, 9, -2.0f, 10.0f, 0.15, false, 74);
    cv::Mat fast = in.clone();
    AdjustDiscontinuities({1.0f}, cost, &fast);
    EXPECT_TRUE(SameMap(fast, ReferenceDiscontinuity(1.0f, cost, in))) << "width " << width;
    EXPECT_GT(cv::countNonZero(fast != in), 3) << "width " << width;
  }
  std::string error;
  EXPECT_FALSE((DiscontinuityOptions{-1.0f}.IsValid(&error)));
  cv::Mat d(4, 4, CV_32FC1, cv::Scalar(1));
  EXPECT_THROW(AdjustDiscontinuities({}, CostVolume(), &d), InvalidArgument);
  EXPECT_THROW(AdjustDiscontinuities({}, CostVolume(5, 4, 0, 4, CostType::kF32, Polarity::kCost), &d),
               InvalidArgument);
}

}  // namespace
}  // namespace stereo::refine
