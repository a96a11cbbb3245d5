// Speckle filter: removes small connected regions of similar disparity (cf. cv::filterSpeckles,
// here on float maps and NaN aware).
//
// Two 4-neighbours belong to the same region iff both are valid and |d0 - d1| <= range. A region
// (connected component of that relation) with fewer than `size` pixels is set to NaN. NaN pixels
// belong to no region. Components do not depend on the visiting order, so the result is unique.
// When outliers are present (CV_8UC1), removed pixels are classified kMismatch: a speckle is a
// wrong match, not an occluded area.
#pragma once

#include <string>

#include <opencv2/core.hpp>

#include "stereo/core/options.h"
#include "stereo/core/stage.h"

namespace stereo::refine {

struct SpeckleOptions {
  int size = 50;       // see Schema(); 0 and 1 are no-ops
  float range = 1.0f;
  static OptionsSchema<SpeckleOptions> Schema() {
    return OptionsSchema<SpeckleOptions>()
        .Int("size", &SpeckleOptions::size, "regions with fewer pixels than this are removed").Min(0)
        .Float("range", &SpeckleOptions::range, "max |difference| in pixels between 4-neighbours of one region")
        .Min(0);
  }
  bool IsValid(std::string* error) const { return Schema().Check(*this, error); }
};

// Filters `disparity` (CV_32FC1) in place; marks removed pixels kMismatch in `outliers` when that
// is non-null and non-empty. Returns the number of pixels removed.
int FilterSpeckles(const SpeckleOptions& options, cv::Mat* disparity, cv::Mat* outliers = nullptr);

// Stage "speckle": reads and writes disparity (and outliers when present).
class SpeckleStage : public RegisteredStage<SpeckleStage, SpeckleOptions> {
 public:
  static constexpr StageRegistration kRegistration{
      "speckle", StageKind::kRefinement,
      "invalidates connected regions of similar disparity smaller than size"};
  explicit SpeckleStage(const SpeckleOptions& options) : options_(options) {}
  FieldSet inputs() const override { return kFieldDisparity; }
  FieldSet outputs() const override { return kFieldDisparity; }
  void Run(const Context& context, StereoFrame* frame) const override;

 private:
  SpeckleOptions options_;
};

}  // namespace stereo::refine
