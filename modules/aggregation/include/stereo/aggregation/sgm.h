// sgm: semi-global matching (Hirschmüller, PAMI 2008) on any cost volume (Polarity::kCost).
//
// For each path direction r, with C the integer cost described below:
//   L_r(p, d) = C(p, d) + min(L_r(p-r, d), L_r(p-r, d-1) + P1, L_r(p-r, d+1) + P1,
//                             min_k L_r(p-r, k) + P2(p, r)) - min_k L_r(p-r, k)
// (a path starts with L_r = C where p - r leaves the image) and the output is S = sum_r L_r.
// Paths: 4 = horizontal + vertical; 8 adds the diagonals; 16 adds the knight's moves
// (±1, ±2) and (±2, ±1).
//
// adaptive_p2: P2(p, r) = max(P1, floor(P2 / (|I(p) - I(p-r)| + 1))), I = left gray image
// rounded to integers on the 8-bit scale; otherwise P2(p, r) = P2.
//
// Integer cost C, with Cmax = the volume's declared cost_bound() (integer units; times
// float_scale and rounded for float input) when its producer set one (census: the number of
// descriptor bits), else the largest computable cost found in the volume (cells holding the
// worst value excluded):
//   uint8 / uint16 input: min(stored value, Cmax), so non-computable cells (255 / 65535) cost Cmax;
//   float input: min(round(max(c, 0) * float_scale), Cmax); non-computable cells (FLT_MAX, NaN)
//                cost Cmax (Cmax itself is clamped to 65535).
//   P1 and P2 are given in input cost units and rounded after multiplying by float_scale for
//   float inputs (so p1/p2 keep their meaning for every type).
//
// Range and types (P2max = largest P2 used):
//   0 <= L_r <= Cmax + P2max: L_r >= C since the min term is >= min_k L_r(p-r, k); and at
//   k* = argmin L_r(p-r, .) the min term is <= min_k L_r(p-r,k) + P2 so L_r <= C + P2max.
//   Hence path costs are held in uint8 when Cmax + P2max <= 255 (uint8 input only: census
//   9x7 has Cmax = 62, so any P2 <= 193), else in uint16 whenever Cmax + P2max <= 65535 (always
//   for uint8 input; saturating adds of P1 cannot change the minimum because min_k L + P2 is a
//   candidate that does not saturate), otherwise in uint32. All three give identical results.
//   The sum S <= num_paths * (Cmax + P2max). If that is <= 65535 the output is uint16 (exact, no
//   saturation); otherwise float32 holding the exact integer sums (< 2^24 for all valid options).
//   E.g. census (uint8) with 8 paths and P2 <= 7936 gives uint16 output.
// Output polarity: kCost, same size and disparity range as the input.
#pragma once

#include <string>

#include "stereo/core/context.h"
#include "stereo/core/cost_volume.h"
#include "stereo/core/image.h"
#include "stereo/core/options.h"
#include "stereo/core/stage.h"

namespace stereo::aggregation {

struct SgmOptions {
  // Units, ranges and meaning of each field: Schema(). IsValid adds p2 >= p1.
  int num_paths = 8;
  float p1 = 7.0f;
  float p2 = 86.0f;
  bool adaptive_p2 = false;  // see above
  float float_scale = 64.0f;
  static OptionsSchema<SgmOptions> Schema() {
    return OptionsSchema<SgmOptions>()
        .Int("paths", &SgmOptions::num_paths, "number of path directions").OneOf({4, 8, 16})
        .Float("p1", &SgmOptions::p1, "penalty for a +-1 disparity change, input cost units").Min(0)
        .Float("p2", &SgmOptions::p2, "penalty for larger disparity jumps, input cost units, >= p1").Min(0)
        .Bool("adaptive_p2", &SgmOptions::adaptive_p2,
              "P2 / (|I(p)-I(p-r)| + 1), never below P1 (I = left gray image)")
        .Float("float_scale", &SgmOptions::float_scale,
               "float volumes only: integer cost = round(cost * float_scale)")
        .Above(0);
  }
  bool IsValid(std::string* error) const;
};

// `left` is needed only for adaptive_p2 (may be empty otherwise); it must have the volume's size.
// Throws InvalidArgument (similarity volume, bad options, size mismatch, penalties that exceed
// 30000 integer units) and ResourceError (context.max_memory_bytes). `out` must not alias `in`.
void AggregateSgm(const Context& context, const CostVolume& in, const Image& left,
                  const SgmOptions& options, CostVolume* out);

class SgmStage : public RegisteredStage<SgmStage, SgmOptions> {
 public:
  static constexpr StageRegistration kRegistration{
      "sgm", StageKind::kAggregation,
      "semi-global matching path costs, 4/8/16 paths, summed"};
  explicit SgmStage(const SgmOptions& options) : options_(options) {}
  FieldSet inputs() const override { return kFieldCost; }
  FieldSet outputs() const override { return kFieldCost; }
  void Run(const Context& context, StereoFrame* frame) const override;

  const SgmOptions& options() const { return options_; }

 private:
  SgmOptions options_;
};

}  // namespace stereo::aggregation
