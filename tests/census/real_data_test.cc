// Golden sanity figures on Middlebury 2003 teddy (shared data; skipped when absent): raw
// winner-take-all of each cost and opencv_sgbm must reach the measured accuracy, with margin.
#include <cmath>
#include <filesystem>
#include <string>

#include <gtest/gtest.h>

#include "stereo/baselines/baselines.h"
#include "stereo/census/census.h"
#include "stereo/costs/costs.h"
#include "stereo/core/io.h"

namespace stereo::census {
namespace {

const std::string kTeddy = std::string(STEREO_SHARED_DATA_DIR) + "/middlebury2003/teddy/";

struct Teddy {
  StereoFrame frame;
  DisparityMap gt;
  cv::Mat nonocc;
};

bool LoadTeddy(Teddy* t) {
  if (!std::filesystem::exists(kTeddy + "imL.png")) return false;
  t->frame.left = io::ReadImage(kTeddy + "imL.png");
  t->frame.right = io::ReadImage(kTeddy + "imR.png");
  t->frame.min_disparity = 0;
  t->frame.max_disparity = 64;
  t->gt = io::ReadScaledPngDisparity(kTeddy + "groundtruth.png", 4.0f);
  t->nonocc = io::ReadImageRaw(kTeddy + "nonocc.png");
  return true;
}

// Fraction of non-occluded GT pixels whose estimate is missing or off by more than `threshold`.
double BadFraction(const Teddy& t, const DisparityMap& estimate, float threshold) {
  int total = 0, bad = 0;
  for (int y = 0; y < t.gt.height(); ++y)
    for (int x = 0; x < t.gt.width(); ++x) {
      if (!DisparityMap::IsValid(t.gt.at(y, x)) || t.nonocc.at<uint8_t>(y, x) == 0) continue;
      ++total;
      const float d = estimate.at(y, x);
      if (!DisparityMap::IsValid(d) || std::fabs(d - t.gt.at(y, x)) > threshold) ++bad;
    }
  return static_cast<double>(bad) / total;
}

// Plain argmin over the cost curve (ties: smallest disparity).
template <typename T>
DisparityMap WinnerTakesAll(const CostVolume& cost) {
  DisparityMap out(cost.width(), cost.height());
  for (int y = 0; y < cost.height(); ++y)
    for (int x = 0; x < cost.width(); ++x) {
      const T* c = cost.pixel<T>(y, x);
      int best = 0;
      for (int k = 1; k < cost.num_disparities(); ++k) {
        if (c[k] < c[best]) best = k;
      }
      out.at(y, x) = static_cast<float>(cost.min_disparity() + best);
    }
  return out;
}

DisparityMap WinnerTakesAll(const CostVolume& cost) {
  return cost.type() == CostType::kU8 ? WinnerTakesAll<uint8_t>(cost) : WinnerTakesAll<float>(cost);
}

TEST(RealData, TeddyRawCostsAndOpenCvSgbmReachGoldenAccuracy) {
  Teddy t;
  if (!LoadTeddy(&t)) GTEST_SKIP() << "shared data not found at " << kTeddy;
  StageRegistry registry;
  RegisterCensusStages(&registry);
  costs::RegisterCostStages(&registry);
  baselines::RegisterBaselineStages(&registry);
  // Non-occluded bad-1 of a raw (unaggregated) WTA, measured with default options:
  // census 0.3425, adcensus 0.4002, cs_census 0.3905, ad 0.7516, bt 0.7986, grad 0.7404.
  // Thresholds add about 0.025 of margin; a broken cost lands far above them.
  struct Expectation { const char* stage; double max_bad1; };
  for (const Expectation& e : {Expectation{"census", 0.37}, Expectation{"adcensus", 0.43},
                               Expectation{"cs_census", 0.42}, Expectation{"ad", 0.78},
                               Expectation{"bt", 0.82}, Expectation{"grad", 0.77}}) {
    registry.Create(e.stage, {})->Run(Context{}, &t.frame);
    const double bad1 = BadFraction(t, WinnerTakesAll(t.frame.cost), 1.0f);
    EXPECT_LT(bad1, e.max_bad1) << e.stage;
    EXPECT_GT(bad1, 0.05) << e.stage << ": a raw cost cannot be this good; the test is broken";
  }
  // opencv_sgbm defaults, measured: bad-1 0.1586, bad-2 0.1295, density 0.8091.
  registry.Create("opencv_sgbm", {})->Run(Context{}, &t.frame);
  EXPECT_LT(BadFraction(t, t.frame.disparity, 2.0f), 0.15);
  EXPECT_GT(t.frame.disparity.Density(), 0.78);
}

}  // namespace
}  // namespace stereo::census
