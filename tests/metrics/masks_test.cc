// Mask helpers, and end-to-end figures on the shared real data (skipped without it). The
// expected pixel counts and sums come from an independent decode of the PNG/PFM files
// (zlib + palette + row flipping by hand in Python).
#include <unistd.h>

#include <cmath>
#include <filesystem>

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>

#include "metrics_test_util.h"
#include "stereo/base/error.h"
#include "stereo/core/io.h"
#include "stereo/core/metrics.h"

namespace stereo::metrics {
namespace {

using testing::kNaN;
using testing::MapOf;
using testing::MaskOf;

std::string Shared(const std::string& relative) { return std::string(STEREO_SHARED_DATA_DIR) + "/" + relative; }
bool HaveShared() { return std::filesystem::exists(STEREO_SHARED_DATA_DIR); }

TEST(Masks, FromGroundTruthAndFromOcclusion) {
  const cv::Mat noc = NonoccludedMaskFromGroundTruth(MapOf({{1, kNaN, 0}}));
  EXPECT_EQ(cv::countNonZero(noc != MaskOf({{255, 128, 255}})), 0);
  const cv::Mat from_occ = NonoccludedMaskFromOcclusion(MaskOf({{0, 1, 255}}));
  EXPECT_EQ(cv::countNonZero(from_occ != MaskOf({{255, 128, 128}})), 0);
  EXPECT_THROW(NonoccludedMaskFromOcclusion(cv::Mat(2, 2, CV_16UC1)), InvalidArgument);
  EXPECT_THROW(NonoccludedMaskFromGroundTruth(DisparityMap()), InvalidArgument);
}

TEST(Masks, ReadMaskAcceptsGrayAndEqualChannelsOnly) {
  const std::string dir = std::filesystem::temp_directory_path() / ("stereo_masks_test_" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  const cv::Mat gray = MaskOf({{0, 128, 255}});
  ASSERT_TRUE(cv::imwrite(dir + "/gray.png", gray));
  EXPECT_EQ(cv::countNonZero(ReadMask(dir + "/gray.png") != gray), 0);
  cv::Mat colour(1, 3, CV_8UC3, cv::Scalar(9, 9, 9));
  ASSERT_TRUE(cv::imwrite(dir + "/equal.png", colour));
  EXPECT_EQ(ReadMask(dir + "/equal.png").type(), CV_8UC1);
  colour.at<cv::Vec3b>(0, 2)[1] = 10;
  ASSERT_TRUE(cv::imwrite(dir + "/colour.png", colour));
  EXPECT_THROW(ReadMask(dir + "/colour.png"), FormatError);
  ASSERT_TRUE(cv::imwrite(dir + "/wide.png", cv::Mat(2, 2, CV_16UC1, cv::Scalar(3))));
  EXPECT_THROW(ReadMask(dir + "/wide.png"), FormatError);
  EXPECT_THROW(ReadMask(dir + "/missing.png"), IoError);
  std::filesystem::remove_all(dir);
}

TEST(MetricsShared, TsukubaZeroEstimateSplitByPaletteMask) {
  if (!HaveShared()) GTEST_SKIP() << "no shared data";
  const DisparityMap gt = io::ReadDisparity(Shared("middlebury2001/tsukuba/groundtruth.png"), 16.0f);
  EvaluationMasks masks;
  masks.nonoccluded = ReadMask(Shared("middlebury2001/tsukuba/nonocc.png"));  // 1-bit palette
  DisparityMap zero(gt.width(), gt.height());
  zero.values.setTo(0.0f);
  MetricsOptions options;
  options.bad_thresholds = {4.5f};
  const SceneMetrics m = Evaluate(zero, gt, masks, options);
  // Errors are the GT values themselves: sums 595168 (all), 581404 (noc), 13764 (occ).
  EXPECT_EQ(m.all.num_pixels, 87696u);
  EXPECT_EQ(m.nonoccluded.num_pixels, 85438u);
  EXPECT_EQ(m.occluded.num_pixels, 2258u);
  EXPECT_NEAR(m.all.epe, 595168.0 / 87696, 1e-9);
  EXPECT_NEAR(m.nonoccluded.epe, 581404.0 / 85438, 1e-9);
  EXPECT_NEAR(m.occluded.epe, 13764.0 / 2258, 1e-9);
  // The smallest GT value is 5 > 4.5, so every pixel is bad.
  EXPECT_NEAR(m.all.bad[0], 100.0, 1e-9);
  // a90: k = ceil(0.9 * 87696) = 78927. Cumulative counts of the GT values: 5: 50668,
  // 6: 57263, 7: 58413, 8: 71587, 10: 77142, 11: 81972, 14: 87696 -> the 78927th error is 11.
  EXPECT_EQ(m.all.a90, 11.0);
}

TEST(MetricsShared, MotorcycleShiftedGroundTruth) {
  if (!HaveShared()) GTEST_SKIP() << "no shared data";
  const std::string dir = "middlebury2014/trainingQ/Motorcycle/";
  const DisparityMap gt = io::ReadDisparity(Shared(dir + "disp0GT.pfm"));
  const io::MiddleburyCalib calib = io::ReadMiddleburyCalib(Shared(dir + "calib.txt"));
  EvaluationMasks masks;
  masks.nonoccluded = ReadMask(Shared(dir + "mask0nocc.png"));
  DisparityMap est;
  est.values = gt.values + 1.5f;  // NaN stays NaN: unknown GT is skipped anyway
  MetricsOptions options;
  options.semantics = Semantics::kMiddlebury;
  options.max_disparity = static_cast<float>(calib.ndisp);  // 70 > GT max 62.9 + 1.5: no clipping
  options.bad_thresholds = {1.0f, 2.0f};
  const SceneMetrics m = Evaluate(est, gt, masks, options);
  EXPECT_EQ(m.all.num_pixels, 360593u);
  EXPECT_EQ(m.nonoccluded.num_pixels, 319078u);
  EXPECT_EQ(m.occluded.num_pixels, 41515u);
  EXPECT_NEAR(m.all.epe, 1.5, 1e-5);  // float rounding of gt + 1.5
  EXPECT_NEAR(m.all.bad[0], 100.0, 1e-9);
  EXPECT_NEAR(m.all.bad[1], 0.0, 1e-9);
  EXPECT_NEAR(m.all.density, 100.0, 1e-9);
  // Clipping at ndisp = 60 moves the largest estimates down: fewer than all pixels stay at 1.5.
  options.max_disparity = 60.0f;
  const SceneMetrics clipped = Evaluate(est, gt, masks, options);
  EXPECT_LT(clipped.all.epe, 1.5);
  EXPECT_GT(clipped.all.bad[1], 0.0);  // gt > 62 clipped to 60: errors > 2
}

}  // namespace
}  // namespace stereo::metrics
