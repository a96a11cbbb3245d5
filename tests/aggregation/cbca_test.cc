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

// The short-arm form (l1 <= 7) rounds every iteration's input to 16-bit fixed point over the
// volume's range (cbca.h): half a step, at most range / 65535, per iteration. The double path
// (longer arms) keeps float precision.
double Tolerance(const CostVolume& in, const CbcaOptions& o) {
  if (o.l1 > 7) return 1e-5;
  double lo = 0, hi = 0;
  for (size_t i = 0; i < in.num_elements(); ++i) {
    const double v = in.Get(i / (in.width() * in.num_disparities()),
                            i / in.num_disparities() % in.width(), i % in.num_disparities());
    if (v == in.WorstValue()) continue;
    lo = std::min(lo, v);
    hi = std::max(hi, v);
  }
  return o.iterations * (hi - lo) / 65535.0;
}

// Largest error against the naive sums (absolute, relative above 1) and the number of empty
// supports, which must come out as FLT_MAX exactly.
double NaiveError(const CostVolume& out, const std::vector<double>& ref, int* empty) {
  double err = 0;
  *empty = 0;
  for (size_t i = 0; i < ref.size(); ++i) {
    const double got = out.data<float>()[i];
    if (ref[i] == FLT_MAX) {
      ++*empty;
      err = std::max(err, got == static_cast<double>(FLT_MAX) ? 0.0 : 1e30);
    } else {
      err = std::max(err, std::fabs(got - ref[i]) / std::max(1.0, std::fabs(ref[i])));
    }
  }
  return err;
}

// l1 = 5 runs the fixed-point plane form, l1 = 9 the double prefix sums. An arm one pixel too
// long or short moves a mean by about (cost - mean) / support size, ~0.5 / 100 here, far above
// the tolerance (2 iterations over a range of 2: 6e-5).
TEST(Cbca, MatchesExplicitSupportSumsOnOddSizes) {
  const Image left = BlockyImage(37, 23, 3, 1), right = BlockyImage(37, 23, 3, 2);
  for (int l1 : {5, 9}) {
    for (bool use_right : {true, false}) {
      for (int iterations : {1, 2, 3}) {
        CbcaOptions o = SmallArms();
        o.l1 = l1;
        o.use_right = use_right;
        o.iterations = iterations;
        for (const CostVolume& in : {RandomVolume<float>(37, 23, -2, 7, 2.0, 3, 0.1),
                                     RandomVolume<uint8_t>(37, 23, 3, 9, 80, 4, 0.3)}) {
          CostVolume out;
          AggregateCbca(Context{}, in, left, right, o, &out);
          ASSERT_EQ(out.type(), CostType::kF32);
          int empty = 0;
          const double err = NaiveError(out, NaiveCbca(in, left, right, o), &empty);
          EXPECT_LT(err, Tolerance(in, o))
              << "l1=" << l1 << " use_right=" << use_right << " iterations=" << iterations;
          EXPECT_LT(empty, static_cast<int>(in.num_elements()));
        }
      }
    }
  }
}

// Planes narrower or lower than one 16-cell block, single rows and columns, a single pixel.
TEST(Cbca, ShortArmsMatchTheNaiveSumsOnTinyVolumes) {
  const int sizes[][2] = {{1, 1}, {5, 3}, {17, 1}, {1, 20}, {16, 16}, {33, 2}};
  for (const auto& size : sizes) {
    const int w = size[0], h = size[1];
    const Image left = BlockyImage(w, h, 3, 21), right = BlockyImage(w, h, 3, 22);
    CbcaOptions o = SmallArms();
    o.iterations = 3;
    const CostVolume in = RandomVolume<float>(w, h, -1, 5, 2.0, 23, 0.1);
    CostVolume out;
    AggregateCbca(Context{}, in, left, right, o, &out);
    int empty = 0;
    EXPECT_LT(NaiveError(out, NaiveCbca(in, left, right, o), &empty), Tolerance(in, o)) << w << "x" << h;
  }
}

// Negative costs (a similarity-like volume) shift the fixed-point range; the result is still
// the mean within the stated rounding.
TEST(Cbca, ShortArmsHandleNegativeCosts) {
  const Image left = BlockyImage(45, 19, 1, 3), right = BlockyImage(45, 19, 1, 4);
  CostVolume in = RandomVolume<float>(45, 19, 0, 20, 3.0, 5, 0.05);
  for (size_t i = 0; i < in.num_elements(); ++i) {
    float& v = in.data<float>()[i];
    if (v != in.WorstValue()) v -= 1.5f;
  }
  CbcaOptions o = SmallArms();
  o.iterations = 2;
  CostVolume out;
  AggregateCbca(Context{}, in, left, right, o, &out);
  int empty = 0;
  EXPECT_LT(NaiveError(out, NaiveCbca(in, left, right, o), &empty), Tolerance(in, o));
}

