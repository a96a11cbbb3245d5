// stereo::aggregation — cost aggregation and optimisation stages.
//
//   stage     kind          reads -> writes                  header
//   box       aggregation   cost -> cost (float32)           box.h
//   cbca      aggregation   cost -> cost (float32)           cbca.h      (arms: cross_support.h)
//   sgm       aggregation   cost -> cost (uint16 / float32)  sgm.h
//   scanline  aggregation   cost -> cost (float32)           scanline.h
//   wta       optimisation  cost -> disparity [, right]      wta.h
//
// Typical pipelines: "census > sgm > wta", "adcensus > cbca > scanline > wta", "ad > box > wta".
// Every stage takes any CostType (uint8, uint16, float32). Cells that hold the volume's
// WorstValue() (x - d outside the right image) are "non-computable"; each header says how it
// treats them. All stages are deterministic for any thread count (stereo::ParallelFor).
//
// From code:
//   stereo::StageRegistry registry;
//   stereo::aggregation::RegisterAggregationStages(&registry);
//   auto sgm = registry.Create("sgm", {{"paths", "8"}, {"p1", "7"}, {"p2", "86"}});
// or call the free functions (AggregateSgm, ComputeWta, ...) declared in the stage headers.
#pragma once

#include "stereo/aggregation/box.h"
#include "stereo/aggregation/cbca.h"
#include "stereo/aggregation/cross_support.h"
#include "stereo/aggregation/scanline.h"
#include "stereo/aggregation/sgm.h"
#include "stereo/aggregation/wta.h"
#include "stereo/core/registry.h"

namespace stereo::aggregation {

// Registers box, cbca, sgm, scanline (kAggregation) and wta (kOptimization).
void RegisterAggregationStages(StageRegistry* registry);

}  // namespace stereo::aggregation
