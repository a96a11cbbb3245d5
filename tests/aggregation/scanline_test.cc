#include "stereo/aggregation/scanline.h"

#include <cfloat>
#include <cmath>
#include <cstring>

#include <gtest/gtest.h>

#include "stereo/base/error.h"
#include "stereo/core/frame.h"
#include "stereo/base/parallel.h"
#include "test_volumes.h"
#include "volume_digest.h"

namespace stereo::aggregation {
namespace {

using testing::BlockyImage;
using testing::RandomVolume;
using testing::VolumeDigest;

double Dc(const cv::Mat& m, int y0, int x0, int y1, int x1) {
  double d = 0;
  for (int c = 0; c < m.channels(); ++c) {
    d = std::max(d, std::fabs(static_cast<double>(m.ptr<float>(y0)[x0 * m.channels() + c]) -
                              m.ptr<float>(y1)[x1 * m.channels() + c]));
  }
  return d;
}

// Mei et al. 2011 scanline optimisation, one full volume per direction, in double.
std::vector<double> NaiveScanline(const CostVolume& in, const Image& left, const Image& right,
                                  const ScanlineOptions& o) {
  const int w = in.width(), h = in.height(), nd = in.num_disparities(), dmin = in.min_disparity();
  auto at = [&](int y, int x, int k) { return (static_cast<size_t>(y) * w + x) * nd + k; };
  std::vector<double> c(in.num_elements());
  double cmax = 0;
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x)
      for (int k = 0; k < nd; ++k)
        if (in.Get(y, x, k) != in.WorstValue()) cmax = std::max(cmax, in.Get(y, x, k));
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x)
      for (int k = 0; k < nd; ++k) {
        const double v = in.Get(y, x, k);
        c[at(y, x, k)] = v == in.WorstValue() ? cmax : v;
      }
  std::vector<double> sum(c.size(), 0.0), l(c.size());
  const int dirs[4][2] = {{0, 1}, {0, -1}, {1, 0}, {-1, 0}};  // (dy, dx): p - r = (y-dy, x-dx)
  for (const auto& r : dirs) {
    const int dy = r[0], dx = r[1];
    for (int yi = 0; yi < h; ++yi) {
      const int y = dy >= 0 ? yi : h - 1 - yi;
      for (int xi = 0; xi < w; ++xi) {
        const int x = dx >= 0 ? xi : w - 1 - xi;
        const int qy = y - dy, qx = x - dx;
        if (qy < 0 || qy >= h || qx < 0 || qx >= w) {
          for (int k = 0; k < nd; ++k) l[at(y, x, k)] = c[at(y, x, k)];
          continue;
        }
        double minq = l[at(qy, qx, 0)];
        for (int k = 1; k < nd; ++k) minq = std::min(minq, l[at(qy, qx, k)]);
        const bool d1 = Dc(left.pixels, y, x, qy, qx) >= o.tau;
        for (int k = 0; k < nd; ++k) {
          const int xr = x - dmin - k, xqr = qx - dmin - k;
          const bool d2 = xr >= 0 && xr < w && xqr >= 0 && xqr < w &&
                          Dc(right.pixels, y, xr, qy, xqr) >= o.tau;
          const double div = d1 && d2 ? 10 : (d1 || d2 ? 4 : 1);
          const double p1 = o.pi1 / div, p2 = o.pi2 / div;
          double m = l[at(qy, qx, k)];
          if (k > 0) m = std::min(m, l[at(qy, qx, k - 1)] + p1);
          if (k + 1 < nd) m = std::min(m, l[at(qy, qx, k + 1)] + p1);
          m = std::min(m, minq + p2);
          l[at(y, x, k)] = c[at(y, x, k)] + m - minq;
        }
      }
    }
    for (size_t i = 0; i < sum.size(); ++i) sum[i] += l[i];
  }
  for (double& v : sum) v /= 4;
  return sum;
}

// Largest error of a float volume against the naive recursion, relative where |ref| > 1.
double MaxRelativeError(const CostVolume& out, const std::vector<double>& ref) {
  double err = 0;
  for (size_t i = 0; i < ref.size(); ++i) {
    err = std::max(err, std::fabs(out.data<float>()[i] - ref[i]) / std::max(1.0, std::fabs(ref[i])));
  }
  return err;
}

