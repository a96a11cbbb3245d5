// adcensus: the AD-Census combination cost, float32 in [0, 2) (out-of-image matches: FLT_MAX).
// Its Census term is stereo::census's transform and Hamming distance on the gray image.
#pragma once

#include <string>

#include "stereo/core/context.h"
#include "stereo/core/cost_volume.h"
#include "stereo/core/image.h"
#include "stereo/core/options.h"
#include "stereo/core/stage.h"

namespace stereo::costs {

// Mei et al., "On building an accurate stereo matching system on graphics hardware" (2011):
//   C = (1 - exp(-C_AD / lambda_ad)) + (1 - exp(-C_census / lambda_census)),
// C_AD = mean over colour channels of |L - R|, C_census = Hamming distance of the gray Census.
struct AdCensusOptions {
  float lambda_ad = 10.0f;      // AD scale, intensity units (8-bit scale), > 0
  float lambda_census = 30.0f;  // Census scale, bits, > 0
  int window_w = 9;             // Census window width, odd, 1..9
  int window_h = 7;             // Census window height, odd, 1..9
  bool IsValid(std::string* error) const;
  static OptionsSchema<AdCensusOptions> Schema() {
    return OptionsSchema<AdCensusOptions>()
        .Float("lambda_ad", &AdCensusOptions::lambda_ad, "AD scale in 8-bit intensity units, > 0")
        .Float("lambda_census", &AdCensusOptions::lambda_census, "Census scale in bits, > 0")
        .Int("w", &AdCensusOptions::window_w, "Census window width, odd, 1..9")
        .Int("h", &AdCensusOptions::window_h, "Census window height, odd, 1..9");
  }
};

void ComputeAdCensusCost(const Context& context, const Image& left, const Image& right,
                         int min_disparity, int num_disparities, const AdCensusOptions& options,
                         CostVolume* cost);

class AdCensusCostStage : public Stage {
 public:
  explicit AdCensusCostStage(const AdCensusOptions& options) : options_(options) {}
  std::string_view name() const override { return "adcensus"; }
  StageKind kind() const override { return StageKind::kCost; }
  FieldSet inputs() const override { return kFieldImages; }
  FieldSet outputs() const override { return kFieldCost; }
  void Run(const Context& context, StereoFrame* frame) const override;

 private:
  AdCensusOptions options_;
};

}  // namespace stereo::costs
