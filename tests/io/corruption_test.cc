// Randomly damaged files must give a clean exception (or a valid result), never a crash.
// Run under STEREO_SANITIZE=ON to also catch silent out-of-bounds reads.
#include <random>

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>

#include "io_test_util.h"
#include "stereo/base/error.h"
#include "stereo/core/io.h"

namespace stereo::io {
namespace {

using CorruptionTest = testing::TempDirTest;

// Flips bytes, truncates or appends at random; returns the damaged copy.
std::string Damage(const std::string& bytes, std::mt19937* rng) {
  std::string out = bytes;
  std::uniform_int_distribution<int> kind(0, 2);
  std::uniform_int_distribution<size_t> where(0, out.size() - 1);
  std::uniform_int_distribution<int> byte(0, 255);
  switch (kind(*rng)) {
    case 0:
      for (int i = 0; i < 4; ++i) out[where(*rng)] = static_cast<char>(byte(*rng));
      break;
    case 1:
      out.resize(where(*rng));
      break;
    default:
      out.insert(where(*rng), std::string(1 + byte(*rng) % 9, static_cast<char>(byte(*rng))));
      break;
  }
  return out;
}

TEST_F(CorruptionTest, DamagedPfmAndPngNeverCrash) {
  std::mt19937 rng(1234);
  cv::Mat values(7, 5, CV_32FC1);
  cv::randu(values, -10.0f, 10.0f);
  WritePfm(Path("good.pfm"), values);
  const std::string pfm = ReadRaw(Path("good.pfm"));
  cv::Mat disparity(9, 11, CV_16UC1);
  cv::randu(disparity, 0, 65535);
  std::vector<uchar> png_buffer;
  ASSERT_TRUE(cv::imencode(".png", disparity, png_buffer));
  const std::string png(png_buffer.begin(), png_buffer.end());
  int rejected = 0;
  for (int trial = 0; trial < 100; ++trial) {
    WriteRaw(Path("bad.pfm"), Damage(pfm, &rng));
    try {
      const cv::Mat m = ReadPfm(Path("bad.pfm"));
      EXPECT_FALSE(m.empty());
    } catch (const FormatError&) {
      ++rejected;
    }
    WriteRaw(Path("bad.png"), Damage(png, &rng));
    try {
      const DisparityMap d = ReadDisparity(Path("bad.png"));
      EXPECT_FALSE(d.empty());
    } catch (const FormatError&) {
      ++rejected;
    }
  }
  EXPECT_GT(rejected, 100);  // most damage is detected (PFM size check, PNG CRCs)
}

}  // namespace
}  // namespace stereo::io
