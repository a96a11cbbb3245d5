#include <sys/stat.h>
#include <unistd.h>

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>

#include "io_test_util.h"
#include "stereo/base/error.h"
#include "stereo/core/io.h"

namespace stereo::io {
namespace {

using ImageIoTest = testing::TempDirTest;

TEST_F(ImageIoTest, SixteenBitAndColourAreCanonicalised) {
  cv::Mat wide(3, 5, CV_16UC1, cv::Scalar(257 * 10));
  WriteImage(Path("w.png"), wide);
  const Image image = ReadImage(Path("w.png"));
  EXPECT_EQ(image.source_bit_depth, 16);
  EXPECT_EQ(image.channels(), 1);
  EXPECT_FLOAT_EQ(image.pixels.at<float>(2, 4), 10.0f);
  cv::Mat rgba(4, 3, CV_8UC4, cv::Scalar(1, 2, 3, 200));
  WriteImage(Path("c.png"), rgba);
  const Image colour = ReadImage(Path("c.png"));
  EXPECT_EQ(colour.channels(), 3);
  EXPECT_EQ(colour.pixels.at<cv::Vec3f>(3, 2), cv::Vec3f(1, 2, 3));
  EXPECT_EQ(ReadImageRaw(Path("c.png")).type(), CV_8UC4);
  EXPECT_EQ(Listing(), (std::vector<std::string>{"c.png", "w.png"}));
}

TEST_F(ImageIoTest, MissingFileIsIoErrorNamingThePath) {
  try {
    ReadImage(Path("left.png"));
    FAIL() << "no exception";
  } catch (const IoError& e) {
    EXPECT_NE(std::string(e.what()).find("left.png"), std::string::npos);
  }
  EXPECT_THROW(ReadImage(dir_.string()), IoError);
}

TEST_F(ImageIoTest, UnreadableFileIsIoError) {
  if (::geteuid() == 0) GTEST_SKIP() << "root reads every file";
  WriteImage(Path("p.png"), cv::Mat(2, 2, CV_8UC1, cv::Scalar(7)));
  ASSERT_EQ(::chmod(Path("p.png").c_str(), 0), 0);
  EXPECT_THROW(ReadImage(Path("p.png")), IoError);
}

TEST_F(ImageIoTest, CorruptOrTruncatedPngIsFormatError) {
  cv::Mat image(64, 64, CV_8UC3);
  cv::randu(image, 0, 255);
  std::vector<uchar> png;
  ASSERT_TRUE(cv::imencode(".png", image, png));
  const std::string bytes(png.begin(), png.end());
  WriteRaw(Path("half.png"), bytes.substr(0, bytes.size() / 2));
  EXPECT_THROW(ReadImage(Path("half.png")), FormatError);
  WriteRaw(Path("header.png"), bytes.substr(0, 8));
  EXPECT_THROW(ReadImage(Path("header.png")), FormatError);
  WriteRaw(Path("garbage.png"), std::string(1000, 'x'));
  EXPECT_THROW(ReadImage(Path("garbage.png")), FormatError);
  WriteRaw(Path("empty.png"), "");
  EXPECT_THROW(ReadImageRaw(Path("empty.png")), FormatError);
  std::string flipped = bytes;
  for (size_t i = 100; i < flipped.size(); i += 7) flipped[i] = static_cast<char>(~flipped[i]);
  WriteRaw(Path("flipped.png"), flipped);
  EXPECT_THROW(ReadImage(Path("flipped.png")), FormatError);
}

TEST_F(ImageIoTest, WriteImageNeedsAKnownExtension) {
  const cv::Mat image(2, 2, CV_8UC1, cv::Scalar(1));
  EXPECT_THROW(WriteImage(Path("noext"), image), InvalidArgument);
  EXPECT_THROW(WriteImage(Path("x.unknownformat"), image), InvalidArgument);
  EXPECT_THROW(WriteImage(Path("x.png"), cv::Mat()), InvalidArgument);
  EXPECT_TRUE(Listing().empty());
}

TEST(ImageIoShared, TsukubaLeftImage) {
  if (!testing::SharedDataAvailable()) GTEST_SKIP() << "no shared data";
  const Image image = ReadImage(std::string(STEREO_SHARED_DATA_DIR) + "/middlebury2001/tsukuba/imL.png");
  EXPECT_EQ(image.width(), 384);
  EXPECT_EQ(image.height(), 288);
  EXPECT_EQ(image.channels(), 3);
  EXPECT_EQ(image.source_bit_depth, 8);
}

}  // namespace
}  // namespace stereo::io
