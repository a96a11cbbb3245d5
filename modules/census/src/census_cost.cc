// census and cs_census stages: transform both images, then the Hamming volume.
#include "stereo/census/census_costs.h"

#include "cost_common.h"

namespace stereo::census {
namespace {

template <typename TransformFn>
void RunCensusFamily(const Context& context, const char* stage, int w, int h, TransformFn transform,
                     CensusDescriptors* left, CensusDescriptors* right, StereoFrame* frame) {
  CheckPair(frame->left, frame->right, frame->num_disparities(), stage);
  CheckWindow(frame->left, w, h, stage);
  transform(context, frame->left.Gray(), w, h, left);
  transform(context, frame->right.Gray(), w, h, right);
  HammingCostVolume(context, *left, *right, frame->min_disparity, frame->num_disparities(), &frame->cost);
}

}  // namespace

void CensusCostStage::Run(const Context& context, StereoFrame* frame) const {
  std::lock_guard<std::mutex> lock(mutex_);
  RunCensusFamily(context, "census", options_.window_w, options_.window_h, CensusTransform, &left_,
                  &right_, frame);
}

void CsCensusCostStage::Run(const Context& context, StereoFrame* frame) const {
  std::lock_guard<std::mutex> lock(mutex_);
  RunCensusFamily(context, "cs_census", options_.window_w, options_.window_h,
                  CenterSymmetricCensusTransform, &left_, &right_, frame);
}

}  // namespace stereo::census
