// stereo::census — matching-cost stages and the OpenCV StereoSGBM baseline.
//
// Every cost stage reads frame->left / frame->right (canonical float images, 1 or 3 channels,
// 8-bit intensity scale) and the range [frame->min_disparity, frame->max_disparity), and writes
// frame->cost (H x W x D, disparity innermost, Polarity::kCost: lower is better). Its buffer is
// reused across frames (CostVolume::Reset) and checked against Context::max_memory_bytes first.
//
// Pixels whose match x - d falls outside the right image hold cost.WorstValue() (255 for uint8
// volumes, FLT_MAX for float volumes), as cost_volume.h prescribes.
//
//   stage        cost type  range of real costs          header
//   ad           float32    [0, 255] or [0, trunc]        pixel_costs.h
//   bt           float32    [0, 255] or [0, trunc]        pixel_costs.h
//   grad         float32    see GradOptions               pixel_costs.h
//   census       uint8      [0, w*h - 1] (<= 80)          census_costs.h
//   cs_census    uint8      [0, (w*h - 1) / 2] (<= 40)    census_costs.h
//   adcensus     float32    [0, 2)                        census_costs.h
//   opencv_sgbm  (optimisation: images -> disparity)      opencv_sgbm.h
//
// Usage from code (besides the registry / spec strings):
//   stereo::StageRegistry registry;
//   stereo::census::RegisterCensusStages(&registry);
//   auto stage = registry.Create("census", {{"w", "9"}, {"h", "7"}});
//   stage->Run(context, &frame);   // frame.cost now holds Hamming distances (uint8)
#pragma once

#include "stereo/core/registry.h"
#include "stereo/census/census_costs.h"
#include "stereo/census/opencv_sgbm.h"
#include "stereo/census/pixel_costs.h"

namespace stereo::census {

// Registers ad, bt, grad, census, cs_census, adcensus (kCost) and opencv_sgbm (kOptimization).
void RegisterCensusStages(StageRegistry* registry);

}  // namespace stereo::census
