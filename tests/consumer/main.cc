// Links stereo::core from an installed toolkit, registers its own stage and runs a pipeline.
// Exits 0 only if the pipeline produced the expected disparity.
#include <cstdio>
#include <memory>

#include "stereo/core/pipeline.h"
#include "stereo/core/registry.h"

namespace {

struct ConstantOptions {
  float value = 3.0f;  // disparity written everywhere, pixels
  bool IsValid(std::string* error) const {
    if (value < 0) { *error = "value must be >= 0"; return false; }
    return true;
  }
  static stereo::OptionsSchema<ConstantOptions> Schema() {
    return stereo::OptionsSchema<ConstantOptions>().Float("value", &ConstantOptions::value,
                                                           "disparity written everywhere");
  }
};

class ConstantStage : public stereo::Stage {
 public:
  explicit ConstantStage(const ConstantOptions& options) : options_(options) {}
  std::string_view name() const override { return "constant"; }
  stereo::StageKind kind() const override { return stereo::StageKind::kOptimization; }
  stereo::FieldSet inputs() const override { return stereo::kFieldImages; }
  stereo::FieldSet outputs() const override { return stereo::kFieldDisparity; }
  void Run(const stereo::Context&, stereo::StereoFrame* frame) const override {
    frame->disparity = stereo::DisparityMap(frame->left.width(), frame->left.height());
    frame->disparity.values.setTo(options_.value);
  }

 private:
  ConstantOptions options_;
};

}  // namespace

int main() {
  stereo::StageRegistry registry;
  registry.Register<ConstantStage, ConstantOptions>("constant", stereo::StageKind::kOptimization,
                                                    "writes one disparity everywhere");
  stereo::Pipeline pipeline;
  pipeline.Add(registry.Create("constant", {{"value", "5"}}));
  stereo::StereoFrame frame;
  frame.left = stereo::Image::FromMat(cv::Mat(8, 16, CV_8UC1, cv::Scalar(7)), "left");
  frame.right = frame.left;
  frame.max_disparity = 8;
  pipeline.Run(stereo::Context{}, &frame);
  const bool ok = frame.disparity.at(4, 9) == 5.0f;
  std::printf("consumer: disparity %.1f (%s)\n", frame.disparity.at(4, 9), ok ? "ok" : "WRONG");
  return ok ? 0 : 1;
}
