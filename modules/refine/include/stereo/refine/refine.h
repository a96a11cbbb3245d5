// stereo::refine -- refinement stages: they read and rewrite frame->disparity (float, NaN =
// invalid) and work on any disparity map, classical (integer WTA) or learned (arbitrary floats).
//
//   lr_check        left-right consistency; rejected pixels -> NaN + outliers (occlusion/mismatch)
//   speckle         removes small connected regions of similar disparity
//   region_voting   fills outliers by voting in cross-based support regions (Mei et al.)
//   interpolate     fills outliers from the nearest valid pixels in 16 directions (Mei et al.)
//   fill            fills holes along scanlines: background for occlusions, colour/linear else
//   discontinuity   snaps disparity edges to the neighbour with the better matching cost
//   subpixel_enhance parabola fit on the cost around each (integer) disparity
//   median          NaN-aware 3x3 / 5x5 median
//   weighted_median colour- and distance-weighted median guided by the left image
//   to_logits / regress  cost -> logits -> softmax regression (the bridge to the learned stages)
//
// A typical Mei et al. chain:
//   "... > lr_check > region_voting > interpolate > discontinuity > subpixel_enhance > median".
// Each stage's header documents its exact rule; each has a free function for direct use.
#pragma once

#include "stereo/core/registry.h"
#include "stereo/refine/discontinuity.h"
#include "stereo/refine/distribution.h"
#include "stereo/refine/fill.h"
#include "stereo/refine/interpolate.h"
#include "stereo/refine/lr_check.h"
#include "stereo/refine/median.h"
#include "stereo/refine/region_voting.h"
#include "stereo/refine/speckle.h"
#include "stereo/refine/subpixel_enhance.h"
#include "stereo/refine/weighted_median.h"

namespace stereo::refine {

// Registers every stage listed above (StageKind::kRefinement). Usage:
//   stereo::StageRegistry registry;
//   stereo::refine::RegisterRefineStages(&registry);
//   auto stage = registry.Create("lr_check", {{"max_diff", "1"}});
void RegisterRefineStages(StageRegistry* registry);

}  // namespace stereo::refine
