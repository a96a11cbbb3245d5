#include <cmath>

#include <gtest/gtest.h>

#include "io_test_util.h"
#include "stereo/base/error.h"
#include "stereo/core/io.h"

namespace stereo::io {
namespace {

using CalibTest = testing::TempDirTest;

TEST_F(CalibTest, HandWrittenFileWithWindowsLineEndingsAndExtraKeys) {
  WriteRaw(Path("calib.txt"),
           "cam0=[1000 0 300.5; 0 1000 250; 0 0 1]\r\n"
           "cam1=[1000 0 320.5; 0 1000 250; 0 0 1]\r\n"
           "\r\n"
           "doffs=20\r\nbaseline=150.5\r\nwidth=640\r\nheight=480\r\nndisp=128\r\n"
           "isint=0\r\nvmin=10\r\nvmax=99\r\ndyavg=0.1\r\ndymax=0.2\r\n");
  const MiddleburyCalib c = ReadMiddleburyCalib(Path("calib.txt"));
  EXPECT_EQ(c.focal_px, 1000.0);
  EXPECT_EQ(c.cx0, 300.5);
  EXPECT_EQ(c.cy0, 250.0);
  EXPECT_EQ(c.cx1, 320.5);
  EXPECT_EQ(c.doffs, 20.0);
  EXPECT_EQ(c.baseline, 150.5);
  EXPECT_EQ(c.width, 640);
  EXPECT_EQ(c.height, 480);
  EXPECT_EQ(c.ndisp, 128);
  EXPECT_TRUE(c.has_vmin_vmax);
  EXPECT_EQ(c.vmin, 10);
  EXPECT_EQ(c.vmax, 99);

  // Depth = baseline * f / (d + doffs): 150.5 * 1000 / (10 + 20).
  DisparityMap d(2, 1);
  d.at(0, 0) = 10.0f;
  const cv::Mat depth = DepthFromDisparity(c, d);
  EXPECT_FLOAT_EQ(depth.at<float>(0, 0), 150.5f * 1000.0f / 30.0f);
  EXPECT_TRUE(std::isnan(depth.at<float>(0, 1)));
}

TEST_F(CalibTest, DoffsFollowsFromCam1WhenAbsent) {
  WriteRaw(Path("calib.txt"), "cam0=[500 0 100; 0 500 50; 0 0 1]\ncam1=[500 0 112.5; 0 500 50; 0 0 1]\nbaseline=0.5\n");
  const MiddleburyCalib c = ReadMiddleburyCalib(Path("calib.txt"));
  EXPECT_EQ(c.doffs, 12.5);
  EXPECT_EQ(c.ndisp, 0);
  EXPECT_FALSE(c.has_vmin_vmax);
}

TEST_F(CalibTest, IsintIsABooleanDefaultingToFalse) {
  const std::string base = "cam0=[1 0 0; 0 1 0; 0 0 1]\nbaseline=1\n";
  WriteRaw(Path("calib.txt"), base);
  EXPECT_FALSE(ReadMiddleburyCalib(Path("calib.txt")).isint);
  WriteRaw(Path("calib.txt"), base + "isint=0\n");
  EXPECT_FALSE(ReadMiddleburyCalib(Path("calib.txt")).isint);
  WriteRaw(Path("calib.txt"), base + "isint=1\n");
  EXPECT_TRUE(ReadMiddleburyCalib(Path("calib.txt")).isint);
  for (const char* bad : {"isint=2\n", "isint=-1\n", "isint=yes\n"}) {
    WriteRaw(Path("calib.txt"), base + bad);
    try {
      ReadMiddleburyCalib(Path("calib.txt"));
      ADD_FAILURE() << "accepted " << bad;
    } catch (const FormatError& e) {
      EXPECT_NE(std::string(e.what()).find("isint"), std::string::npos) << e.what();
    }
  }
}

TEST_F(CalibTest, ErrorsNameTheKeyAndLine) {
  struct Case { std::string text; std::string needle; };
  const std::vector<Case> cases = {
      {"baseline=1\n", "cam0"},
      {"cam0=[1 0 0; 0 1 0; 0 0 1]\n", "baseline"},
      {"cam0=[1 0 0; 0 1 0; 0 0]\nbaseline=1\n", "line 1"},
      {"cam0=1 0 0\nbaseline=1\n", "cam0"},
      {"cam0=[1 0 0; 0 1 0; 0 0 1]\nbaseline=abc\n", "line 2 (baseline)"},
      {"cam0=[1 0 0; 0 1 0; 0 0 1]\nbaseline=1\nwidth=64.5\n", "width"},
      {"cam0=[1 0 0; 0 1 0; 0 0 1]\nbaseline=1\njunk line\n", "line 3"},
      {"cam0=[0 0 0; 0 1 0; 0 0 1]\nbaseline=1\n", "focal"},
      {"cam0=[1 0 0; 0 1 0; 0 0 1]\nbaseline=-2\n", "baseline"},
  };
  for (const Case& c : cases) {
    WriteRaw(Path("calib.txt"), c.text);
    try {
      ReadMiddleburyCalib(Path("calib.txt"));
      ADD_FAILURE() << "no exception for: " << c.text;
    } catch (const FormatError& e) {
      EXPECT_NE(std::string(e.what()).find(c.needle), std::string::npos) << e.what();
    }
  }
  EXPECT_THROW(ReadMiddleburyCalib(Path("none.txt")), IoError);
}

TEST(CalibShared, MiddleburyMotorcycle) {
  if (!testing::SharedDataAvailable()) GTEST_SKIP() << "no shared data";
  const MiddleburyCalib c =
      ReadMiddleburyCalib(std::string(STEREO_SHARED_DATA_DIR) + "/middlebury2014/trainingQ/Motorcycle/calib.txt");
  EXPECT_EQ(c.focal_px, 999.421);
  EXPECT_EQ(c.cx0, 294.182);
  EXPECT_EQ(c.cy0, 252.932);
  EXPECT_EQ(c.cx1, 326.96);
  EXPECT_EQ(c.doffs, 32.778);
  EXPECT_EQ(c.baseline, 193.001);
  EXPECT_EQ(c.width, 741);
  EXPECT_EQ(c.height, 497);
  EXPECT_EQ(c.ndisp, 70);
  EXPECT_TRUE(c.has_vmin_vmax);
  EXPECT_EQ(c.vmin, 7);
  EXPECT_EQ(c.vmax, 65);
}

TEST(CalibShared, Eth3dTerrace) {
  if (!testing::SharedDataAvailable()) GTEST_SKIP() << "no shared data";
  const MiddleburyCalib c =
      ReadMiddleburyCalib(std::string(STEREO_SHARED_DATA_DIR) + "/eth3d/two_view_training/terrace/calib.txt");
  EXPECT_EQ(c.focal_px, 711.499);
  EXPECT_EQ(c.cx0, 376.135);
  EXPECT_EQ(c.cx1, 376.135);
  EXPECT_EQ(c.doffs, 0.0);
  EXPECT_EQ(c.baseline, 59.9432);
  EXPECT_EQ(c.width, 713);
  EXPECT_EQ(c.height, 434);
  EXPECT_EQ(c.ndisp, 713);
  EXPECT_FALSE(c.has_vmin_vmax);
}

}  // namespace
}  // namespace stereo::io
