// Sub-pixel enhancement by parabola fitting on the matching cost (Mei et al. 2011, section 2.4),
// the step after discontinuity adjustment in the AD-Census chain.
//
// For a valid pixel with disparity d, let k = round(d) - min_disparity (the volume's). If k - 1,
// k and k + 1 are inside the volume, with c-, c0, c+ the costs there and denom = c- + c+ - 2 c0:
//   output = min_disparity + k + (c- - c+) / (2 denom),   the offset clamped to [-0.5, 0.5],
// computed in double and stored as float, provided that c0 is a strict extremum of the parabola
// (denom > 0 for Polarity::kCost, denom < 0 for Polarity::kSimilarity). Otherwise (border of the
// range, flat or inverted curve, d outside the volume) the pixel keeps its value unchanged.
// Meant for integer winner-takes-all results; a non-integer input is re-estimated around round(d).
#pragma once

#include <string>

#include <opencv2/core.hpp>

#include "stereo/core/cost_volume.h"
#include "stereo/core/options.h"
#include "stereo/core/stage.h"

namespace stereo::refine {

struct SubpixelEnhanceOptions {
  // No tunable parameters: the parabola and its clamp are fixed by the method.
  bool IsValid(std::string*) const { return true; }
  static OptionsSchema<SubpixelEnhanceOptions> Schema() { return {}; }
};

// Refines `disparity` in place from `cost` (same width and height). Returns pixels refined.
int SubpixelEnhance(const CostVolume& cost, cv::Mat* disparity);

// Stage "subpixel_enhance": reads disparity and cost, writes disparity.
class SubpixelEnhanceStage : public RegisteredStage<SubpixelEnhanceStage, SubpixelEnhanceOptions> {
 public:
  static constexpr StageRegistration kRegistration{
      "subpixel_enhance", StageKind::kRefinement,
      "parabola fit on the matching cost around each disparity (Mei et al.)"};
  explicit SubpixelEnhanceStage(const SubpixelEnhanceOptions&) {}
  FieldSet inputs() const override { return kFieldDisparity | kFieldCost; }
  FieldSet outputs() const override { return kFieldDisparity; }
  void Run(const Context& context, StereoFrame* frame) const override;
};

}  // namespace stereo::refine
