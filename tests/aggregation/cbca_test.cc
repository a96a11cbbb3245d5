#include "stereo/aggregation/cbca.h"

#include <cfloat>
#include <cmath>
#include <cstring>

#include <gtest/gtest.h>

#include "stereo/aggregation/box.h"
#include "stereo/base/error.h"
#include "stereo/base/parallel.h"
#include "test_volumes.h"
#include "volume_digest.h"

namespace stereo::aggregation {
namespace {

using testing::BlockyImage;
using testing::RandomVolume;
using testing::VolumeDigest;

// Direct sums over the explicit support of every pixel, in double.
std::vector<double> NaiveCbca(const CostVolume& in, const Image& left, const Image& right,
                              const CbcaOptions& o) {
  const int w = in.width(), h = in.height(), nd = in.num_disparities(), dmin = in.min_disparity();
  const CrossArms la = ComputeCrossArms(left, o.arms()), ra = ComputeCrossArms(right, o.arms());
  auto arm = [&](const cv::Mat& l, const cv::Mat& r, int y, int x, int k) {
    int a = l.at<int16_t>(y, x);
    const int xr = x - dmin - k;
    if (o.use_right && xr >= 0 && xr < w) a = std::min<int>(a, r.at<int16_t>(y, xr));
    return a;
  };
  auto at = [&](int y, int x, int k) { return (static_cast<size_t>(y) * w + x) * nd + k; };
  std::vector<double> cur(in.num_elements());
  std::vector<bool> ok(cur.size());
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x)
      for (int k = 0; k < nd; ++k) {
        cur[at(y, x, k)] = in.Get(y, x, k);
        ok[at(y, x, k)] = in.Get(y, x, k) != in.WorstValue();
      }
  for (int it = 0; it < o.iterations; ++it) {
    std::vector<double> next(cur.size());
    std::vector<bool> next_ok(cur.size());
    for (int y = 0; y < h; ++y)
      for (int x = 0; x < w; ++x)
        for (int k = 0; k < nd; ++k) {
          double sum = 0;
          long count = 0;
          auto add = [&](int yy, int xx) {
            if (ok[at(yy, xx, k)]) {
              sum += cur[at(yy, xx, k)];
              ++count;
            }
          };
          if (it % 2 == 0) {  // vertical segment of p, horizontal segment of each of its pixels
            for (int yy = y - arm(la.up, ra.up, y, x, k); yy <= y + arm(la.down, ra.down, y, x, k); ++yy)
              for (int xx = x - arm(la.left, ra.left, yy, x, k); xx <= x + arm(la.right, ra.right, yy, x, k); ++xx)
                add(yy, xx);
          } else {
            for (int xx = x - arm(la.left, ra.left, y, x, k); xx <= x + arm(la.right, ra.right, y, x, k); ++xx)
              for (int yy = y - arm(la.up, ra.up, y, xx, k); yy <= y + arm(la.down, ra.down, y, xx, k); ++yy)
                add(yy, xx);
          }
          next[at(y, x, k)] = count > 0 ? sum / count : FLT_MAX;
          next_ok[at(y, x, k)] = count > 0;
        }
    cur.swap(next);
    ok.swap(next_ok);
  }
  return cur;
}

CbcaOptions SmallArms() {
  CbcaOptions o;
  o.l1 = 5;
  o.l2 = 2;
  o.tau1 = 25.0f;
  o.tau2 = 8.0f;
  return o;
}

TEST(Cbca, MatchesExplicitSupportSumsOnOddSizes) {
  const Image left = BlockyImage(37, 23, 3, 1), right = BlockyImage(37, 23, 3, 2);
  for (bool use_right : {true, false}) {
    for (int iterations : {1, 3}) {
      CbcaOptions o = SmallArms();
      o.use_right = use_right;
      o.iterations = iterations;
      for (const CostVolume& in : {RandomVolume<float>(37, 23, -2, 7, 2.0, 3, 0.1),
                                   RandomVolume<uint8_t>(37, 23, 3, 9, 80, 4, 0.3)}) {
        CostVolume out;
        AggregateCbca(Context{}, in, left, right, o, &out);
        ASSERT_EQ(out.type(), CostType::kF32);
        const std::vector<double> ref = NaiveCbca(in, left, right, o);
        double err = 0;
        int empty = 0;
        for (size_t i = 0; i < ref.size(); ++i) {
          const double got = out.data<float>()[i];
          if (ref[i] == FLT_MAX) {
            ++empty;
            err = std::max(err, got == static_cast<double>(FLT_MAX) ? 0.0 : 1e30);
          } else {
            err = std::max(err, std::fabs(got - ref[i]) / std::max(1.0, std::fabs(ref[i])));
          }
        }
        EXPECT_LT(err, 1e-5) << "use_right=" << use_right << " iterations=" << iterations;
        EXPECT_LT(empty, static_cast<int>(ref.size()));
      }
    }
  }
}

TEST(Cbca, UniformImageOnePassIsTheBoxFilterOfRadiusL1) {
  Image flat;
  flat.pixels = cv::Mat(29, 41, CV_32FC1, cv::Scalar(77.0f));
  CbcaOptions o = SmallArms();
  o.iterations = 1;
  o.use_right = false;  // the right image's arms are clipped at its own border near x - d = 0
  const CostVolume in = RandomVolume<float>(41, 29, 0, 5, 10.0, 9, 0.0);
  CostVolume cbca, box;
  AggregateCbca(Context{}, in, flat, flat, o, &cbca);
  AggregateBox(Context{}, in, BoxOptions{o.l1}, &box);
  double err = 0;
  for (size_t i = 0; i < in.num_elements(); ++i) {
    const double e = std::fabs(cbca.data<float>()[i] - box.data<float>()[i]);
    err = std::max(err, e);
  }
  EXPECT_LT(err, 1e-5);
}

// The exact floats of the double prefix-sum implementation the SIMD kernels replaced (digests
// recorded from it): every path (STEREO_SIMD reruns) must reproduce them bit for bit. The
// widths of D cover whole 16-lane blocks, tails and a negative minimum disparity; l1 = 130 takes
// the 16-bit count path.
TEST(Cbca, ReproducesTheEarlierFloatsBitForBit) {
  struct Case {
    int w, h, dmin, nd, l1, iterations;
    bool use_right;
    uint64_t digest;
  };
  const Case cases[] = {
      {61, 29, -3, 70, 7, 4, true, 17645420944185719425ull},
      {61, 29, 0, 37, 7, 3, false, 2508685357263391628ull},
      {45, 33, 2, 16, 5, 2, true, 13088101782132366034ull},
      {140, 9, 0, 21, 130, 2, true, 1102592693929537489ull},
  };
  for (const Case& c : cases) {
    const Image left = BlockyImage(c.w, c.h, 3, 11), right = BlockyImage(c.w, c.h, 3, 12);
    CbcaOptions o;
    o.l1 = c.l1;
    o.l2 = 3;
    o.iterations = c.iterations;
    o.use_right = c.use_right;
    CostVolume out;
    AggregateCbca(Context{}, RandomVolume<float>(c.w, c.h, c.dmin, c.nd, 2.0, 21, 0.05), left,
                  right, o, &out);
    EXPECT_EQ(VolumeDigest(out), c.digest) << c.w << "x" << c.h << " dmin " << c.dmin << " nd "
                                           << c.nd << " l1 " << c.l1;
  }
}

TEST(Cbca, ThreadCountDoesNotChangeResult) {
  const Image left = BlockyImage(131, 97, 3, 5), right = BlockyImage(131, 97, 3, 6);
  const CostVolume in = RandomVolume<float>(131, 97, -5, 13, 2.0, 7);
  CostVolume a, b;
  SetNumThreads(1);
  AggregateCbca(Context{}, in, left, right, CbcaOptions{}, &a);
  SetNumThreads(2);
  AggregateCbca(Context{}, in, left, right, CbcaOptions{}, &b);
  SetNumThreads(-1);
  EXPECT_EQ(std::memcmp(a.raw(), b.raw(), a.size_bytes()), 0);
}

TEST(Cbca, RejectsBadOptionsAndSizes) {
  std::string error;
  CbcaOptions o;
  o.iterations = 0;
  EXPECT_FALSE(o.IsValid(&error));
  EXPECT_NE(error.find("iterations"), std::string::npos);
  o = {};
  o.l2 = 50;
  EXPECT_FALSE(o.IsValid(&error));
  const Image small = BlockyImage(10, 10, 1, 1);
  CostVolume out;
  EXPECT_THROW(AggregateCbca(Context{}, RandomVolume<float>(11, 10, 0, 3, 1.0, 1), small, small,
                             CbcaOptions{}, &out),
               InvalidArgument);
}

}  // namespace
}  // namespace stereo::aggregation
