// Tiny dataset trees written into a temporary folder, one per official layout, from synthetic
// pairs (so discovery and loading are tested without /work/shared/data).
#pragma once

#include <filesystem>
#include <string>

#include <opencv2/core.hpp>

#include "stereo/datasets/synthetic.h"

namespace stereo::datasets::testing {

namespace fs = std::filesystem;

// A fresh, empty folder under the system temp dir, removed with everything in it on destruction.
class TempDir {
 public:
  TempDir();
  ~TempDir();
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;
  const fs::path& path() const { return path_; }

 private:
  fs::path path_;
};

// A synthetic pair of the given size whose integer disparities lie in [background, max].
SyntheticPair MakePair(int width, int height, int channels, float background, float max, uint64_t seed);

// 8-bit disparity PNG content: round(d * scale), 0 where invalid (NaN).
cv::Mat ScaledU8(const DisparityMap& d, float scale);
// The GT with every `step`-th pixel (row-major) made invalid, to test sparse GT and INF / 0.
DisparityMap WithHoles(const DisparityMap& d, int step);

void WriteText(const fs::path& path, const std::string& text);
void WriteU8(const fs::path& path, const cv::Mat& image);  // creates parent folders
void WritePfmGt(const fs::path& path, const DisparityMap& d);
void WriteKittiGt(const fs::path& path, const DisparityMap& d);

// Layout writers; each returns the scene folder (or split folder) it wrote.
fs::path WriteMiddlebury2014(const fs::path& root, const SyntheticPair& p);   // middlebury2014/trainingQ/Synth
fs::path WriteEth3d(const fs::path& root, const SyntheticPair& p);            // eth3d/two_view_training/synth
fs::path WriteMiddlebury2005(const fs::path& root, const SyntheticPair& p, const std::string& scene);
fs::path WriteMiddleburyV2(const fs::path& root, const SyntheticPair& p);     // middlebury2001/venus, scale 8
fs::path WriteTsukubaOriginal(const fs::path& root, const SyntheticPair& p);  // orig/tsukuba, scale 16
fs::path WriteIm2Im6(const fs::path& root, const SyntheticPair& p);           // middlebury2003/cones, scale 4
fs::path WriteKitti2012(const fs::path& root, const SyntheticPair& p);        // kitti2012/training, 2 frames
fs::path WriteKitti2015(const fs::path& root, const SyntheticPair& p);        // kitti2015/training
fs::path WriteSceneFlowOfficial(const fs::path& root, const SyntheticPair& p);
fs::path WriteSceneFlowFlat(const fs::path& root, const SyntheticPair& p);

}  // namespace stereo::datasets::testing
