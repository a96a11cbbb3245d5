// cbca: cross-based cost aggregation (Zhang et al. 2009, iterated as in Mei et al. 2011).
//
// Support region of pixel p at disparity d (Zhang's intersection rule): the horizontal arms are
//   min(left-image arm at p, right-image arm at p - d) (left-image arm alone when p - d is outside),
// likewise the vertical arms; arms from ComputeCrossArms (cross_support.h).
// One pass, horizontal-first: E(p) = sum over the horizontal segment of p, then
// out(p) = sum over the vertical segment of p of E, each row segment using its own pixel's
// horizontal arms (the cross-based "upright cross" of every pixel on p's vertical arm);
// vertical-first swaps the roles. Values are weighted sums divided by the summed weights, where
// non-computable input cells (WorstValue) weigh 0 and all others 1, so the result is the mean cost
// over the support region; a region without computable cells gives FLT_MAX.
// Passes alternate: iteration 1, 3, ... horizontal-first; 2, 4, ... vertical-first.
// Rounding, by arm length:
//   l1 <= 7 (fixed point, exact sums): computable costs v become integers
//   q = round((v - o) * 2^s) in [0, 65535], o = min(0, smallest computable cost), s the largest
//   integer with (largest - o) * 2^s <= 65535; sums and counts are exact integers; each
//   iteration's mean is float(sum) / float(count), rounded to the nearest integer q again for
//   the next iteration, and the last one is output as float(sum) / float(count) * 2^-s + o.
//   So every iteration adds at most half a step, range / 65535, of rounding error.
//   l1 > 7: prefix sums in double (x along rows, y down columns), stage-1 sums rounded to float.
// Either way the result is the same on every SIMD path and for any thread count.
// Output: float32, polarity kept.
#pragma once

#include <cstdint>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "stereo/aggregation/cross_support.h"
#include "stereo/core/context.h"
#include "stereo/core/cost_volume.h"
#include "stereo/core/image.h"
#include "stereo/core/options.h"
#include "stereo/core/stage.h"

namespace stereo::aggregation {

struct CbcaOptions {
  // Units, ranges and meaning of each field: Schema(). IsValid adds l2 <= l1.
  int l1 = 34, l2 = 17;          // cross arms (stereo/support/cross_arms.h)
  float tau1 = 20.0f, tau2 = 6.0f;
  int iterations = 4;
  bool use_right = true;
  CrossArmOptions arms() const;  // l1, l2, tau1, tau2 as CrossArmOptions
  static OptionsSchema<CbcaOptions> Schema() {
    return OptionsSchema<CbcaOptions>()
        .Int("l1", &CbcaOptions::l1, "maximum arm length in pixels").Range(1, 1000)
        .Int("l2", &CbcaOptions::l2, "arm length beyond which tau2 applies, <= l1").Min(0)
        .Float("tau1", &CbcaOptions::tau1, "colour threshold up to l2 (max channel difference, 8-bit scale)")
        .Above(0)
        .Float("tau2", &CbcaOptions::tau2, "colour threshold beyond l2 (8-bit scale)").Above(0)
        .Int("iterations", &CbcaOptions::iterations, "aggregation passes").Range(1, 16)
        .Bool("use_right", &CbcaOptions::use_right,
              "intersect the support with the right image's arms (Zhang 2009); false: left only");
  }
  bool IsValid(std::string* error) const;
};

// Throws InvalidArgument (bad options, image size differing from the volume). `out` must not
// alias `in`.
void AggregateCbca(const Context& context, const CostVolume& in, const Image& left,
                   const Image& right, const CbcaOptions& options, CostVolume* out);

// The same on a float32 volume, overwriting it (no second volume; the extra memory is four bytes
// per cell, plus one volume row per thread, for l1 <= 7, else one byte per cell for l1 <= 127,
// else two, plus one line of prefix sums per thread). Identical results.
// Throws InvalidArgument as AggregateCbca, and for a volume that is not float32.
void AggregateCbcaInPlace(const Context& context, const Image& left, const Image& right,
                          const CbcaOptions& options, CostVolume* volume);

// Aggregates float32 volumes in place, others into a float32 copy.
// The work buffers of the in-place aggregation (private), kept by a stage between frames.
struct CbcaBuffers;

class CbcaStage : public RegisteredStage<CbcaStage, CbcaOptions> {
 public:
  static constexpr StageRegistration kRegistration{
      "cbca", StageKind::kAggregation,
      "cross-based cost aggregation (Zhang 2009 / Mei 2011), iterated, mean over the support"};
  explicit CbcaStage(const CbcaOptions& options);  // out of line: CbcaBuffers is private
  ~CbcaStage() override;
  FieldSet inputs() const override { return kFieldCost; }
  FieldSet outputs() const override { return kFieldCost; }
  void Run(const Context& context, StereoFrame* frame) const override;

 private:
  CbcaOptions options_;
  // Output buffer, swapped with frame->cost after each run so that the volumes of consecutive
  // frames reuse their memory; guarded because Run() is const and may be called concurrently.
  mutable std::mutex mutex_;
  mutable CostVolume scratch_;
  mutable std::unique_ptr<CbcaBuffers> buffers_;  // planes or count volume and arms, reused
};

}  // namespace stereo::aggregation
