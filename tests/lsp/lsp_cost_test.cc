// The classical LSP cost (lsp, lsp_ad, lsp_census) against naive references on odd sizes.
//
// Exactness: the library and this file are compiled with -ffp-contract=off and the references
// sum in the same order, so descriptors and volumes compare bit-exactly. Feature maps are exact
// for 8-bit sources (the box sums are whole numbers in double); 16-bit sources get 1e-4.
#include <cfloat>
#include <cmath>
#include <cstdint>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "../census/census_reference.h"
#include "../census/test_images.h"
#include "stereo/base/error.h"
#include "stereo/base/parallel.h"
#include "stereo/core/registry.h"
#include "stereo/lsp/lsp_cost.h"

namespace stereo::lsp {
namespace {

using census::testing::RandomImage;
using census::testing::ShiftedPair;

float Clamped(const cv::Mat& m, int y, int x) {
  return m.at<float>(std::clamp(y, 0, m.rows - 1), std::clamp(x, 0, m.cols - 1));
}

// --- naive references ------------------------------------------------------------------------
std::vector<cv::Mat> NaiveFeatures(const Image& image, LspFeatures features, int r) {
  std::vector<cv::Mat> ch;
  cv::split(image.pixels, ch);
  if (features == LspFeatures::kRaw) return ch;
  const cv::Mat g = image.Gray();
  std::vector<cv::Mat> src = features == LspFeatures::kGray ? std::vector<cv::Mat>{g} : ch;
  std::vector<cv::Mat> out;
  for (const cv::Mat& s : src) {
    cv::Mat c(s.rows, s.cols, CV_32FC1);
    for (int y = 0; y < s.rows; ++y) {
      for (int x = 0; x < s.cols; ++x) {
        double sum = 0.0;
        for (int dy = -r; dy <= r; ++dy)
          for (int dx = -r; dx <= r; ++dx) sum += Clamped(s, y + dy, x + dx);
        c.at<float>(y, x) = s.at<float>(y, x) - static_cast<float>(sum / ((2.0 * r + 1) * (2.0 * r + 1)));
      }
    }
    out.push_back(c);
  }
  cv::Mat gx(g.rows, g.cols, CV_32FC1), gy(g.rows, g.cols, CV_32FC1);
  for (int y = 0; y < g.rows; ++y) {
    for (int x = 0; x < g.cols; ++x) {
      gx.at<float>(y, x) = (Clamped(g, y, x + 1) - Clamped(g, y, x - 1)) * 0.5f;
      gy.at<float>(y, x) = (Clamped(g, y + 1, x) - Clamped(g, y - 1, x)) * 0.5f;
    }
  }
  out.push_back(gx);
  out.push_back(gy);
  return out;
}

// d[m][y][x], straight from the formula.
std::vector<float> NaiveDescriptors(const std::vector<cv::Mat>& f, const LspCostOptions& o) {
  const int w = f[0].cols, h = f[0].rows, k = o.kernel;
  const std::vector<int> dil = o.DilationList();
  auto norm = [&](int y, int x) {
    float n = 0.0f;
    for (const cv::Mat& c : f) n += Clamped(c, y, x) * Clamped(c, y, x);
    return std::sqrt(n);
  };
  std::vector<float> out;
  for (int r : dil) {
    for (int i = 0; i < k; ++i) {
      for (int j = 0; j < k; ++j) {
        if (i == k / 2 && j == k / 2) continue;
        for (int y = 0; y < h; ++y) {
          for (int x = 0; x < w; ++x) {
            const int qy = std::clamp(y + r * (i - k / 2), 0, h - 1);
            const int qx = std::clamp(x + r * (j - k / 2), 0, w - 1);
            float dot = 0.0f;
            for (const cv::Mat& c : f) dot += c.at<float>(y, x) * c.at<float>(qy, qx);
            out.push_back(dot / std::max(norm(y, x) * norm(qy, qx), o.eps * o.eps));
          }
        }
      }
    }
  }
  return out;
}

// Volume in (y, x, k) order; out-of-image cells FLT_MAX (float) / 255 (hamming).
std::vector<float> NaiveVolume(const std::vector<float>& a, const std::vector<float>& b, int w, int h,
                               int min_d, int num_d, const LspCostOptions& o) {
  const size_t plane = static_cast<size_t>(w) * h;
  const size_t m_total = a.size() / plane;
  std::vector<float> out;
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) {
      for (int k = 0; k < num_d; ++k) {
        const int xr = x - (min_d + k);
        if (xr < 0 || xr >= w) {
          out.push_back(o.metric == LspMetric::kHamming ? 255.0f : FLT_MAX);
          continue;
        }
        float acc = 0.0f;
        for (size_t m = 0; m < m_total; ++m) {
          const float p = a[m * plane + static_cast<size_t>(y) * w + x];
          const float q = b[m * plane + static_cast<size_t>(y) * w + xr];
          if (o.metric == LspMetric::kL1) acc += std::fabs(p - q);
          if (o.metric == LspMetric::kL2) acc += (p - q) * (p - q);
          if (o.metric == LspMetric::kHamming) acc += ((p > o.tau) != (q > o.tau)) ? 1.0f : 0.0f;
        }
        if (o.metric == LspMetric::kL1) acc *= 0.5f;
        if (o.metric == LspMetric::kL2) acc *= 0.25f;
        out.push_back(acc);
      }
    }
  }
  return out;
}

