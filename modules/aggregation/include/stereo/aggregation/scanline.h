// scanline: scanline optimisation of AD-Census (Mei et al. 2011, section 2.3).
//
// Four directions r (left->right, right->left, top->bottom, bottom->top):
//   L_r(p, d) = C(p, d) + min(L_r(p-r, d), L_r(p-r, d±1) + P1, min_k L_r(p-r, k) + P2)
//               - min_k L_r(p-r, k),        L_r = C where p - r leaves the image,
//   out(p, d) = (L_1 + L_2 + L_3 + L_4) / 4.
// P1, P2 depend on D1 = Dc(p, p-r) in the left image and D2 = Dc(p-d, p-d-r) in the right image
// (Dc = max channel difference, 8-bit scale):
//   D1 < tau and D2 < tau: P1 = pi1,      P2 = pi2
//   exactly one >= tau:    P1 = pi1 / 4,  P2 = pi2 / 4
//   both >= tau:           P1 = pi1 / 10, P2 = pi2 / 10
// D2 counts as < tau when p-d or p-d-r lies outside the right image.
// Float arithmetic; the input is converted to float, non-computable cells (WorstValue) and
// non-finite values are replaced by the largest computable cost of the volume first.
// Needs Polarity::kCost. Output: float32, kCost.
#pragma once

#include <memory>
#include <mutex>
#include <string>

#include "stereo/core/context.h"
#include "stereo/core/cost_volume.h"
#include "stereo/core/image.h"
#include "stereo/core/options.h"
#include "stereo/core/stage.h"

namespace stereo::aggregation {

struct ScanlineOptions {
  // Units, ranges and meaning of each field: Schema(). IsValid adds pi2 >= pi1.
  float pi1 = 1.0f;
  float pi2 = 3.0f;
  float tau = 15.0f;
  static OptionsSchema<ScanlineOptions> Schema() {
    return OptionsSchema<ScanlineOptions>()
        .Float("pi1", &ScanlineOptions::pi1, "base penalty for a +-1 disparity change, cost units").Min(0)
        .Float("pi2", &ScanlineOptions::pi2, "base penalty for larger jumps, cost units, >= pi1").Min(0)
        .Float("tau", &ScanlineOptions::tau, "colour-difference threshold tau_SO (8-bit scale)").Above(0);
  }
  bool IsValid(std::string* error) const;
};

// Throws InvalidArgument (similarity volume, bad options, images not matching the volume).
void AggregateScanline(const Context& context, const CostVolume& in, const Image& left,
                       const Image& right, const ScanlineOptions& options, CostVolume* out);

// The same on a float32 kCost volume, overwriting it; the extra memory is about
// (32 + H / 8) rows of W x (D + 2) floats, plus one such row per thread, instead of a second
// volume. Identical results.
// Throws as AggregateScanline, and for a volume that is not float32.
void AggregateScanlineInPlace(const Context& context, const Image& left, const Image& right,
                              const ScanlineOptions& options, CostVolume* volume);

// The work buffers of the in-place optimisation (private), kept by a stage between frames.
struct ScanlineBuffers;

// Optimises float32 volumes in place, others into a float32 copy.
class ScanlineStage : public RegisteredStage<ScanlineStage, ScanlineOptions> {
 public:
  static constexpr StageRegistration kRegistration{
      "scanline", StageKind::kAggregation,
      "AD-Census scanline optimisation (Mei 2011), 4 directions, colour-adaptive penalties"};
  explicit ScanlineStage(const ScanlineOptions& options);  // out of line: ScanlineBuffers is private
  ~ScanlineStage() override;
  FieldSet inputs() const override { return kFieldCost; }
  FieldSet outputs() const override { return kFieldCost; }
  void Run(const Context& context, StereoFrame* frame) const override;

 private:
  ScanlineOptions options_;
  // Output buffer, swapped with frame->cost after each run so that the volumes of consecutive
  // frames reuse their memory; guarded because Run() is const and may be called concurrently.
  mutable std::mutex mutex_;
  mutable CostVolume scratch_;
  mutable std::unique_ptr<ScanlineBuffers> buffers_;
};

}  // namespace stereo::aggregation
