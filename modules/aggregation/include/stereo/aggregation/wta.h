// wta: winner-takes-all disparity selection (kOptimization: cost -> disparity [, disparity_right]).
//
// Left view: d(x, y) = the best disparity among those whose match x - d lies inside the right
// image (lowest cost for Polarity::kCost, highest value for kSimilarity; ties -> the smallest d;
// NaN values lose to every number, and a pixel whose candidates are all NaN gets the smallest d).
// Pixels without any such disparity are invalid (NaN).
// Right view (right = true): for right pixel xr, the best over d of cost(y, xr + d, d) among d
// with xr + d inside the image, from the same (left-referenced) volume.
//
// uniqueness u (percent, 0 = off; OpenCV semantics): with best cost b and the best cost s over
// the disparities farther than 1 from the winner, the pixel stays valid only if
// b * (100 + u) < s * 100 (for similarity volumes the values are negated first). Pixels with no
// such second candidate stay valid. Applied to both views.
//
// Subpixel refinement with c-, c0, c+ the values at the winner and its neighbours (negated for
// similarity volumes), skipped at the ends of the range:
//   parabola:    offset = (c- - c+) / (2 (c- - 2 c0 + c+)),  when the denominator is > 0
//   equiangular: offset = (c- - c+) / (2 max(c- - c0, c+ - c0)), when that maximum is > 0
// The offset lies in [-0.5, 0.5] because c0 is the minimum.
#pragma once

#include <string>

#include "stereo/core/context.h"
#include "stereo/core/cost_volume.h"
#include "stereo/core/disparity_map.h"
#include "stereo/core/options.h"
#include "stereo/core/stage.h"

namespace stereo::aggregation {

enum class Subpixel { kNone, kParabola, kEquiangular };

struct WtaOptions {
  int uniqueness = 0;                   // see Schema()
  Subpixel subpixel = Subpixel::kNone;
  bool right = false;
  static OptionsSchema<WtaOptions> Schema() {
    return OptionsSchema<WtaOptions>()
        .Int("uniqueness", &WtaOptions::uniqueness, "uniqueness ratio in percent; 0 = off").Range(0, 100)
        .Choice("subpixel", &WtaOptions::subpixel,
                {{"none", Subpixel::kNone}, {"parabola", Subpixel::kParabola},
                 {"equiangular", Subpixel::kEquiangular}},
                "sub-pixel fit of the cost curve around the winner")
        .Bool("right", &WtaOptions::right, "also compute frame->disparity_right");
  }
  bool IsValid(std::string* error) const { return Schema().Check(*this, error); }
};

// Writes the left-view disparity to *left and, when right != nullptr, the right view to *right.
// Throws InvalidArgument for an empty volume or invalid options.
void ComputeWta(const Context& context, const CostVolume& cost, const WtaOptions& options,
                DisparityMap* left, DisparityMap* right);

class WtaStage : public RegisteredStage<WtaStage, WtaOptions> {
 public:
  static constexpr StageRegistration kRegistration{
      "wta", StageKind::kOptimization,
      "winner-takes-all disparity with uniqueness, sub-pixel fit and optional right view"};
  explicit WtaStage(const WtaOptions& options) : options_(options) {}
  FieldSet inputs() const override { return kFieldCost; }
  FieldSet outputs() const override {
    return options_.right ? (kFieldDisparity | kFieldDisparityRight) : kFieldDisparity;
  }
  void Run(const Context& context, StereoFrame* frame) const override;

  const WtaOptions& options() const { return options_; }

 private:
  WtaOptions options_;
};

}  // namespace stereo::aggregation
