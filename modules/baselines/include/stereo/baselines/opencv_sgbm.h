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
  // Units, ranges and meaning of each field: Schema(). IsValid adds p2 > p1 when both are set.
  Mode mode = Mode::kSgbm;
  int block_size = 5;
  int p1 = 0, p2 = 0;  // 0 = OpenCV's usual values for the block size
  int disp12_max_diff = 1;
  int pre_filter_cap = 63;
  int uniqueness_ratio = 10;
  int speckle_window_size = 100, speckle_range = 2;
  static OptionsSchema<OpenCvSgbmOptions> Schema() {
    return OptionsSchema<OpenCvSgbmOptions>()
        .Choice("mode", &OpenCvSgbmOptions::mode,
                {{"sgbm", Mode::kSgbm}, {"hh", Mode::kHh}, {"3way", Mode::kThreeWay}, {"hh4", Mode::kHh4}},
                "cv::StereoSGBM mode: sgbm (5 paths, one pass), hh (8 paths, W*H*D*2 bytes more memory), "
                "3way (fast 3-way parallel variant), hh4 (4 paths)")
        .Int("bs", &OpenCvSgbmOptions::block_size, "matching block side in px").Range(1, 51).Odd()
        .Int("p1", &OpenCvSgbmOptions::p1, "penalty for a +-1 disparity change; 0 = 8*cn*bs^2").Range(0, 1 << 24)
        .Int("p2", &OpenCvSgbmOptions::p2, "penalty for larger jumps (> p1); 0 = 32*cn*bs^2").Range(0, 1 << 24)
        .Int("disp12_max_diff", &OpenCvSgbmOptions::disp12_max_diff, "left-right check tolerance in px; -1 = off")
        .Range(-1, 1 << 20)
        .Int("pre_filter_cap", &OpenCvSgbmOptions::pre_filter_cap, "clip of the x-derivative prefilter")
        .Range(1, 63)
        .Int("uniqueness", &OpenCvSgbmOptions::uniqueness_ratio,
             "percent by which the best cost must beat the second best")
        .Range(0, 100)
        .Int("speckle_window", &OpenCvSgbmOptions::speckle_window_size,
             "max speckle area in px to invalidate; 0 = no speckle filter")
        .Range(0, 1 << 24)
        .Int("speckle_range", &OpenCvSgbmOptions::speckle_range,
             "max disparity variation inside a speckle, px (OpenCV scales it by 16)")
        .Range(0, 1 << 20);
  }
  bool IsValid(std::string* error) const;
};

// Number of disparities OpenCV searches for a requested count: rounded up to a multiple of 16.
int OpenCvNumDisparities(int num_disparities);

class OpenCvSgbmStage : public RegisteredStage<OpenCvSgbmStage, OpenCvSgbmOptions> {
 public:
  static constexpr StageRegistration kRegistration{
      "opencv_sgbm", StageKind::kOptimization,
      "cv::StereoSGBM baseline (images -> disparity); range rounded up to a multiple of 16 internally"};
  explicit OpenCvSgbmStage(const OpenCvSgbmOptions& options) : options_(options) {}
  FieldSet inputs() const override { return kFieldImages; }
  FieldSet outputs() const override { return kFieldDisparity; }
  // Throws InvalidArgument for bad images / range / penalties (p2 <= p1 after defaults),
  // ResourceError when OpenCV's buffers would exceed context.max_memory_bytes (estimate).
  void Run(const Context& context, StereoFrame* frame) const override;

 private:
  OpenCvSgbmOptions options_;
};

}  // namespace stereo::baselines