std::vector<float> VolumeValues(const CostVolume& v) {
  std::vector<float> out(v.num_elements());
  for (size_t i = 0; i < out.size(); ++i) {
    out[i] = v.type() == CostType::kU8 ? static_cast<float>(v.data<uint8_t>()[i]) : v.data<float>()[i];
  }
  return out;
}

void ExpectSame(const std::vector<float>& got, const std::vector<float>& want, const std::string& what) {
  ASSERT_EQ(got.size(), want.size()) << what;
  size_t bad = 0;
  for (size_t i = 0; i < got.size(); ++i) {
    if (got[i] != want[i] && ++bad < 5) ADD_FAILURE() << what << ": element " << i << " got " << got[i] << " want " << want[i];
  }
  EXPECT_EQ(bad, 0u) << what;
}

std::vector<float> Flatten(const LspDescriptors& d) {
  std::vector<float> out;
  for (const cv::Mat& p : d.planes)
    for (int y = 0; y < p.rows; ++y) out.insert(out.end(), p.ptr<float>(y), p.ptr<float>(y) + p.cols);
  return out;
}

struct Case {
  int width, height, channels, min_d, num_d;
  LspFeatures features;
  int k;
  const char* dilations;
  LspMetric metric;
  float tau;
};

const Case kCases[] = {
    {131, 37, 1, -3, 37, LspFeatures::kGray, 3, "1:2:4:8", LspMetric::kL1, 0.0f},
    {67, 33, 3, 5, 21, LspFeatures::kColor, 3, "1:2:4:8", LspMetric::kL2, 0.0f},
    {61, 13, 3, -20, 45, LspFeatures::kRaw, 5, "1/3", LspMetric::kL1, 0.0f},
    {53, 29, 1, 0, 40, LspFeatures::kGray, 3, "1:2:4:8", LspMetric::kHamming, 0.0f},
    {45, 17, 3, -2, 33, LspFeatures::kColor, 5, "2:7", LspMetric::kHamming, 0.3f},  // 48 bits, 1 word
    {23, 9, 1, -1, 19, LspFeatures::kGray, 5, "1:2:3:4:5", LspMetric::kHamming, -0.2f},  // 120 bits, 2 words
    {7, 5, 3, 0, 3, LspFeatures::kColor, 7, "9", LspMetric::kL2, 0.0f},  // dilations past the image
};

LspCostOptions OptionsOf(const Case& c) {
  LspCostOptions o;
  o.features = c.features;
  o.kernel = c.k;
  o.dilations = c.dilations;
  o.metric = c.metric;
  o.tau = c.tau;
  o.mean_r = 3;
  return o;
}

