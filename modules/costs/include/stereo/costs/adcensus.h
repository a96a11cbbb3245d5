// adcensus: the AD-Census combination cost, float32 in [0, 2) (out-of-image matches: FLT_MAX).
// Its Census term is stereo::census's transform and Hamming distance on the gray image.
#pragma once

#include <mutex>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "stereo/core/context.h"
#include "stereo/core/cost_volume.h"
#include "stereo/core/image.h"
#include "stereo/core/options.h"
#include "stereo/core/stage.h"
#include "stereo/census/census_costs.h"

namespace stereo::costs {

// Mei et al., "On building an accurate stereo matching system on graphics hardware" (2011):
//   C = (1 - exp(-C_AD / lambda_ad)) + (1 - exp(-C_census / lambda_census)),
// C_AD = mean over colour channels of |L - R|, C_census = Hamming distance of the gray Census.
struct AdCensusOptions {
  float lambda_ad = 10.0f;
  float lambda_census = 30.0f;
  int window_w = 9;
  int window_h = 7;
  static OptionsSchema<AdCensusOptions> Schema() {
    return OptionsSchema<AdCensusOptions>()
        .Float("lambda_ad", &AdCensusOptions::lambda_ad, "AD scale in 8-bit intensity units").Above(0)
        .Float("lambda_census", &AdCensusOptions::lambda_census, "Census scale in bits").Above(0)
        .Int("w", &AdCensusOptions::window_w, "Census window width in pixels").Range(1, 9).Odd()
        .Int("h", &AdCensusOptions::window_h, "Census window height in pixels").Range(1, 9).Odd();
  }
  bool IsValid(std::string* error) const;  // the schema, and the window is not 1x1
};

void ComputeAdCensusCost(const Context& context, const Image& left, const Image& right,
                         int min_disparity, int num_disparities, const AdCensusOptions& options,
                         CostVolume* cost);

// The per-call buffers of ComputeAdCensusCost (descriptors and colour planes), kept by a stage so
// that consecutive frames reuse their pages (a fresh page costs a zeroing fault on first touch).
struct AdCensusBuffers {
  census::CensusDescriptors left_descriptors, right_descriptors;
  std::vector<cv::Mat> left_planes, right_planes;
};

// The same, with its buffers in *buffers (reused when the sizes match). Identical results.
void ComputeAdCensusCost(const Context& context, const Image& left, const Image& right,
                         int min_disparity, int num_disparities, const AdCensusOptions& options,
                         CostVolume* cost, AdCensusBuffers* buffers);

class AdCensusCostStage : public RegisteredStage<AdCensusCostStage, AdCensusOptions> {
 public:
  static constexpr StageRegistration kRegistration{
      "adcensus", StageKind::kCost,
      "AD-Census (Mei et al. 2011): exp-normalised AD + Census; float32"};
  explicit AdCensusCostStage(const AdCensusOptions& options) : options_(options) {}
  FieldSet inputs() const override { return kFieldImages; }
  FieldSet outputs() const override { return kFieldCost; }
  void Run(const Context& context, StereoFrame* frame) const override;

 private:
  AdCensusOptions options_;
  // Guarded because Run() is const and may be called concurrently.
  mutable std::mutex mutex_;
  mutable AdCensusBuffers buffers_;
};

}  // namespace stereo::costs