// Costs spanning more than a float (here +-3e38: the range itself overflows a float) keep the
// stated rounding, half a step of range / 65535 per iteration, and no overflow. A volume without a
// computable cell gives FLT_MAX everywhere.
TEST(Cbca, ShortArmsHandleHugeRangesAndEmptyVolumes) {
  const Image left = BlockyImage(33, 17, 1, 8), right = BlockyImage(33, 17, 1, 9);
  CostVolume in = RandomVolume<float>(33, 17, 0, 9, 1.0, 6, 0.05);
  for (size_t i = 0; i < in.num_elements(); ++i) {
    float& v = in.data<float>()[i];
    if (v != in.WorstValue()) v = (v - 0.5f) * 3e38f * 2.0f;  // in [-3e38, 3e38]
  }
  CbcaOptions o = SmallArms();
  o.iterations = 2;
  CostVolume out;
  AggregateCbca(Context{}, in, left, right, o, &out);
  const std::vector<double> ref = NaiveCbca(in, left, right, o);
  double err = 0;
  int computable = 0;
  for (size_t i = 0; i < ref.size(); ++i) {
    if (ref[i] == FLT_MAX) continue;
    ++computable;
    err = std::max(err, std::fabs(out.data<float>()[i] - ref[i]));
  }
  EXPECT_GT(computable, static_cast<int>(ref.size()) / 2);
  EXPECT_LT(err, Tolerance(in, o));  // ~1e34 here
  EXPECT_EQ(VolumeDigest(out), 5804217796767758256ull);  // recorded from the scalar path; every path

  CostVolume none = RandomVolume<float>(33, 17, 0, 9, 1.0, 6, 1.0);  // every cell the worst value
  AggregateCbca(Context{}, none, left, right, o, &out);
  for (size_t i = 0; i < out.num_elements(); ++i) ASSERT_EQ(out.data<float>()[i], FLT_MAX) << i;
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
  EXPECT_LT(err, 10.0 / 65535);  // one fixed-point rounding over the range [0, 10)
}

// The exact floats of both forms, recorded from their scalar paths: every path (STEREO_SIMD
// reruns) must reproduce them bit for bit. l1 <= 7 is the fixed-point plane form (digests
// recorded when it replaced the double prefix sums there); l1 = 8 and 130 the double prefix sums
// (130 with 16-bit counts; both digests from before the plane form existed). The widths of D
// cover whole 16-lane blocks, tails and a negative minimum disparity.
TEST(Cbca, ReproducesTheRecordedFloatsBitForBit) {
  struct Case {
    int w, h, dmin, nd, l1, iterations;
    bool use_right;
    uint64_t digest;
  };
  const Case cases[] = {
      {61, 29, -3, 70, 7, 4, true, 16298082266242004315ull},
      {61, 29, 0, 37, 7, 3, false, 16231452706496255410ull},
      {45, 33, 2, 16, 5, 2, true, 3647234569492611856ull},
      // Several 16-row blocks and 16-column strips per plane, so every carry of the sums along a
      // line (from block to block, strip to strip) counts; 3 iterations end with a column pass.
      {141, 67, -2, 45, 7, 4, true, 10860184778265047901ull},
      {141, 67, -2, 45, 6, 3, true, 1644701004593360734ull},
      {61, 29, -3, 70, 8, 4, true, 17645420944185719425ull},  // = the old l1 = 7 digest: no arm exceeds 7 here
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
  for (int l1 : {7, 34}) {  // the plane form and the double prefix sums
    CbcaOptions o;
    o.l1 = l1;
    o.l2 = 3;
    CostVolume a, b;
    SetNumThreads(1);
    AggregateCbca(Context{}, in, left, right, o, &a);
    SetNumThreads(2);
    AggregateCbca(Context{}, in, left, right, o, &b);
    SetNumThreads(-1);
    EXPECT_EQ(std::memcmp(a.raw(), b.raw(), a.size_bytes()), 0) << "l1 " << l1;
  }
}

// The stage keeps a frame's quantisation and tries it first on the next frame (cbca_planes.h):
// frames with the same range, a wider and a narrower one, negative costs and back must each give
// the floats of a fresh run.
TEST(Cbca, StageReusesTheQuantisationOnlyWhereTheRangeAllowsIt) {
  const int w = 37, h = 21, dmin = -2, nd = 19;
  const Image left = BlockyImage(w, h, 3, 31), right = BlockyImage(w, h, 3, 32);
  CbcaOptions o = SmallArms();
  o.iterations = 4;
  const float scales[] = {1.0f, 1.0f, 40.0f, 0.01f, 1.0f, 1.0f};
  const float shifts[] = {0.0f, 0.0f, 0.0f, 0.0f, -0.7f, 0.0f};
  auto volume = [&](int f) {
    CostVolume v = RandomVolume<float>(w, h, dmin, nd, 2.0, 41 + f, 0.05);
    for (size_t i = 0; i < v.num_elements(); ++i) {
      float& c = v.data<float>()[i];
      if (c != v.WorstValue()) c = c * scales[f] + shifts[f];
    }
    return v;
  };
  const CbcaStage stage(o);
  for (int f = 0; f < 6; ++f) {
    StereoFrame frame;
    frame.left = left;
    frame.right = right;
    frame.min_disparity = dmin;
    frame.max_disparity = dmin + nd;
    frame.cost = volume(f);
    stage.Run(Context{}, &frame);
    CostVolume fresh;
    AggregateCbca(Context{}, volume(f), left, right, o, &fresh);
    ASSERT_EQ(frame.cost.size_bytes(), fresh.size_bytes());
    EXPECT_EQ(std::memcmp(frame.cost.raw(), fresh.raw(), fresh.size_bytes()), 0) << "frame " << f;
  }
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
