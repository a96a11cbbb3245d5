// The disparity of a rectified pair with the built-in "sgm" pipeline, written as a PFM file.
#include <cstdio>

#include "stereo/core/io.h"
#include "stereo/stages/match.h"

int main(int argc, char** argv) {
  if (argc != 4) {
    std::fprintf(stderr, "usage: %s LEFT RIGHT OUT.pfm\n", argv[0]);
    return 2;
  }
  try {
    const cv::Mat left = stereo::io::ReadImageRaw(argv[1]);  // or cv::imread
    const cv::Mat right = stereo::io::ReadImageRaw(argv[2]);
    stereo::MatchOptions options;
    options.max_disparity = 64;  // exclusive: disparities [0, 64)
    const stereo::DisparityMap d = stereo::Match(left, right, "sgm", options);  // NaN = invalid
    stereo::io::WriteDisparity(argv[3], d);  // PFM: INF = invalid
    std::printf("%dx%d, %.1f%% valid\n", d.width(), d.height(), 100.0 * d.Density());
    return 0;
  } catch (const stereo::Error& e) {
    std::fprintf(stderr, "error: %s\n", e.what());
    return 1;
  }
}
