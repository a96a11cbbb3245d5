// Evaluate against a naive reference on random odd-sized maps: the reference collects each
// region's pixels into a list first and computes every figure from that list with a full sort.
#include <algorithm>
#include <cmath>
#include <functional>
#include <random>

#include <gtest/gtest.h>

#include "metrics_test_util.h"
#include "stereo/core/metrics.h"

namespace stereo::metrics {
namespace {

using testing::kNaN;

struct Pixel {
  float gt, est;   // est after clipping / interpolation
  bool estimated;  // original estimate valid
};

// `scale`: MetricsOptions::error_scale (errors and GT in the figures' pixels).
RegionMetrics Reference(const std::vector<Pixel>& pixels, Semantics semantics, const std::vector<float>& taus,
                        float scale = 1.0f) {
  RegionMetrics m;
  m.num_pixels = pixels.size();
  std::vector<double> errors;  // scored pixels (INF for Middlebury invalid)
  double sum = 0, sum_sq = 0;
  size_t scored = 0, rate = 0, d1 = 0;
  std::vector<size_t> bad(taus.size(), 0);
  for (const Pixel& p : pixels) {
    m.num_estimated += p.estimated;
    const bool scorable = p.estimated || semantics == Semantics::kKitti;
    if (scorable) {
      const float e = scale * std::fabs(p.est - p.gt);
      sum += e;
      sum_sq += double(e) * e;
      ++scored;
      ++rate;
      errors.push_back(e);
      for (size_t k = 0; k < taus.size(); ++k) bad[k] += e > taus[k];
      d1 += e > 3.0f && e / std::fabs(scale * p.gt) > 0.05f;
    } else if (semantics == Semantics::kMiddlebury) {
      ++rate;
      errors.push_back(INFINITY);
      for (size_t& b : bad) ++b;
      ++d1;
    }
  }
  if (scored) { m.epe = sum / scored; m.rms = std::sqrt(sum_sq / scored); }
  for (size_t b : bad) m.bad.push_back(rate ? 100.0 * b / rate : kNaN);
  m.d1 = rate ? 100.0 * d1 / rate : kNaN;
  if (m.num_pixels) {
    m.invalid = 100.0 * (m.num_pixels - m.num_estimated) / m.num_pixels;
    m.density = 100.0 * m.num_estimated / m.num_pixels;
  }
  if (!errors.empty()) {
    std::sort(errors.begin(), errors.end());
    size_t k = 0;  // smallest k with k >= 0.9 n
    while (10 * k < 9 * errors.size()) ++k;
    m.a90 = errors[k - 1];
  }
  return m;
}

void ExpectSame(const RegionMetrics& a, const RegionMetrics& b, const char* what) {
  SCOPED_TRACE(what);
  EXPECT_EQ(a.num_pixels, b.num_pixels);
  EXPECT_EQ(a.num_estimated, b.num_estimated);
  auto near = [](double x, double y) { return (std::isnan(x) && std::isnan(y)) || x == y || std::fabs(x - y) < 1e-9 * std::max(1.0, std::fabs(y)); };
  EXPECT_TRUE(near(a.epe, b.epe)) << a.epe << " vs " << b.epe;
  EXPECT_TRUE(near(a.rms, b.rms)) << a.rms << " vs " << b.rms;
  EXPECT_TRUE(near(a.a90, b.a90)) << a.a90 << " vs " << b.a90;
  EXPECT_TRUE(near(a.d1, b.d1)) << a.d1 << " vs " << b.d1;
  EXPECT_TRUE(near(a.invalid, b.invalid));
  EXPECT_TRUE(near(a.density, b.density));
  ASSERT_EQ(a.bad.size(), b.bad.size());
  for (size_t k = 0; k < a.bad.size(); ++k) EXPECT_TRUE(near(a.bad[k], b.bad[k])) << k;
}

struct Variant {
  float error_scale;
  bool round_estimates;
  bool noc_ground_truth = false;  // a separate GT for the nonoccluded region (KITTI disp_noc)
};

void CompareWithReference(const Variant& variant) {
  SCOPED_TRACE("error_scale " + std::to_string(variant.error_scale) + ", round " +
               std::to_string(variant.round_estimates));
  std::mt19937 rng(7);
  std::uniform_real_distribution<float> coin(0.0f, 1.0f), disparity(0.0f, 80.0f), noise(-6.0f, 6.0f);
  const int width = 131, height = 97;
  DisparityMap gt(width, height), est(width, height), noc_gt(width, height);
  EvaluationMasks masks;
  masks.nonoccluded = cv::Mat(height, width, CV_8UC1);
  masks.object_map = cv::Mat(height, width, CV_8UC1);
  for (int y = 0; y < height; ++y) {
    for (int x = 0; x < width; ++x) {
      const float g = disparity(rng);
      gt.at(y, x) = coin(rng) < 0.2f ? kNaN : g;
      // Quarter-pixel noise makes exact threshold hits (error == tau) common; with rounding,
      // some estimates sit exactly on .5 (rounded away from zero).
      const float e = variant.round_estimates && coin(rng) < 0.2f ? std::floor(g) + 0.5f
                                                                   : g + std::round(noise(rng) * 4.0f) / 4.0f;
      est.at(y, x) = coin(rng) < 0.15f ? kNaN : e;
      masks.nonoccluded.at<uchar>(y, x) = coin(rng) < 0.8f ? 255 : (coin(rng) < 0.5f ? 128 : 0);
      masks.object_map.at<uchar>(y, x) = coin(rng) < 0.3f ? 1 + (x % 200) : 0;
      // Like disp_noc vs disp_occ: mostly equal, some values shifted, some missing.
      const float shift = coin(rng) < 0.2f ? std::round(noise(rng)) / 8.0f : 0.0f;
      noc_gt.at(y, x) = coin(rng) < 0.1f ? kNaN : gt.at(y, x) + shift;
    }
  }
  if (variant.noc_ground_truth) masks.nonoccluded_ground_truth = noc_gt;
  for (Semantics semantics : {Semantics::kMiddlebury, Semantics::kKitti, Semantics::kPlain}) {
    SCOPED_TRACE(SemanticsName(semantics));
    MetricsOptions options;
    options.semantics = semantics;
    options.bad_thresholds = {0.5f, 1.0f, 2.0f, 3.0f, 4.25f};
    options.max_disparity = 70.0f;
    options.error_scale = variant.error_scale;
    options.round_estimates = variant.round_estimates;
    const DisparityMap filled = InterpolateBackground(est);
    std::vector<Pixel> all, noc, occ, fg, bg, sparse_all, sparse_noc;
    for (int y = 0; y < height; ++y) {
      for (int x = 0; x < width; ++x) {
        if (std::isnan(gt.at(y, x))) continue;
        Pixel p{gt.at(y, x), est.at(y, x), !std::isnan(est.at(y, x))};
        if (semantics == Semantics::kKitti) p.est = filled.at(y, x);
        if (semantics == Semantics::kMiddlebury && p.estimated) {
          p.est = std::clamp(p.est, 0.0f, 70.0f);
          // Rounding is Middlebury's (evaldisp rounddisp); halves go away from zero.
          if (variant.round_estimates) p.est = static_cast<float>(std::floor(double(p.est) + 0.5));
        }
        all.push_back(p);
        (masks.object_map.at<uchar>(y, x) ? fg : bg).push_back(p);
        if (p.estimated) sparse_all.push_back(p);
        const bool is_noc = masks.nonoccluded.at<uchar>(y, x) == 255;
        // The nonoccluded region is scored against its own GT where that is known.
        if (is_noc && variant.noc_ground_truth && !std::isnan(noc_gt.at(y, x))) p.gt = noc_gt.at(y, x);
        (is_noc ? noc : occ).push_back(p);
        if (p.estimated && is_noc) sparse_noc.push_back(p);
      }
    }
    const SceneMetrics m = Evaluate(est, gt, masks, options);
    const auto& t = options.bad_thresholds;
    const float s = variant.error_scale;
    ExpectSame(m.all, Reference(all, semantics, t, s), "all");
    ExpectSame(m.nonoccluded, Reference(noc, semantics, t, s), "noc");
    ExpectSame(m.occluded, Reference(occ, semantics, t, s), "occ");
    ExpectSame(m.foreground, Reference(fg, semantics, t, s), "fg");
    ExpectSame(m.background, Reference(bg, semantics, t, s), "bg");
    ExpectSame(m.sparse_all, Reference(sparse_all, Semantics::kPlain, t, s), "sparse_all");
    ExpectSame(m.sparse_nonoccluded, Reference(sparse_noc, Semantics::kPlain, t, s), "sparse_noc");
  }
}

TEST(EvaluateReference, RandomOddMapsAllSemanticsAllRegions) { CompareWithReference({1.0f, false}); }

// MiddEval3 conventions: figures in full-resolution pixels (Q: x4, H: x2) and calib isint=1.
TEST(EvaluateReference, RandomOddMapsScaledErrorsAndRoundedEstimates) {
  CompareWithReference({4.0f, false});
  CompareWithReference({2.0f, true});
  CompareWithReference({1.0f, true});
}

// KITTI: Out-Noc / D1-noc against disp_noc's own values.
TEST(EvaluateReference, RandomOddMapsSeparateNonoccludedGroundTruth) {
  CompareWithReference({1.0f, false, true});
  CompareWithReference({4.0f, true, true});
}

}  // namespace
}  // namespace stereo::metrics
