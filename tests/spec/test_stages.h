// Tiny stages for the spec tests: a cost stage with a few typed options, a WTA-like stage and a
// stage that needs the right disparity, so every BuildPipeline error kind can be provoked.
#pragma once

#include <string>

#include "stereo/core/registry.h"

namespace stereo::spec_test {

struct CostOptions {
  int w = 9;            // window width, odd, 1..31
  int h = 7;            // window height, odd, 1..31
  float scale = 1.0f;   // > 0
  bool flag = false;
  std::string label = "x";
  bool IsValid(std::string* error) const {
    if (w % 2 == 0 || w < 1 || w > 31) { *error = "w must be odd in 1..31, got " + std::to_string(w); return false; }
    return true;
  }
  static OptionsSchema<CostOptions> Schema() {
    return OptionsSchema<CostOptions>()
        .Int("w", &CostOptions::w, "window width")
        .Int("h", &CostOptions::h, "window height")
        .Float("scale", &CostOptions::scale, "scale")
        .Bool("flag", &CostOptions::flag, "flag")
        .String("label", &CostOptions::label, "label");
  }
};

struct NoOptions {
  bool IsValid(std::string*) const { return true; }
  static OptionsSchema<NoOptions> Schema() { return {}; }
};

template <typename OptionsT, FieldSet kIn, FieldSet kOut, StageKind kKind, const char* kName>
class FakeStage : public Stage {
 public:
  explicit FakeStage(const OptionsT& options) : options_(options) {}
  std::string_view name() const override { return kName; }
  StageKind kind() const override { return kKind; }
  FieldSet inputs() const override { return kIn; }
  FieldSet outputs() const override { return kOut; }
  void Run(const Context&, StereoFrame* frame) const override {
    frame->disparity = DisparityMap(frame->left.width(), frame->left.height());
  }
  OptionsT options_;
};

inline constexpr char kCensusName[] = "census";
inline constexpr char kWtaName[] = "wta";
inline constexpr char kLrName[] = "lr_check";
using CostStage = FakeStage<CostOptions, kFieldImages, kFieldCost, StageKind::kCost, kCensusName>;
using WtaStage = FakeStage<NoOptions, kFieldCost, kFieldDisparity, StageKind::kOptimization, kWtaName>;
using LrStage = FakeStage<NoOptions, kFieldDisparity | kFieldDisparityRight, kFieldDisparity, StageKind::kRefinement, kLrName>;

inline StageRegistry MakeRegistry() {
  StageRegistry registry;
  registry.Register<CostStage, CostOptions>("census", StageKind::kCost, "test cost");
  registry.Register<WtaStage, NoOptions>("wta", StageKind::kOptimization, "test wta");
  registry.Register<LrStage, NoOptions>("lr_check", StageKind::kRefinement, "test lr");
  return registry;
}

}  // namespace stereo::spec_test