TEST(LspCost, FeaturesDescriptorsAndVolumeMatchNaiveReferenceExactly) {
  uint32_t seed = 7;
  CostVolume v;  // reused across cases, as a pipeline does
  for (const Case& c : kCases) {
    const std::string what = std::to_string(c.width) + "x" + std::to_string(c.height) + "x" +
                             std::to_string(c.channels) + " k=" + std::to_string(c.k) + " d=" + c.dilations;
    const LspCostOptions o = OptionsOf(c);
    const Image l = RandomImage(c.width, c.height, c.channels, 8, seed++);
    const Image r = RandomImage(c.width, c.height, c.channels, 8, seed++);
    const std::vector<cv::Mat> lf = FeatureMaps(l, o.features, o.mean_r), rf = FeatureMaps(r, o.features, o.mean_r);
    const std::vector<cv::Mat> nlf = NaiveFeatures(l, o.features, o.mean_r);
    ASSERT_EQ(lf.size(), nlf.size()) << what;
    for (size_t i = 0; i < lf.size(); ++i) {
      EXPECT_EQ(cv::norm(lf[i], nlf[i], cv::NORM_INF), 0.0) << what << " feature " << i;
    }
    LspDescriptors ld, rd;
    ComputeLspDescriptors(Context{}, lf, o, &ld);
    ComputeLspDescriptors(Context{}, rf, o, &rd);
    ASSERT_EQ(static_cast<int>(ld.planes.size()), o.descriptor_length()) << what;
    const std::vector<float> nl = NaiveDescriptors(lf, o), nr = NaiveDescriptors(rf, o);
    ExpectSame(Flatten(ld), nl, what + " descriptors");
    LspCostVolume(Context{}, ld, rd, c.min_d, c.num_d, o, &v);
    EXPECT_EQ(v.type(), c.metric == LspMetric::kHamming ? CostType::kU8 : CostType::kF32) << what;
    EXPECT_EQ(v.min_disparity(), c.min_d);
    EXPECT_EQ(v.polarity(), Polarity::kCost);
    const std::vector<float> want = NaiveVolume(nl, nr, c.width, c.height, c.min_d, c.num_d, o);
    ExpectSame(VolumeValues(v), want, what + " volume");
    // The stage's fused path (descriptors row by row, never stored as planes) gives the same.
    CostVolume fused;
    ComputeLspCost(Context{}, l, r, c.min_d, c.num_d, o, &fused);
    EXPECT_EQ(fused.type(), v.type()) << what;
    EXPECT_EQ(fused.cost_bound(), o.descriptor_length()) << what;
    ExpectSame(VolumeValues(fused), want, what + " fused stage volume");
  }
}

TEST(LspCost, SixteenBitFeaturesAgreeWithinTolerance) {
  const Image img = RandomImage(41, 23, 3, 16, 99);
  for (LspFeatures f : {LspFeatures::kGray, LspFeatures::kColor}) {
    const std::vector<cv::Mat> got = FeatureMaps(img, f, 5), want = NaiveFeatures(img, f, 5);
    ASSERT_EQ(got.size(), want.size());
    for (size_t i = 0; i < got.size(); ++i) EXPECT_LE(cv::norm(got[i], want[i], cv::NORM_INF), 1e-4);
  }
}

CostVolume RunStage(const std::string& name, const OptionList& options, const Image& l, const Image& r,
                    int min_d, int num_d) {
  StageRegistry registry;
  RegisterLspCostStages(&registry);
  auto stage = registry.Create(name, options);
  StereoFrame f;
  f.left = l;
  f.right = r;
  f.min_disparity = min_d;
  f.max_disparity = min_d + num_d;
  stage->Run(Context{}, &f);
  return std::move(f.cost);
}

TEST(LspCost, CombinationsMatchNaiveSums) {
  const Image l = RandomImage(59, 21, 3, 8, 3), r = RandomImage(59, 21, 3, 8, 4);
  const int min_d = -4, num_d = 29;
  LspCostOptions o;
  o.features = LspFeatures::kColor;
  const std::vector<float> lsp = NaiveVolume(NaiveDescriptors(NaiveFeatures(l, o.features, o.mean_r), o),
                                             NaiveDescriptors(NaiveFeatures(r, o.features, o.mean_r), o),
                                             59, 21, min_d, num_d, o);
  // lsp_census = lsp + 0.75 * Hamming(Census 7x5)
  const std::vector<uint8_t> ham = census::testing::NaiveHamming(l, r, min_d, num_d, 7, 5, false);
  std::vector<float> want = lsp;
  for (size_t i = 0; i < want.size(); ++i) {
    if (want[i] != FLT_MAX) want[i] += 0.75f * static_cast<float>(ham[i]);
  }
  const CostVolume lc = RunStage("lsp_census", {{"features", "color"}, {"census_weight", "0.75"}, {"w", "7"}, {"h", "5"}},
                                 l, r, min_d, num_d);
  ExpectSame(VolumeValues(lc), want, "lsp_census");
  EXPECT_EQ(lc.cost_bound(), 32 + 0.75 * 34);
  // lsp_ad = lsp + 0.2 * min(mean |L - R|, 15)
  std::vector<cv::Mat> lp, rp;
  cv::split(l.pixels, lp);
  cv::split(r.pixels, rp);
  want = lsp;
  size_t i = 0;
  for (int y = 0; y < 21; ++y) {
    for (int x = 0; x < 59; ++x) {
      for (int k = 0; k < num_d; ++k, ++i) {
        const int xr = x - (min_d + k);
        if (xr < 0 || xr >= 59) continue;
        float sum = 0.0f;
        for (int c = 0; c < 3; ++c) sum += std::fabs(lp[c].at<float>(y, x) - rp[c].at<float>(y, xr));
        want[i] += 0.2f * std::min(sum / 3.0f, 15.0f);
      }
    }
  }
  ExpectSame(VolumeValues(RunStage("lsp_ad", {{"features", "color"}, {"ad_weight", "0.2"}, {"ad_trunc", "15"}},
                                   l, r, min_d, num_d)),
             want, "lsp_ad");
}