TEST(Scanline, MatchesMeiRecursionOnOddSizes) {
  const Image left = BlockyImage(131, 31, 3, 1, 10.0f), right = BlockyImage(131, 31, 3, 2, 10.0f);
  ScanlineOptions o;
  for (const CostVolume& in : {RandomVolume<float>(131, 31, -5, 37, 2.0, 3),
                               RandomVolume<uint8_t>(131, 31, 2, 11, 80, 4)}) {
    CostVolume out;
    AggregateScanline(Context{}, in, left, right, o, &out);
    ASSERT_EQ(out.type(), CostType::kF32);
    const std::vector<double> ref = NaiveScanline(in, left, right, o);
    const double err = MaxRelativeError(out, ref);
    // float accumulation along paths of up to 131 steps vs double
    EXPECT_LT(err, 1e-5) << CostTypeName(in.type());
  }
}

// Widths of 1-3 pixels (the row sweeps' two chains meet at once or after one step) and 8, and
// ranges of 1 disparity (all padding), 7 (a partial vector only), 8, 9 and 17 (one vector and a
// partial one on the 8- and 16-lane forms), against the naive recursion.
TEST(Scanline, MatchesMeiRecursionOnTinyWidthsAndRanges) {
  ScanlineOptions o;
  o.pi1 = 1.5f;
  o.pi2 = 6.0f;
  for (int width : {1, 2, 3, 8}) {
    for (int nd : {1, 7, 8, 9, 17}) {
      const Image left = BlockyImage(width, 11, 3, 3 + width, 10.0f), right = BlockyImage(width, 11, 3, 4 + width, 10.0f);
      const CostVolume in = RandomVolume<float>(width, 11, 0, nd, 2.0, 5 * width + nd);
      CostVolume out;
      AggregateScanline(Context{}, in, left, right, o, &out);
      const std::vector<double> ref = NaiveScanline(in, left, right, o);
      const double err = MaxRelativeError(out, ref);
      EXPECT_LT(err, 1e-5) << "width " << width << " nd " << nd;
    }
  }
}

// The in-place schedule works in bands of 16 rows with bottom -> top checkpoints: heights below,
// at and around band multiples, a float volume with non-computable cells, against the naive
// recursion; the in-place call and the stage give the out-of-place result bit for bit.
TEST(Scanline, InPlaceBandsMatchReferenceForAnyHeight) {
  ScanlineOptions o;
  o.pi1 = 1.5f;
  o.pi2 = 6.0f;
  for (int height : {1, 2, 15, 16, 17, 32, 33, 50}) {
    const Image left = BlockyImage(29, height, 3, 7, 10.0f), right = BlockyImage(29, height, 3, 8, 10.0f);
    const CostVolume in = RandomVolume<float>(29, height, -2, 9, 2.0, 11 + height, 0.1);
    CostVolume out;
    AggregateScanline(Context{}, in, left, right, o, &out);
    const std::vector<double> ref = NaiveScanline(in, left, right, o);
    const double err = MaxRelativeError(out, ref);
    EXPECT_LT(err, 1e-5) << "height " << height;
    CostVolume inplace = in;
    AggregateScanlineInPlace(Context{}, left, right, o, &inplace);
    EXPECT_EQ(std::memcmp(inplace.raw(), out.raw(), out.size_bytes()), 0) << "height " << height;
    StereoFrame frame;
    frame.left = left;
    frame.right = right;
    frame.cost = in;
    ScanlineStage(o).Run(Context{}, &frame);
    EXPECT_EQ(std::memcmp(frame.cost.raw(), out.raw(), out.size_bytes()), 0) << "height " << height;
  }
}

// The in-place schedule splits the rows into a top half of whole bands (8 rows) near h / 2 and
// a bottom half, which hand over one path row each way (rows m - 1 and m). Heights with no split
// (one band), a bottom half of one row (9), one band + 1 and odd heights; a width past the sweeps'
// column chunks; non-computable cells in one row only (the first, either boundary row, the last),
// so that one half's sweep meets them and must be stepped again, and the largest cost in the
// other half. The costs stay below pi2, so that a stale boundary row (or a replacement by the
// wrong maximum) changes the paths after it. Against the naive recursion, and bit for bit across
// 1, 2 and 3 threads (3 also splits each half's columns).
TEST(Scanline, HalvesHandOverTheirBoundaryRows) {
  ScanlineOptions o;
  o.pi1 = 1.5f;
  o.pi2 = 6.0f;
  const int w = 133, nd = 19, dmin = -2;
  for (int height : {8, 9, 10, 23, 25, 41}) {
    const Image left = BlockyImage(w, height, 3, 50 + height), right = BlockyImage(w, height, 3, 51 + height);
    const int m = height > 8 ? (height + 8) / 16 * 8 : height / 2;  // the split (no split: the middle)
    for (int bad_row : {0, m - 1, m, height - 1}) {
      CostVolume in = RandomVolume<float>(w, height, dmin, nd, 2.0, 60 + height + bad_row, 0.0);
      const float worst = static_cast<float>(in.WorstValue());
      for (int x : {0, 1, 2, w - 1}) {
        for (int k : {x % nd, (x + 5) % nd}) in.at<float>(bad_row, x, k) = worst;
      }
      in.at<float>(bad_row < m ? height - 1 : 0, w / 2, 3) = 2.5f;  // the largest cost, in the other half
      const std::vector<double> ref = NaiveScanline(in, left, right, o);
      CostVolume first;
      for (int threads : {1, 2, 3}) {
        SetNumThreads(threads);
        CostVolume out = in;
        AggregateScanlineInPlace(Context{}, left, right, o, &out);
        SetNumThreads(-1);
        const double err = MaxRelativeError(out, ref);
        EXPECT_LT(err, 1e-5) << "height " << height << " bad row " << bad_row << " threads " << threads;
        if (threads == 1) first = out;
        else EXPECT_EQ(std::memcmp(out.raw(), first.raw(), out.size_bytes()), 0) << "height " << height
                                                                                  << " threads " << threads;
      }
    }
  }
}

