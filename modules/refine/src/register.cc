#include "stereo/refine/refine.h"

namespace stereo::refine {

void RegisterRefineStages(StageRegistry* registry) {
  registry->BeginModule("refine");
  registry->Register<LrCheckStage, SpeckleStage, FillStage, RegionVotingStage, InterpolateStage,
                     DiscontinuityStage, SubpixelEnhanceStage, MedianStage, ToLogitsStage,
                     RegressStage, WeightedMedianStage>();
}

}  // namespace stereo::refine
