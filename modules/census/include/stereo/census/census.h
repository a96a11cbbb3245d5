// stereo::census -- the Census family of matching costs.
//
// Each stage reads frame->left / frame->right (canonical float images, 1 or 3 channels, 8-bit
// intensity scale; the transforms use the gray image) and the range [frame->min_disparity,
// frame->max_disparity), and writes frame->cost (H x W x D, disparity innermost,
// Polarity::kCost: lower is better) as a uint8 volume of Hamming distances. Its buffer is reused
// across frames (CostVolume::Reset) and checked against Context::max_memory_bytes first.
//
// Pixels whose match x - d falls outside the right image hold cost.WorstValue() (255), as
// cost_volume.h prescribes.
//
//   stage        range of real costs          header
//   census       [0, w*h - 1] (<= 80)          census_costs.h
//   cs_census    [0, (w*h - 1) / 2] (<= 40)    census_costs.h
//
// The pixel-wise costs (ad, bt, grad) and adcensus are stereo::costs; the OpenCV StereoSGBM
// baseline is stereo::baselines.
//
// Usage from code (besides the registry / spec strings):
//   stereo::StageRegistry registry;
//   stereo::census::RegisterCensusStages(&registry);
//   auto stage = registry.Create("census", {{"w", "9"}, {"h", "7"}});
//   stage->Run(context, &frame);   // frame.cost now holds Hamming distances (uint8)
#pragma once

#include "stereo/core/registry.h"
#include "stereo/census/census_costs.h"

namespace stereo::census {

// Registers census and cs_census (kCost; module "census").
void RegisterCensusStages(StageRegistry* registry);

}  // namespace stereo::census