// A stage keeps its path rows between frames (filled once per shape): frames of repeated and
// changing sizes through one stage give the out-of-place result each time.
TEST(Scanline, StageReusesItsBuffersAcrossFrames) {
  ScanlineOptions o;
  o.pi1 = 1.5f;
  o.pi2 = 6.0f;
  const ScanlineStage stage(o);
  int seed = 40;
  for (int height : {17, 17, 33, 17, 17}) {
    const Image left = BlockyImage(31, height, 3, seed, 10.0f), right = BlockyImage(31, height, 3, seed + 1, 10.0f);
    const CostVolume in = RandomVolume<float>(31, height, -2, 11, 2.0, seed + 2, 0.1);
    seed += 3;
    CostVolume out;
    AggregateScanline(Context{}, in, left, right, o, &out);
    StereoFrame frame;
    frame.left = left;
    frame.right = right;
    frame.cost = in;
    stage.Run(Context{}, &frame);
    EXPECT_EQ(std::memcmp(frame.cost.raw(), out.raw(), out.size_bytes()), 0) << "height " << height;
  }
}

TEST(Scanline, PenaltiesDropAtColourEdges) {
  // One row, 2 disparities: cost prefers k=0 left of the edge and k=1 right of it. Across a
  // strong edge (both images) the jump costs pi2/10 instead of pi2.
  const int w = 8;
  CostVolume in(w, 1, 0, 2, CostType::kF32, Polarity::kCost);
  for (int x = 0; x < w; ++x) {
    in.at<float>(0, x, 0) = x < 4 ? 0.0f : 1.0f;
    in.at<float>(0, x, 1) = x < 4 ? 1.0f : 0.0f;
  }
  Image flat, edge;
  flat.pixels = cv::Mat(1, w, CV_32FC1, cv::Scalar(50.0f));
  edge.pixels = flat.pixels.clone();
  edge.pixels.colRange(4, w).setTo(200.0f);
  CostVolume a, b;
  ScanlineOptions o;
  AggregateScanline(Context{}, in, flat, flat, o, &a);
  AggregateScanline(Context{}, in, edge, edge, o, &b);
  // Naive values are checked above; here the edge must make the jump cheaper.
  EXPECT_LT(b.at<float>(0, 4, 1), a.at<float>(0, 4, 1));
  const std::vector<double> ref = NaiveScanline(in, edge, edge, o);
  EXPECT_NEAR(b.at<float>(0, 4, 1), ref[4 * 2 + 1], 1e-6);
}

// The exact floats of the implementation the SIMD kernels replaced (digests recorded from it;
// the last six from the general step, before the register-resident sweeps):
// every path (STEREO_SIMD reruns) must reproduce them bit for bit; D covers whole 16-lane
// blocks, tails and a negative minimum disparity, heights cover partial bands.
TEST(Scanline, ReproducesTheEarlierFloatsBitForBit) {
  struct Case {
    int w, h, dmin, nd, channels;
    uint64_t digest;
  };
  const Case cases[] = {
      {61, 37, -3, 70, 3, 10047842795756742254ull},
      {53, 17, 0, 37, 1, 7543266824742006567ull},
      {29, 40, 4, 16, 3, 9147926946404684870ull},
      // The register-resident horizontal sweeps (nd <= 256) at their extremes: one vector with
      // and without a tail, the widest, the first depth above it (the general step), one column.
      {23, 5, -7, 1, 3, 10678059259090322223ull},
      {19, 6, 0, 15, 1, 4029595574225155414ull},
      {21, 9, -2, 256, 3, 18139228419888534491ull},
      {17, 4, 1, 257, 1, 6055146131565982848ull},
      {1, 7, 0, 33, 3, 2350002913727175298ull},
      // Wider than the register steps' column chunks (128 and 64), with partial chunks.
      {141, 19, -1, 40, 3, 13025283072730769896ull},
  };
  for (const Case& c : cases) {
    const Image left = BlockyImage(c.w, c.h, c.channels, 13), right = BlockyImage(c.w, c.h, c.channels, 14);
    ScanlineOptions o;
    o.pi1 = 0.5f;
    o.pi2 = 6.0f;
    CostVolume out;
    AggregateScanline(Context{}, RandomVolume<float>(c.w, c.h, c.dmin, c.nd, 2.0, 23, 0.05), left,
                      right, o, &out);
    EXPECT_EQ(VolumeDigest(out), c.digest) << c.w << "x" << c.h << " dmin " << c.dmin << " nd " << c.nd;
  }
}

