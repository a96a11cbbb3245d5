// box: mean of the cost over a (2r+1) x (2r+1) window, independently per disparity.
//
//   out(y, x, k) = sum of in(y', x', k) over the window / number of summed cells,
// where the window is clipped at the image border and non-computable cells (in == WorstValue)
// are left out of both sum and count; a window with no computable cell gives FLT_MAX (the float
// worst value). With the `ad` cost this is SAD up to the constant factor (2r+1)^2 away from the
// borders. Separable running sums: integer inputs are summed exactly in int64, float in double.
// Output: float32, Polarity kept (similarity volumes are averaged the same way).
#pragma once

#include <mutex>
#include <string>

#include "stereo/core/context.h"
#include "stereo/core/cost_volume.h"
#include "stereo/core/options.h"
#include "stereo/core/stage.h"

namespace stereo::aggregation {

struct BoxOptions {
  int radius = 2;  // see Schema()
  static OptionsSchema<BoxOptions> Schema() {
    return OptionsSchema<BoxOptions>()
        .Int("r", &BoxOptions::radius, "half window size in pixels (window 2r+1)").Range(0, 50);
  }
  bool IsValid(std::string* error) const { return Schema().Check(*this, error); }
};

// `out` must not alias `in`; its buffer is reused.
void AggregateBox(const Context& context, const CostVolume& in, const BoxOptions& options,
                  CostVolume* out);

class BoxStage : public RegisteredStage<BoxStage, BoxOptions> {
 public:
  static constexpr StageRegistration kRegistration{
      "box", StageKind::kAggregation,
      "mean cost over a (2r+1)^2 window per disparity (SAD with ad)"};
  explicit BoxStage(const BoxOptions& options) : options_(options) {}
  FieldSet inputs() const override { return kFieldCost; }
  FieldSet outputs() const override { return kFieldCost; }
  void Run(const Context& context, StereoFrame* frame) const override;

 private:
  BoxOptions options_;
  // Output buffer, swapped with frame->cost after each run so that the volumes of consecutive
  // frames reuse their memory; guarded because Run() is const and may be called concurrently.
  mutable std::mutex mutex_;
  mutable CostVolume scratch_;
};

}  // namespace stereo::aggregation
