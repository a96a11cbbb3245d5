// The two stages that connect classical costs and the learned half:
//
//   to_logits  any cost volume -> a float32 similarity volume of logits, -cost / T for a cost
//              (lower is better) and similarity / T for a similarity, so that a softmax over
//              the disparities is a distribution (e.g. `sgm > to_logits > ... > regress`)
//   regress    logits -> softmax over the disparities -> disparity (and confidence): the
//              unimodal rule of LaC (argmax +- window, clamped indices, renormalised by the
//              window sum + 1e-8) or, with window = 0, the full soft-argmin
//
// Both keep CostVolume's H x W x D layout (disparity innermost); `regress` is bit-for-bit the
// per-pixel rule of nn::DisparityRegression after nn::Softmax, in double precision.
#pragma once

#include <string>

#include "stereo/core/cost_volume.h"
#include "stereo/core/disparity_map.h"
#include "stereo/core/options.h"
#include "stereo/core/stage.h"

namespace stereo::refine {

struct ToLogitsOptions {
  float temperature = 1.0f;  // see Schema()
  static OptionsSchema<ToLogitsOptions> Schema() {
    return OptionsSchema<ToLogitsOptions>()
        .Float("t", &ToLogitsOptions::temperature, "temperature T: logits = -cost / T (or similarity / T)")
        .Above(0);
  }
  bool IsValid(std::string* error) const { return Schema().Check(*this, error); }
};

struct RegressOptions {
  int window = 5;  // see Schema()
  static OptionsSchema<RegressOptions> Schema() {
    return OptionsSchema<RegressOptions>()
        .Int("window", &RegressOptions::window, "bins on each side of the argmax; 0 = soft-argmin over all")
        .Range(0, 64);
  }
  bool IsValid(std::string* error) const { return Schema().Check(*this, error); }
};

// Returns the logits volume (F32, kSimilarity, same size and range).
CostVolume ToLogits(const CostVolume& cost, float temperature);
// Disparity (min_disparity + regressed index) and confidence (the window's probability mass;
// 1 for window = 0) from a logits volume.
DisparityMap RegressDistribution(const CostVolume& logits, int window);

class ToLogitsStage : public RegisteredStage<ToLogitsStage, ToLogitsOptions> {
 public:
  static constexpr StageRegistration kRegistration{
      "to_logits", StageKind::kAggregation,
      "cost volume -> logits (-cost / T), for regress or learned stages"};
  explicit ToLogitsStage(const ToLogitsOptions& options) : options_(options) {}
  FieldSet inputs() const override { return kFieldCost; }
  FieldSet outputs() const override { return kFieldCost; }
  void Run(const Context& context, StereoFrame* frame) const override;

 private:
  ToLogitsOptions options_;
};

class RegressStage : public RegisteredStage<RegressStage, RegressOptions> {
 public:
  static constexpr StageRegistration kRegistration{
      "regress", StageKind::kOptimization,
      "softmax over the disparities + regression (LaC unimodal window, or soft-argmin with window=0)"};
  explicit RegressStage(const RegressOptions& options) : options_(options) {}
  FieldSet inputs() const override { return kFieldCost; }
  FieldSet outputs() const override { return kFieldDisparity | kFieldConfidence; }
  void Run(const Context& context, StereoFrame* frame) const override;

 private:
  RegressOptions options_;
};

}  // namespace stereo::refine