// A matching cost's layout: non-computable cells only where x - d leaves the right image (the
// first columns), or none at all, on volumes wider than the sweeps' column chunks, so that some
// chunks hold non-computable cells and others do not. Digests recorded from the schedule that
// scanned the whole volume for them before the first sweep.
TEST(Scanline, ReproducesTheEarlierFloatsWithBorderOnlyWorstCells) {
  struct Case {
    int w, h, dmin, nd;
    bool border_worst;
    uint64_t digest;
  };
  const Case cases[] = {
      {301, 23, 0, 40, true, 2795196149481426920ull},
      {263, 18, -3, 128, true, 7725699208347157680ull},
      {257, 13, 2, 37, false, 3840866198236078266ull},
  };
  for (const Case& c : cases) {
    const Image left = BlockyImage(c.w, c.h, 3, 31), right = BlockyImage(c.w, c.h, 3, 32);
    CostVolume in = RandomVolume<float>(c.w, c.h, c.dmin, c.nd, 2.0, 29, 0.0);
    const float worst = static_cast<float>(in.WorstValue());
    for (int y = 0; y < c.h && c.border_worst; ++y)
      for (int x = 0; x < c.w; ++x)
        for (int k = 0; k < c.nd; ++k)
          if (x - c.dmin - k < 0) in.at<float>(y, x, k) = worst;
    ScanlineOptions o;
    o.pi1 = 0.5f;
    o.pi2 = 6.0f;
    StereoFrame frame;
    frame.left = left;
    frame.right = right;
    frame.cost = in;
    ScanlineStage(o).Run(Context{}, &frame);
    EXPECT_EQ(VolumeDigest(frame.cost), c.digest) << c.w << "x" << c.h << " dmin " << c.dmin << " nd " << c.nd;
    const std::vector<double> ref = NaiveScanline(in, left, right, o);
    const double err = MaxRelativeError(frame.cost, ref);
    EXPECT_LT(err, 1e-5) << c.w << "x" << c.h << " nd " << c.nd;
  }
}

TEST(Scanline, ThreadCountDoesNotChangeResult) {
  const Image left = BlockyImage(131, 97, 3, 5), right = BlockyImage(131, 97, 3, 6);
  const CostVolume in = RandomVolume<float>(131, 97, -5, 13, 2.0, 7);
  CostVolume a, b;
  SetNumThreads(1);
  AggregateScanline(Context{}, in, left, right, ScanlineOptions{}, &a);
  SetNumThreads(2);
  AggregateScanline(Context{}, in, left, right, ScanlineOptions{}, &b);
  SetNumThreads(-1);
  EXPECT_EQ(std::memcmp(a.raw(), b.raw(), a.size_bytes()), 0);
}

TEST(Scanline, RejectsBadOptionsSimilarityAndSizes) {
  std::string error;
  ScanlineOptions o;
  o.pi2 = 0.5f;
  EXPECT_FALSE(o.IsValid(&error));
  EXPECT_NE(error.find("pi2"), std::string::npos);
  o = {};
  o.tau = 0;
  EXPECT_FALSE(o.IsValid(&error));
  const Image img = BlockyImage(10, 10, 1, 1);
  CostVolume out;
  EXPECT_THROW(AggregateScanline(Context{}, RandomVolume<float>(10, 10, 0, 3, 1.0, 1, 0.0, Polarity::kSimilarity),
                                 img, img, ScanlineOptions{}, &out),
               InvalidArgument);
  EXPECT_THROW(AggregateScanline(Context{}, RandomVolume<float>(11, 10, 0, 3, 1.0, 1), img, img,
                                 ScanlineOptions{}, &out),
               InvalidArgument);
}

}  // namespace
}  // namespace stereo::aggregation