TEST(LspCost, ResultsDoNotDependOnThreadCount) {
  const Image l = RandomImage(97, 43, 3, 8, 11), r = RandomImage(97, 43, 3, 8, 12);
  for (const char* metric : {"l1", "l2", "hamming"}) {
    SetNumThreads(1);
    const std::vector<float> one = VolumeValues(RunStage("lsp", {{"metric", metric}}, l, r, -5, 40));
    SetNumThreads(3);
    const std::vector<float> three = VolumeValues(RunStage("lsp", {{"metric", metric}}, l, r, -5, 40));
    SetNumThreads(-1);
    ExpectSame(three, one, metric);
  }
}

// The claim behind LSP as a cost: centring and gradients make the pattern invariant to a gain and
// an offset, so the true match keeps a near-zero cost when the right image is darker and shifted.
TEST(LspCost, TrueMatchSurvivesGainAndOffset) {
  Image l, r;
  ShiftedPair(80, 40, 1, 6, 5, &l, &r);
  r.pixels = r.pixels * 0.6 + 20.0;
  const CostVolume v = RunStage("lsp", {}, l, r, 0, 16);
  size_t correct = 0, total = 0;
  double true_cost = 0.0;
  for (int y = 0; y < 40; ++y) {
    for (int x = 30; x < 60; ++x) {  // the windows stay clear of the fresh-noise columns
      const float* c = v.pixel<float>(y, x);
      int best = 0;
      for (int k = 1; k < 16; ++k) if (c[k] < c[best]) best = k;
      correct += best == 6;
      true_cost += c[6];
      ++total;
    }
  }
  EXPECT_EQ(correct, total);
  EXPECT_LT(true_cost / total, 1e-3);  // exact invariance up to float rounding
}

TEST(LspCost, BadOptionsAndInputsGiveClearErrors) {
  StageRegistry registry;
  RegisterLspCostStages(&registry);
  auto expect_error = [&](const std::string& stage, const OptionList& opts, const std::string& part) {
    try {
      registry.Create(stage, opts);
      ADD_FAILURE() << "no error for " << stage;
    } catch (const InvalidArgument& e) {
      EXPECT_NE(std::string(e.what()).find(part), std::string::npos) << e.what();
    }
  };
  expect_error("lsp", {{"k", "4"}}, "k must be odd");
  expect_error("lsp", {{"dilations", "1:x"}}, "not a whole number");
  expect_error("lsp", {{"dilations", "1::2"}}, "empty entry");
  expect_error("lsp", {{"dilations", "40"}}, "1..32");
  expect_error("lsp", {{"k", "7"}, {"metric", "hamming"}}, "at most 128");
  expect_error("lsp", {{"metric", "l3"}}, "l1, l2, hamming");
  expect_error("lsp_census", {{"w", "8"}}, "");
  expect_error("lsp_ad", {{"ad_trunc", "0"}}, "ad_trunc");
  const Image a = RandomImage(20, 10, 1, 8, 1), b = RandomImage(21, 10, 1, 8, 2);
  EXPECT_THROW(RunStage("lsp", {}, a, b, 0, 4), InvalidArgument);
  EXPECT_THROW(RunStage("lsp", {}, a, a, 0, 0), InvalidArgument);
  const Image small = RandomImage(5, 5, 1, 8, 3);
  EXPECT_THROW(RunStage("lsp_census", {}, small, small, 0, 2), InvalidArgument);
  LspDescriptors d1, d2;
  EXPECT_THROW(LspCostVolume(Context{}, d1, d2, 0, 4, LspCostOptions{}, nullptr), InvalidArgument);
  Context tight;
  tight.max_memory_bytes = 1000;
  CostVolume v;
  EXPECT_THROW(ComputeLspCost(tight, a, a, 0, 4, LspCostOptions{}, &v), ResourceError);
}

}  // namespace
}  // namespace stereo::lsp
