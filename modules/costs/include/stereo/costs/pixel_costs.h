// Pixel-wise matching costs: absolute difference (ad), Birchfield-Tomasi (bt), gradient (grad).
//
// All three write a float32 CostVolume with Polarity::kCost (lower is better); elements whose
// match x - d lies outside the right image hold cost->WorstValue() (FLT_MAX). Colour images use
// the mean over the three channels, so costs stay on the 8-bit intensity scale.
#pragma once

#include <string>

#include "stereo/core/context.h"
#include "stereo/core/cost_volume.h"
#include "stereo/core/image.h"
#include "stereo/core/options.h"
#include "stereo/core/stage.h"

namespace stereo::costs {

// --- ad -------------------------------------------------------------------------------------
// C(x, y, d) = min(mean_c |L_c(x, y) - R_c(x - d, y)|, trunc). With a box aggregation this is SAD.
// Options of every stage here: units, ranges and meaning in Schema() (see options.h).
struct AdOptions {
  float trunc = 0.0f;
  static OptionsSchema<AdOptions> Schema() {
    return OptionsSchema<AdOptions>()
        .Float("trunc", &AdOptions::trunc, "truncation of |L-R| in 8-bit intensity units; 0 = none").Min(0);
  }
  bool IsValid(std::string* error) const { return Schema().Check(*this, error); }
};

// Fills `cost` (reusing its buffer) for the range [min_disparity, min_disparity + num_disparities).
// Throws InvalidArgument for empty / mismatched images or an empty range, ResourceError when the
// volume exceeds context.max_memory_bytes.
void ComputeAdCost(const Context& context, const Image& left, const Image& right,
                   int min_disparity, int num_disparities, const AdOptions& options,
                   CostVolume* cost);

class AdCostStage : public RegisteredStage<AdCostStage, AdOptions> {
 public:
  static constexpr StageRegistration kRegistration{
      "ad", StageKind::kCost,
      "absolute intensity difference (mean over colour channels), optionally truncated; float32"};
  explicit AdCostStage(const AdOptions& options) : options_(options) {}
  FieldSet inputs() const override { return kFieldImages; }
  FieldSet outputs() const override { return kFieldCost; }
  void Run(const Context& context, StereoFrame* frame) const override;

 private:
  AdOptions options_;
};

// --- bt -------------------------------------------------------------------------------------
// Birchfield-Tomasi sampling-insensitive dissimilarity (PAMI 1998), per channel and then averaged:
//   d_LR = max(0, L(x) - Rmax(x-d), Rmin(x-d) - L(x)), d_RL likewise with the roles swapped,
//   C = min(d_LR, d_RL), where Imin/Imax span I(x) and the half-way values to I(x-1), I(x+1)
//   (at the image edges the missing neighbour is replaced by the pixel itself).
struct BtOptions {
  float trunc = 0.0f;
  static OptionsSchema<BtOptions> Schema() {
    return OptionsSchema<BtOptions>()
        .Float("trunc", &BtOptions::trunc, "truncation of the BT dissimilarity in 8-bit intensity units; 0 = none")
        .Min(0);
  }
  bool IsValid(std::string* error) const { return Schema().Check(*this, error); }
};

void ComputeBtCost(const Context& context, const Image& left, const Image& right,
                   int min_disparity, int num_disparities, const BtOptions& options,
                   CostVolume* cost);

class BtCostStage : public RegisteredStage<BtCostStage, BtOptions> {
 public:
  static constexpr StageRegistration kRegistration{
      "bt", StageKind::kCost,
      "Birchfield-Tomasi sampling-insensitive dissimilarity (mean over channels); float32"};
  explicit BtCostStage(const BtOptions& options) : options_(options) {}
  FieldSet inputs() const override { return kFieldImages; }
  FieldSet outputs() const override { return kFieldCost; }
  void Run(const Context& context, StereoFrame* frame) const override;

 private:
  BtOptions options_;
};

// --- grad -----------------------------------------------------------------------------------
// Gradient cost on the gray image, optionally mixed with the colour AD:
//   G = |gx_L(x) - gx_R(x-d)| (+ |gy_L(x) - gy_R(x-d)| when `vertical`),
//   C = ad_weight * min(AD, trunc_ad) + (1 - ad_weight) * min(G, trunc_grad),
// with central differences gx = (I(x+1) - I(x-1)) / 2, gy = (I(y+1) - I(y-1)) / 2, the missing
// neighbour at an image edge replaced by the pixel itself. Gradients are illumination-offset
// invariant, which is why they complement AD on real pairs.
struct GradOptions {
  bool vertical = true;
  float ad_weight = 0.0f;
  float trunc_grad = 0.0f;
  float trunc_ad = 0.0f;
  static OptionsSchema<GradOptions> Schema() {
    return OptionsSchema<GradOptions>()
        .Bool("vertical", &GradOptions::vertical, "also compare vertical gradients")
        .Float("ad_weight", &GradOptions::ad_weight, "weight of the AD term; 0 = gradient only").Range(0, 1)
        .Float("trunc_grad", &GradOptions::trunc_grad, "truncation of G, intensity units per pixel; 0 = none")
        .Min(0)
        .Float("trunc_ad", &GradOptions::trunc_ad, "truncation of AD, intensity units; 0 = none").Min(0);
  }
  bool IsValid(std::string* error) const { return Schema().Check(*this, error); }
};

void ComputeGradCost(const Context& context, const Image& left, const Image& right,
                     int min_disparity, int num_disparities, const GradOptions& options,
                     CostVolume* cost);

class GradCostStage : public RegisteredStage<GradCostStage, GradOptions> {
 public:
  static constexpr StageRegistration kRegistration{
      "grad", StageKind::kCost,
      "gradient difference cost, optionally mixed with AD; float32"};
  explicit GradCostStage(const GradOptions& options) : options_(options) {}
  FieldSet inputs() const override { return kFieldImages; }
  FieldSet outputs() const override { return kFieldCost; }
  void Run(const Context& context, StereoFrame* frame) const override;

 private:
  GradOptions options_;
};

}  // namespace stereo::costs
