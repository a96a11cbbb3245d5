// census and cs_census stages: transform both images, then the Hamming volume.
#include "stereo/census/census_costs.h"

#include <cstdint>
#include <string>

#include "stereo/support/cost_common.h"

namespace stereo::census {
namespace {

template <typename TransformFn>
void RunCensusFamily(const Context& context, const char* stage, int w, int h, int num_bits,
                     TransformFn transform, CensusDescriptors* left, CensusDescriptors* right,
                     StereoFrame* frame) {
  support::CheckPair(frame->left, frame->right, frame->num_disparities(), stage);
  support::CheckWindow(frame->left, w, h, stage);
  // The stage's big buffers together: the uint8 volume and both descriptor images.
  const size_t pixels = static_cast<size_t>(frame->left.width()) * frame->left.height();
  const size_t bytes = pixels * frame->num_disparities() + 2 * pixels * sizeof(uint64_t) * ((num_bits + 63) / 64);
  CheckMemoryBudget(context, bytes,
                    std::string(stage) + " cost volume " + std::to_string(frame->left.width()) + "x" +
                        std::to_string(frame->left.height()) + "x" +
                        std::to_string(frame->num_disparities()) + " uint8 plus descriptors");
  transform(context, frame->left.Gray(), w, h, left);
  transform(context, frame->right.Gray(), w, h, right);
  HammingCostVolume(context, *left, *right, frame->min_disparity, frame->num_disparities(), &frame->cost);
}

}  // namespace

void CensusCostStage::Run(const Context& context, StereoFrame* frame) const {
  std::lock_guard<std::mutex> lock(mutex_);
  RunCensusFamily(context, "census", options_.window_w, options_.window_h,
                  options_.window_w * options_.window_h - 1, CensusTransform, &left_, &right_, frame);
}

void CsCensusCostStage::Run(const Context& context, StereoFrame* frame) const {
  std::lock_guard<std::mutex> lock(mutex_);
  RunCensusFamily(context, "cs_census", options_.window_w, options_.window_h,
                  (options_.window_w * options_.window_h - 1) / 2, CenterSymmetricCensusTransform,
                  &left_, &right_, frame);
}

}  // namespace stereo::census
