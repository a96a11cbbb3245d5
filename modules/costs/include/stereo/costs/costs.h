// stereo::costs -- pixel-wise and combination matching costs: ad, bt, grad (pixel_costs.h) and
// adcensus (adcensus.h). The Census family itself is stereo::census.
//
// Every cost stage reads frame->left / frame->right (canonical float images, 1 or 3 channels,
// 8-bit intensity scale) and the range [frame->min_disparity, frame->max_disparity), and writes
// frame->cost (H x W x D, disparity innermost, Polarity::kCost: lower is better) as a float32
// volume. Its buffer is reused across frames (CostVolume::Reset) and checked against
// Context::max_memory_bytes first. Pixels whose match x - d falls outside the right image hold
// cost.WorstValue() (FLT_MAX), as cost_volume.h prescribes.
//
//   stage      range of real costs          header
//   ad         [0, 255] or [0, trunc]       pixel_costs.h
//   bt         [0, 255] or [0, trunc]       pixel_costs.h
//   grad       see GradOptions              pixel_costs.h
//   adcensus   [0, 2)                       adcensus.h
//
// Usage from code (besides the registry / spec strings):
//   stereo::StageRegistry registry;
//   stereo::costs::RegisterCostStages(&registry);
//   auto stage = registry.Create("ad", {{"trunc", "20"}});
#pragma once

#include "stereo/core/registry.h"
#include "stereo/costs/adcensus.h"
#include "stereo/costs/pixel_costs.h"

namespace stereo::costs {

// Registers ad, bt, grad and adcensus (module "costs").
void RegisterCostStages(StageRegistry* registry);

}  // namespace stereo::costs
