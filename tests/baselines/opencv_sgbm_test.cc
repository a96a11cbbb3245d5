// opencv_sgbm: recovers a known shift, honours the range (negative min, rounding to 16), NaNs.
#include <cmath>
#include <string>

#include <gtest/gtest.h>

#include "stereo/baselines/baselines.h"
#include "stereo/base/error.h"
#include "../census/test_images.h"

namespace stereo::baselines {
namespace {

using census::testing::ShiftedPair;

struct Result {
  int valid = 0, correct = 0, total = 0, out_of_range = 0;
};

Result RunSgbm(const OptionList& options, int channels, int shift, int min_d, int max_d,
               StereoFrame* f) {
  StageRegistry registry;
  RegisterBaselineStages(&registry);
  auto stage = registry.Create("opencv_sgbm", options);
  ShiftedPair(161, 83, channels, shift, 17, &f->left, &f->right);
  f->min_disparity = min_d;
  f->max_disparity = max_d;
  stage->Run(Context{}, f);
  Result r;
  // Only pixels whose match is inside both images and away from OpenCV's invalid left band.
  for (int y = 0; y < f->left.height(); ++y)
    for (int x = 0; x < f->left.width(); ++x) {
      const float d = f->disparity.at(y, x);
      if (DisparityMap::IsValid(d) && (d < min_d || d >= max_d)) ++r.out_of_range;
      if (x < std::max(max_d, 0) + 16 || x >= f->left.width() - 16 + std::min(shift, 0)) continue;
      ++r.total;
      if (!DisparityMap::IsValid(d)) continue;
      ++r.valid;
      if (std::fabs(d - shift) <= 0.5f) ++r.correct;
    }
  return r;
}

TEST(OpenCvSgbm, RecoversAKnownShiftInEveryMode) {
  for (const char* mode : {"sgbm", "hh", "3way", "hh4"}) {
    for (int channels : {1, 3}) {
      StereoFrame f;
      const Result r = RunSgbm({{"mode", mode}}, channels, 7, 0, 32, &f);
      ASSERT_GT(r.total, 5000);
      EXPECT_GT(r.correct, 0.95 * r.total) << mode << " channels " << channels;
      EXPECT_EQ(r.out_of_range, 0);
      EXPECT_EQ(f.disparity.width(), 161);
      EXPECT_TRUE(f.disparity.confidence.empty());
    }
  }
}

TEST(OpenCvSgbm, HonoursNegativeMinDisparityAndFixedPointScale) {
  StereoFrame f;
  const Result r = RunSgbm({}, 1, -5, -16, 8, &f);  // 24 levels: searched as 32
  ASSERT_GT(r.total, 5000);
  // Invalid bands: min + rounded count = -16 + 32 = 16 columns on the left, 16 on the right.
  for (int y = 0; y < f.disparity.height(); ++y) {
    EXPECT_TRUE(std::isnan(f.disparity.at(y, 15)));
    EXPECT_TRUE(std::isnan(f.disparity.at(y, f.disparity.width() - 16)));
  }
  // Values are OpenCV's 1/16-pixel fixed point divided by 16.
  for (int y = 0; y < f.disparity.height(); ++y)
    for (int x = 0; x < f.disparity.width(); ++x) {
      const float d = f.disparity.at(y, x);
      if (std::isfinite(d)) {
        ASSERT_EQ(d * 16.0f, std::round(d * 16.0f));
      }
    }
  EXPECT_GT(r.correct, 0.95 * r.total);
  EXPECT_EQ(r.out_of_range, 0);
}

TEST(OpenCvSgbm, InvalidPixelsAreNaNAndRangeIsNotExceeded) {
  StereoFrame f;
  // True shift 25 lies outside the requested [0, 20) but inside the rounded-up search [0, 32):
  // those matches must not leak out.
  const Result r = RunSgbm({}, 1, 25, 0, 20, &f);
  EXPECT_EQ(r.out_of_range, 0);
  EXPECT_LT(r.correct, 0.01 * r.total + 1);
  // The left band where not every candidate lies inside the right image is invalid.
  for (int y = 0; y < f.disparity.height(); ++y) EXPECT_TRUE(std::isnan(f.disparity.at(y, 0)));
  // A constant image: OpenCV's invalid marker ((min - 1) * 16 = -16) must come out as NaN, never -1.
  StereoFrame flat;
  flat.left = Image::FromMat(cv::Mat(40, 64, CV_8UC1, cv::Scalar(90)), "flat");
  flat.right = flat.left;
  flat.max_disparity = 16;
  StageRegistry registry;
  RegisterBaselineStages(&registry);
  registry.Create("opencv_sgbm", {})->Run(Context{}, &flat);
  int finite_outside = 0;
  for (int y = 0; y < 40; ++y)
    for (int x = 0; x < 64; ++x) {
      const float d = flat.disparity.at(y, x);
      if (std::isfinite(d) && (d < 0 || d >= 16)) ++finite_outside;
    }
  EXPECT_EQ(finite_outside, 0);
  for (int y = 0; y < 40; ++y) EXPECT_TRUE(std::isnan(flat.disparity.at(y, 3)));
}

TEST(OpenCvSgbm, RoundsTheSearchUpToSixteen) {
  EXPECT_EQ(OpenCvNumDisparities(1), 16);
  EXPECT_EQ(OpenCvNumDisparities(16), 16);
  EXPECT_EQ(OpenCvNumDisparities(17), 32);
  EXPECT_EQ(OpenCvNumDisparities(300), 304);
}

TEST(OpenCvSgbm, RejectsBadOptionsAndInputs) {
  StageRegistry registry;
  RegisterBaselineStages(&registry);
  EXPECT_EQ(registry.Find("opencv_sgbm")->kind, StageKind::kOptimization);
  for (const OptionList& bad : std::vector<OptionList>{{{"bs", "4"}},
                                                       {{"bs", "53"}},
                                                       {{"p1", "100"}, {"p2", "50"}},
                                                       {{"uniqueness", "101"}},
                                                       {{"pre_filter_cap", "0"}},
                                                       {{"disp12_max_diff", "-2"}},
                                                       {{"speckle_range", "-1"}},
                                                       {{"mode", "full"}}}) {
    EXPECT_THROW(registry.Create("opencv_sgbm", bad), OptionError) << bad[0].first << "=" << bad[0].second;
  }
  std::string error;
  OpenCvSgbmOptions o;
  o.block_size = 6;
  EXPECT_FALSE(o.IsValid(&error));
  EXPECT_NE(error.find("odd"), std::string::npos);

  // p1 alone above the default p2 (32 * cn * bs^2 = 800 for gray, bs 5) fails at run time.
  auto stage = registry.Create("opencv_sgbm", {{"p1", "900"}});
  StereoFrame f;
  ShiftedPair(64, 32, 1, 3, 5, &f.left, &f.right);
  f.max_disparity = 16;
  EXPECT_THROW(stage->Run(Context{}, &f), InvalidArgument);
  auto tiny = registry.Create("opencv_sgbm", {{"bs", "51"}});
  EXPECT_THROW(tiny->Run(Context{}, &f), InvalidArgument);  // 64x32 image < 51x51 block
  Context small;
  small.max_memory_bytes = 100;
  EXPECT_THROW(registry.Create("opencv_sgbm", {})->Run(small, &f), ResourceError);
}

TEST(Registration, RegistersOpenCvSgbmAsAnOptimisationStage) {
  StageRegistry registry;
  RegisterBaselineStages(&registry);
  const StageInfo* sgbm = registry.Find("opencv_sgbm");
  ASSERT_NE(sgbm, nullptr);
  EXPECT_EQ(sgbm->kind, StageKind::kOptimization);
  EXPECT_EQ(registry.Create("opencv_sgbm", {})->outputs(), kFieldDisparity);
  EXPECT_EQ(registry.Modules(), std::vector<std::string>{"baselines"});
}

}  // namespace
}  // namespace stereo::baselines
