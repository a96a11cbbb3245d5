// "Proper interpolation" of outliers (Mei et al. 2011, section 2.4).
//
// For each NaN pixel p, walk from p in 16 directions -- the integer steps (1,0) (2,1) (1,1) (1,2)
// (0,1) (-1,2) (-1,1) (-2,1) (-1,0) (-2,-1) (-1,-1) (-1,-2) (0,-1) (1,-2) (1,-1) (2,-1), i.e.
// roughly every 22.5 degrees -- and take in each direction the first valid pixel of the *input*
// map within max_steps steps (none if it leaves the image first). Then:
//   * occlusion (outliers == kOcclusion, no outliers map, or an unclassified NaN): the lowest
//     of the found disparities (occluded pixels belong to the background);
//   * mismatch (outliers == kMismatch): the disparity of the found pixel whose colour in the left
//     image is most similar to p's (sum of |channel differences|; ties: lower disparity).
// A pixel for which no direction finds a valid pixel stays NaN. With only_classified = true only
// pixels classified kOcclusion / kMismatch are filled (needs outliers). Outliers stay unchanged.
#pragma once

#include <mutex>
#include <string>
#include <cstdint>
#include <vector>

#include <opencv2/core.hpp>

#include "stereo/core/options.h"
#include "stereo/core/stage.h"

namespace stereo::refine {

struct InterpolateOptions {
  int max_steps = 1000;  // see Schema()
  bool only_classified = false;
  static OptionsSchema<InterpolateOptions> Schema() {
    return OptionsSchema<InterpolateOptions>()
        .Int("max_steps", &InterpolateOptions::max_steps, "steps searched per direction").Range(1, 100000)
        .Bool("only_classified", &InterpolateOptions::only_classified,
              "fill only pixels classified occlusion/mismatch by lr_check (needs outliers)");
  }
  bool IsValid(std::string* error) const { return Schema().Check(*this, error); }
};

// Fills `disparity` in place. `outliers` may be empty; `guide` (left image) is needed when
// outliers contains mismatches.
void InterpolateOutliers(const InterpolateOptions& options, const cv::Mat& guide,
                         const cv::Mat& outliers, cv::Mat* disparity);

// The per-call arrays of InterpolateOutliers, kept by a stage so that consecutive frames reuse
// their pages (a fresh page costs a zeroing fault on first touch).
struct InterpolateBuffers {
  // The 16 directions run as kGroups fixed groups of consecutive directions (tasks that may run
  // on different threads), each with its own arrays; a fixed count, so the same result on any
  // number of threads.
  static constexpr int kGroups = 2;
  struct Group {
    // Per pixel: 0 for a valid pixel; for a hole, the steps to the nearest valid pixel of the
    // current direction (-1: none). nearest_wide for images beyond 32767 pixels in width or height.
    std::vector<int16_t> nearest;
    std::vector<int32_t> nearest_wide;
    std::vector<float> best, best_color;  // per hole: entry i belongs to holes[i]
    std::vector<int> found;  // per hole: the current direction's steps to its source (-1: none)
  };
  cv::Mat input;
  Group groups[kGroups];
  std::vector<int> holes;  // the invalid pixels' indices y * width + x, in raster order
  std::vector<int> hole_x, hole_y;  // their coordinates
  std::vector<char> mismatch;  // per hole: whether it is classified kMismatch
  std::vector<int16_t> start;  // per pixel: 0 valid, -1 hole (what each group's nearest starts from)
};

// The same, with its arrays in *buffers (reused when the sizes match). Identical results.
void InterpolateOutliers(const InterpolateOptions& options, const cv::Mat& guide,
                         const cv::Mat& outliers, cv::Mat* disparity, InterpolateBuffers* buffers);

// Stage "interpolate": reads disparity (and outliers when present), writes disparity.
class InterpolateStage : public RegisteredStage<InterpolateStage, InterpolateOptions> {
 public:
  static constexpr StageRegistration kRegistration{
      "interpolate", StageKind::kRefinement,
      "fills outliers from the nearest valid pixels in 16 directions (Mei et al.)"};
  explicit InterpolateStage(const InterpolateOptions& options) : options_(options) {}
  FieldSet inputs() const override { return kFieldDisparity; }
  FieldSet outputs() const override { return kFieldDisparity; }
  void Run(const Context& context, StereoFrame* frame) const override;

 private:
  InterpolateOptions options_;
  // Guarded because Run() is const and may be called concurrently.
  mutable std::mutex mutex_;
  mutable InterpolateBuffers buffers_;
};

}  // namespace stereo::refine
