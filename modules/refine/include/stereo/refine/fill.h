// Scanline hole filling.
//
// For a NaN pixel (x, y), let L and R be the nearest valid pixels to its left and right in row y
// of the *input* map (pixels filled by this stage are never used as sources).
//   * occlusion (outliers == kOcclusion, or no outliers map, or an unclassified NaN):
//     background fill: min(d(L), d(R)) -- the farther surface is the one that got occluded.
//   * mismatch (outliers == kMismatch), mismatch = kColor: the value of whichever of L, R has
//     the colour closest to (x, y) in the left image (sum of |channel differences|; a tie takes
//     the lower disparity);  mismatch = kLinear: linear interpolation between d(L) and d(R) by
//     distance, d(L) + (d(R) - d(L)) * (x - xL) / (xR - xL).
// Borders: when only one of L, R exists (a hole touching the image edge) that value is used for
// every class; a row without any valid pixel stays NaN.
// With only_classified = true, only pixels classified kOcclusion or kMismatch are filled (other
// NaNs stay NaN); that needs the outliers map. The outliers map itself is left unchanged.
#pragma once

#include <string>

#include <opencv2/core.hpp>

#include "stereo/core/options.h"
#include "stereo/core/stage.h"

namespace stereo::refine {

enum class MismatchFill { kColor, kLinear };

struct FillOptions {
  MismatchFill mismatch = MismatchFill::kColor;  // see Schema()
  bool only_classified = false;
  static OptionsSchema<FillOptions> Schema() {
    return OptionsSchema<FillOptions>()
        .Choice("mismatch", &FillOptions::mismatch,
                {{"color", MismatchFill::kColor}, {"linear", MismatchFill::kLinear}},
                "mismatch fill: nearest valid side with the closest colour, or linear interpolation")
        .Bool("only_classified", &FillOptions::only_classified,
              "fill only pixels classified occlusion/mismatch by lr_check (needs outliers)");
  }
  bool IsValid(std::string* error) const { return Schema().Check(*this, error); }
};

// Fills `disparity` (CV_32FC1) in place. `outliers` may be empty (every hole is an occlusion);
// `guide` (CV_32FC1/CV_32FC3, same size) is needed for MismatchFill::kColor when outliers exist.
// Throws InvalidArgument on bad sizes or only_classified without outliers.
void FillHoles(const FillOptions& options, const cv::Mat& guide, const cv::Mat& outliers,
               cv::Mat* disparity);

// Stage "fill": reads disparity (and outliers when present), writes disparity.
class FillStage : public RegisteredStage<FillStage, FillOptions> {
 public:
  static constexpr StageRegistration kRegistration{
      "fill", StageKind::kRefinement,
      "scanline hole filling: background for occlusions, colour/linear for mismatches"};
  explicit FillStage(const FillOptions& options) : options_(options) {}
  FieldSet inputs() const override { return kFieldDisparity; }
  FieldSet outputs() const override { return kFieldDisparity; }
  void Run(const Context& context, StereoFrame* frame) const override;

 private:
  FillOptions options_;
};

}  // namespace stereo::refine
