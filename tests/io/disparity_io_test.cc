#include <cmath>
#include <limits>

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>

#include "io_test_util.h"
#include "stereo/base/error.h"
#include "stereo/core/io.h"

namespace stereo::io {
namespace {

using DisparityIoTest = testing::TempDirTest;
constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();
constexpr float kInf = std::numeric_limits<float>::infinity();

// Manual loops: OpenCV's vectorised compare does not follow IEEE rules for NaN.
int CountNan(const DisparityMap& map) {
  int count = 0;
  for (int y = 0; y < map.height(); ++y)
    for (int x = 0; x < map.width(); ++x) count += std::isnan(map.at(y, x)) ? 1 : 0;
  return count;
}
float MaxValid(const DisparityMap& map) {
  float best = -kInf;
  for (int y = 0; y < map.height(); ++y)
    for (int x = 0; x < map.width(); ++x)
      if (DisparityMap::IsValid(map.at(y, x))) best = std::max(best, map.at(y, x));
  return best;
}
bool SameMaps(const DisparityMap& a, const DisparityMap& b) {
  if (a.values.size() != b.values.size()) return false;
  for (int y = 0; y < a.height(); ++y)
    for (int x = 0; x < a.width(); ++x) {
      const float u = a.at(y, x), v = b.at(y, x);
      if (!(u == v || (std::isnan(u) && std::isnan(v)))) return false;
    }
  return true;
}

TEST_F(DisparityIoTest, KittiRoundTripQuantisesTo1Over256) {
  DisparityMap map(131, 97);
  for (int y = 0; y < 97; ++y)
    for (int x = 0; x < 131; ++x) map.at(y, x) = (x * 97 + y) % 5 == 0 ? kNaN : 0.013f * x * y * 1.37f;
  map.at(3, 4) = 0.001f;    // rounds to code 0, stored as 1 (0 would mean invalid)
  map.at(3, 5) = 255.99f;   // largest storable value
  map.at(3, 6) = 0.0f;      // zero is valid too, stored as 1/256
  const std::string path = Path("d.png");
  WriteDisparity(path, map);
  const cv::Mat raw = cv::imread(path, cv::IMREAD_UNCHANGED);
  ASSERT_EQ(raw.type(), CV_16UC1);
  EXPECT_EQ(raw.at<uint16_t>(3, 4), 1);
  EXPECT_EQ(raw.at<uint16_t>(3, 5), 65533);  // round(255.99 * 256) = round(65533.44)
  EXPECT_EQ(raw.at<uint16_t>(3, 6), 1);
  EXPECT_EQ(raw.at<uint16_t>(0, 0), 0);       // NaN -> 0
  const DisparityMap back = ReadDisparity(path);
  ASSERT_EQ(back.values.size(), map.values.size());
  for (int y = 0; y < 97; ++y) {
    for (int x = 0; x < 131; ++x) {
      const float d = map.at(y, x);
      if (std::isnan(d)) {
        ASSERT_TRUE(std::isnan(back.at(y, x))) << x << "," << y;
      } else {
        const float expected = std::max(1.0f, std::round(d * 256.0f)) / 256.0f;
        ASSERT_EQ(back.at(y, x), expected) << x << "," << y;
      }
    }
  }
  const DisparityMap kitti = ReadKittiDisparity(path);
  EXPECT_TRUE(SameMaps(kitti, back));
  EXPECT_EQ(CountNan(back), CountNan(map));
}

TEST_F(DisparityIoTest, KittiRejectsOutOfRangeNamingTheValue) {
  DisparityMap map(3, 2);
  map.values.setTo(1.0f);
  map.at(1, 2) = -0.5f;
  try {
    WriteKittiDisparity(Path("neg.png"), map);
    FAIL() << "no exception";
  } catch (const InvalidArgument& e) {
    EXPECT_NE(std::string(e.what()).find("-0.5"), std::string::npos) << e.what();
  }
  map.at(1, 2) = 256.0f;
  try {
    WriteDisparity(Path("big.png"), map);
    FAIL() << "no exception";
  } catch (const InvalidArgument& e) {
    EXPECT_NE(std::string(e.what()).find("256"), std::string::npos) << e.what();
  }
  EXPECT_TRUE(Listing().empty());  // nothing written, no temporary left
}

TEST_F(DisparityIoTest, PfmDisparityUsesInfForInvalid) {
  DisparityMap map(3, 2);
  map.at(0, 0) = 1.5f;
  map.at(1, 2) = -2.25f;  // negative disparities are fine in PFM
  const std::string path = Path("d.pfm");
  WriteDisparity(path, map);
  const cv::Mat raw = ReadPfm(path);
  EXPECT_TRUE(std::isinf(raw.at<float>(0, 1)));
  EXPECT_EQ(raw.at<float>(1, 2), -2.25f);
  const DisparityMap back = ReadDisparity(path);
  EXPECT_EQ(back.at(0, 0), 1.5f);
  EXPECT_EQ(back.at(1, 2), -2.25f);
  EXPECT_TRUE(std::isnan(back.at(0, 1)));
  EXPECT_NEAR(back.Density(), 2.0 / 6.0, 1e-12);
}

TEST_F(DisparityIoTest, PfmInfinitiesAndNansBecomeNan) {
  cv::Mat values(1, 4, CV_32FC1);
  values.at<float>(0, 0) = kInf;
  values.at<float>(0, 1) = -kInf;
  values.at<float>(0, 2) = kNaN;
  values.at<float>(0, 3) = 4.0f;
  // Content decides, not the extension: a PFM named .bin is still read as PFM.
  const std::string path = Path("d.bin");
  WritePfm(path, values);
  const DisparityMap map = ReadDisparity(path);
  for (int x = 0; x < 3; ++x) EXPECT_TRUE(std::isnan(map.at(0, x)));
  EXPECT_EQ(map.at(0, 3), 4.0f);
  cv::Mat colour(2, 2, CV_32FC3, cv::Scalar(1, 2, 3));
  WritePfm(Path("c.pfm"), colour);
  EXPECT_THROW(ReadDisparity(Path("c.pfm")), FormatError);
}

TEST_F(DisparityIoTest, EightBitNeedsAScale) {
  cv::Mat gray(2, 3, CV_8UC1, cv::Scalar(0));
  gray.at<uchar>(0, 1) = 16;
  gray.at<uchar>(1, 2) = 57;
  const std::string path = Path("gt.png");
  ASSERT_TRUE(cv::imwrite(path, gray));
  EXPECT_THROW(ReadDisparity(path), InvalidArgument);
  EXPECT_THROW(ReadScaledPngDisparity(path, 0.0f), InvalidArgument);
  EXPECT_THROW(ReadKittiDisparity(path), FormatError);  // 8-bit is not KITTI
  const DisparityMap map = ReadDisparity(path, 4.0f);
  EXPECT_TRUE(std::isnan(map.at(0, 0)));
  EXPECT_EQ(map.at(0, 1), 4.0f);
  EXPECT_EQ(map.at(1, 2), 14.25f);
  EXPECT_EQ(ReadScaledPngDisparity(path, 8.0f).at(0, 1), 2.0f);
}

TEST_F(DisparityIoTest, ColourPngWithDifferentChannelsIsRejected) {
  cv::Mat colour(2, 2, CV_8UC3, cv::Scalar(10, 10, 10));
  ASSERT_TRUE(cv::imwrite(Path("equal.png"), colour));
  EXPECT_EQ(ReadScaledPngDisparity(Path("equal.png"), 2.0f).at(1, 1), 5.0f);
  colour.at<cv::Vec3b>(1, 0) = cv::Vec3b(10, 11, 10);
  ASSERT_TRUE(cv::imwrite(Path("colour.png"), colour));
  EXPECT_THROW(ReadScaledPngDisparity(Path("colour.png"), 2.0f), FormatError);
}

TEST_F(DisparityIoTest, WriteRejectsUnknownExtensionAndEmptyMaps) {
  DisparityMap map(2, 2);
  EXPECT_THROW(WriteDisparity(Path("d.tif"), map), InvalidArgument);
  EXPECT_THROW(WriteDisparity(Path("d.pfm"), DisparityMap()), InvalidArgument);
  EXPECT_THROW(ReadDisparity(Path("missing.png")), IoError);
  EXPECT_TRUE(Listing().empty());
}

TEST(DisparityIoShared, TsukubaPaletteGroundTruth) {
  if (!testing::SharedDataAvailable()) GTEST_SKIP() << "no shared data";
  const std::string path = std::string(STEREO_SHARED_DATA_DIR) + "/middlebury2001/tsukuba/groundtruth.png";
  const DisparityMap gt = ReadDisparity(path, 16.0f);
  ASSERT_EQ(gt.width(), 384);
  ASSERT_EQ(gt.height(), 288);
  // Expected values from an independent decode (zlib + the 4-bit palette, by hand in Python):
  // the palette holds gray levels 0, 80, 96, 112, 128, 160, 176, 224.
  EXPECT_TRUE(std::isnan(gt.at(0, 0)));       // border: unknown
  EXPECT_TRUE(std::isnan(gt.at(287, 383)));
  EXPECT_EQ(gt.at(100, 100), 5.0f);           // gray 80
  EXPECT_EQ(gt.at(150, 200), 8.0f);           // gray 128
  EXPECT_EQ(gt.at(200, 150), 11.0f);          // gray 176
  EXPECT_EQ(gt.at(50, 300), 5.0f);
  EXPECT_EQ(MaxValid(gt), 14.0f);             // gray 224
  EXPECT_EQ(cv::countNonZero(gt.values == 14.0f), 5724);
  EXPECT_EQ(CountNan(gt), 22896);  // NaN pixels (gray 0)
}

TEST(DisparityIoShared, KittiGroundTruth) {
  if (!testing::SharedDataAvailable()) GTEST_SKIP() << "no shared data";
  const std::string path = std::string(STEREO_SHARED_DATA_DIR) + "/kitti2015/training/disp_occ_0/000046_10.png";
  const DisparityMap gt = ReadDisparity(path);
  ASSERT_EQ(gt.width(), 1242);
  ASSERT_EQ(gt.height(), 375);
  EXPECT_NEAR(MaxValid(gt), 65.7, 0.1);  // SOURCES.md: GT max about 65.7 px
  EXPECT_GT(gt.Density(), 0.05);
  EXPECT_LT(gt.Density(), 0.5);
}

}  // namespace
}  // namespace stereo::io
