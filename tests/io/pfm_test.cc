#include <cmath>
#include <cstring>
#include <limits>

#include <gtest/gtest.h>

#include "io_test_util.h"
#include "stereo/base/error.h"
#include "stereo/core/io.h"

namespace stereo::io {
namespace {

using PfmTest = testing::TempDirTest;

std::string FloatBytes(float value, bool big_endian) {
  unsigned char b[4];
  std::memcpy(b, &value, 4);  // the test machine is little-endian (x86/ARM)
  if (big_endian) return std::string{char(b[3]), char(b[2]), char(b[1]), char(b[0])};
  return std::string(reinterpret_cast<char*>(b), 4);
}

// Same bit pattern, including the payload of NaN and the sign of INF.
bool SameBits(float a, float b) { return std::memcmp(&a, &b, 4) == 0; }

TEST_F(PfmTest, RoundTripOneChannelOddSizeKeepsInfAndNan) {
  cv::Mat values(97, 131, CV_32FC1);
  for (int y = 0; y < values.rows; ++y)
    for (int x = 0; x < values.cols; ++x) values.at<float>(y, x) = 0.25f * x - 3.0f * y + 1e-3f * (x * y % 7);
  values.at<float>(0, 0) = std::numeric_limits<float>::infinity();
  values.at<float>(96, 130) = -std::numeric_limits<float>::infinity();
  values.at<float>(50, 7) = std::numeric_limits<float>::quiet_NaN();
  const std::string path = Path("a.pfm");
  WritePfm(path, values);
  EXPECT_EQ(ReadRaw(path).substr(0, 12), "Pf\n131 97\n-1");
  const cv::Mat back = ReadPfm(path);
  ASSERT_EQ(back.type(), CV_32FC1);
  ASSERT_EQ(back.size(), values.size());
  for (int y = 0; y < values.rows; ++y)
    for (int x = 0; x < values.cols; ++x)
      ASSERT_TRUE(SameBits(back.at<float>(y, x), values.at<float>(y, x))) << x << "," << y;
  EXPECT_EQ(Listing(), std::vector<std::string>{"a.pfm"});
}

TEST_F(PfmTest, RoundTripThreeChannels) {
  cv::Mat values(5, 3, CV_32FC3);
  for (int y = 0; y < 5; ++y)
    for (int x = 0; x < 3; ++x) values.at<cv::Vec3f>(y, x) = cv::Vec3f(x, y, -0.5f * x * y);
  const std::string path = Path("c.pfm");
  WritePfm(path, values);
  EXPECT_EQ(ReadRaw(path).size(), std::string("PF\n3 5\n-1\n").size() + 5 * 3 * 3 * 4);
  const cv::Mat back = ReadPfm(path);
  ASSERT_EQ(back.type(), CV_32FC3);
  EXPECT_EQ(cv::norm(back, values, cv::NORM_INF), 0.0);
}

TEST_F(PfmTest, HandMadeBigEndianFileIsReadBottomToTop) {
  // 2 x 3 map; file rows are bottom-to-top, so file row 0 = image row 2. Odd whitespace layout.
  std::string bytes = "Pf \n 2\t3\r\n  1.0\n";
  const float file_rows[3][2] = {{5.0f, 6.0f}, {3.0f, 4.0f}, {1.0f, 2.5f}};
  for (const auto& row : file_rows)
    for (float v : row) bytes += FloatBytes(v, /*big_endian=*/true);
  const std::string path = Path("be.pfm");
  WriteRaw(path, bytes);
  const cv::Mat m = ReadPfm(path);
  ASSERT_EQ(m.rows, 3);
  ASSERT_EQ(m.cols, 2);
  EXPECT_EQ(m.at<float>(0, 0), 1.0f);
  EXPECT_EQ(m.at<float>(0, 1), 2.5f);
  EXPECT_EQ(m.at<float>(1, 0), 3.0f);
  EXPECT_EQ(m.at<float>(2, 1), 6.0f);
}

TEST_F(PfmTest, HandMadeLittleEndianWithCrLfHeader) {
  std::string bytes = "Pf\r\n1 2\r\n-0.003922\r\n";
  bytes += FloatBytes(7.0f, false) + FloatBytes(std::numeric_limits<float>::infinity(), false);
  const std::string path = Path("le.pfm");
  WriteRaw(path, bytes);
  const cv::Mat m = ReadPfm(path);
  ASSERT_EQ(m.size(), cv::Size(1, 2));
  EXPECT_TRUE(std::isinf(m.at<float>(0, 0)));
  EXPECT_EQ(m.at<float>(1, 0), 7.0f);
}

TEST_F(PfmTest, TruncatedFileNamesExpectedAndActualBytes) {
  std::string bytes = "Pf\n4 3\n-1\n" + std::string(4 * 3 * 4 - 5, '\0');
  const std::string path = Path("short.pfm");
  WriteRaw(path, bytes);
  try {
    ReadPfm(path);
    FAIL() << "no exception";
  } catch (const FormatError& e) {
    const std::string message = e.what();
    EXPECT_NE(message.find("48 bytes"), std::string::npos) << message;
    EXPECT_NE(message.find("43 bytes"), std::string::npos) << message;
    EXPECT_NE(message.find("short.pfm"), std::string::npos) << message;
  }
  // Extra data is as wrong as missing data: the header and the payload disagree.
  WriteRaw(path, "Pf\n1 1\n-1\n" + std::string(8, '\0'));
  EXPECT_THROW(ReadPfm(path), FormatError);
}

TEST_F(PfmTest, BadHeadersAreFormatErrors) {
  const std::string data4(4, '\0');
  const std::vector<std::string> bad = {
      "",                                        // empty
      "P6\n1 1\n255\n" + data4,                  // wrong magic
      "pf\n1 1\n-1\n" + data4,                   // magic is case-sensitive
      "Pf\n0 1\n-1\n",                           // zero width
      "Pf\n-1 1\n-1\n" + data4,                  // negative width
      "Pf\n1.5 1\n-1\n" + data4,                 // fractional width
      "Pf\n1 1\n0\n" + data4,                    // zero scale
      "Pf\n1 1\nnan\n" + data4,                  // non-finite scale
      "Pf\n1 1\n-1x\n" + data4,                  // trailing garbage on the scale
      "Pf\n1 1",                                 // header ends early
      "Pf\n100000 100000\n-1\n" + data4,         // 1e10 pixels: over the limit
      "Pf\n99999999999999999999 1\n-1\n",        // overflowing dimension
      "Pf\n1073741824 1073741824\n-1\n" + data4, // dims whose byte count overflows 32 bits
      std::string("\x89PNG\r\n\x1a\n garbage", 17),
  };
  const std::string path = Path("bad.pfm");
  for (size_t i = 0; i < bad.size(); ++i) {
    WriteRaw(path, bad[i]);
    EXPECT_THROW(ReadPfm(path), FormatError) << "case " << i;
  }
}

TEST_F(PfmTest, MissingFileIsIoError) {
  EXPECT_THROW(ReadPfm(Path("nope.pfm")), IoError);
  EXPECT_THROW(ReadPfm(dir_.string()), IoError);  // a directory
}

TEST_F(PfmTest, WriteRejectsOtherTypes) {
  EXPECT_THROW(WritePfm(Path("x.pfm"), cv::Mat(2, 2, CV_8UC1)), InvalidArgument);
  EXPECT_THROW(WritePfm(Path("x.pfm"), cv::Mat()), InvalidArgument);
  EXPECT_THROW(WritePfm(Path("nodir/x.pfm"), cv::Mat(2, 2, CV_32FC1, 1.0f)), IoError);
  EXPECT_TRUE(Listing().empty());
}

TEST(PfmShared, MiddleburyMotorcycleGroundTruth) {
  if (!testing::SharedDataAvailable()) GTEST_SKIP() << "no shared data";
  const std::string path = std::string(STEREO_SHARED_DATA_DIR) + "/middlebury2014/trainingQ/Motorcycle/disp0GT.pfm";
  const cv::Mat m = ReadPfm(path);
  ASSERT_EQ(m.size(), cv::Size(741, 497));
  // Values checked with an independent reader (Python struct, rows flipped by hand).
  EXPECT_FLOAT_EQ(m.at<float>(0, 0), 11.363926f);
  EXPECT_FLOAT_EQ(m.at<float>(250, 370), 51.595764f);
  EXPECT_FLOAT_EQ(m.at<float>(496, 740), 59.103390f);
  EXPECT_FLOAT_EQ(m.at<float>(400, 100), 42.036583f);
  int infinite = 0;
  for (int y = 0; y < m.rows; ++y)
    for (int x = 0; x < m.cols; ++x) infinite += std::isinf(m.at<float>(y, x)) ? 1 : 0;
  EXPECT_EQ(infinite, 7684);
}

}  // namespace
}  // namespace stereo::io
