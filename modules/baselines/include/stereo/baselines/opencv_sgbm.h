// opencv_sgbm: cv::StereoSGBM as an optimisation stage (images -> disparity), the peer for
// benchmarks and accuracy tables (the `sgbm` preset is opencv_sgbm with these defaults).
//
// * Inputs are converted with Image::ToU8() (8-bit scale, rounded), gray or colour as given; cn
//   below is their channel count.
// * The range [min_disparity, max_disparity) of the frame is honoured, min may be negative.
//   OpenCV needs numDisparities to be a multiple of 16, so the search runs over
//   num_disparities rounded *up* to the next multiple of 16; disparities it finds beyond the
//   requested max_disparity are reported invalid (NaN), so the output always lies in the range.
// * OpenCV's fixed-point output (1/16 px) becomes float pixels; its invalid value
//   ((minDisparity - 1) * 16) becomes NaN. As in OpenCV, the bands where not every candidate
//   match lies in the right image are invalid: the leftmost min_disparity +
//   OpenCvNumDisparities(n) columns and, for a negative min_disparity, the rightmost
//   -min_disparity columns.
// * Only disparity is written (no confidence, no right-view map).
#pragma once

#include <string>

#include "stereo/core/options.h"
#include "stereo/core/stage.h"

namespace stereo::baselines {

struct OpenCvSgbmOptions {
  enum class Mode { kSgbm, kHh, kThreeWay, kHh4 };
  Mode mode = Mode::kSgbm;     // sgbm: 5 paths single pass; hh: full 8 paths (W*H*D*2 bytes more
                               // memory); 3way: fast 3-way parallel variant; hh4: 4 paths
  int block_size = 5;          // matching block side in pixels, odd, 1..51
  int p1 = 0;                  // penalty for a +-1 disparity change; 0 = 8 * cn * block_size^2
  int p2 = 0;                  // penalty for larger jumps, > p1; 0 = 32 * cn * block_size^2
  int disp12_max_diff = 1;     // max left-right disagreement in px; -1 = no left-right check
  int pre_filter_cap = 63;     // clip of the x-derivative prefilter, 1..63
  int uniqueness_ratio = 10;   // best must beat the second best by this many percent, 0..100
  int speckle_window_size = 100;  // max speckle area (px) to invalidate; 0 = no speckle filter
  int speckle_range = 2;       // max disparity variation inside a speckle, px (OpenCV scales by 16), >= 0
  bool IsValid(std::string* error) const;
  static OptionsSchema<OpenCvSgbmOptions> Schema() {
    return OptionsSchema<OpenCvSgbmOptions>()
        .Choice("mode", &OpenCvSgbmOptions::mode,
                {{"sgbm", Mode::kSgbm}, {"hh", Mode::kHh}, {"3way", Mode::kThreeWay}, {"hh4", Mode::kHh4}},
                "cv::StereoSGBM mode: sgbm (5 paths), hh (8 paths, more memory), 3way, hh4")
        .Int("bs", &OpenCvSgbmOptions::block_size, "block size in px, odd, 1..51")
        .Int("p1", &OpenCvSgbmOptions::p1, "small-jump penalty; 0 = 8*cn*bs^2")
        .Int("p2", &OpenCvSgbmOptions::p2, "large-jump penalty (> p1); 0 = 32*cn*bs^2")
        .Int("disp12_max_diff", &OpenCvSgbmOptions::disp12_max_diff, "left-right check tolerance in px; -1 = off")
        .Int("pre_filter_cap", &OpenCvSgbmOptions::pre_filter_cap, "prefilter clip, 1..63")
        .Int("uniqueness", &OpenCvSgbmOptions::uniqueness_ratio, "uniqueness margin in percent, 0..100")
        .Int("speckle_window", &OpenCvSgbmOptions::speckle_window_size, "max speckle size in px; 0 = off")
        .Int("speckle_range", &OpenCvSgbmOptions::speckle_range, "max disparity variation in a speckle, px");
  }
};

// Number of disparities OpenCV searches for a requested count: rounded up to a multiple of 16.
int OpenCvNumDisparities(int num_disparities);

class OpenCvSgbmStage : public Stage {
 public:
  explicit OpenCvSgbmStage(const OpenCvSgbmOptions& options) : options_(options) {}
  std::string_view name() const override { return "opencv_sgbm"; }
  StageKind kind() const override { return StageKind::kOptimization; }
  FieldSet inputs() const override { return kFieldImages; }
  FieldSet outputs() const override { return kFieldDisparity; }
  // Throws InvalidArgument for bad images / range / penalties (p2 <= p1 after defaults),
  // ResourceError when OpenCV's buffers would exceed context.max_memory_bytes (estimate).
  void Run(const Context& context, StereoFrame* frame) const override;

 private:
  OpenCvSgbmOptions options_;
};

}  // namespace stereo::baselines
