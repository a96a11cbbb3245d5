#include "stereo/refine/refine.h"

namespace stereo::refine {

void RegisterRefineStages(StageRegistry* registry) {
  registry->Register<LrCheckStage, LrCheckOptions>();
  registry->Register<SpeckleStage, SpeckleOptions>();
  registry->Register<FillStage, FillOptions>();
  registry->Register<RegionVotingStage, RegionVotingOptions>();
  registry->Register<InterpolateStage, InterpolateOptions>();
  registry->Register<DiscontinuityStage, DiscontinuityOptions>();
  registry->Register<SubpixelEnhanceStage, SubpixelEnhanceOptions>();
  registry->Register<MedianStage, MedianOptions>();
  registry->Register<ToLogitsStage, ToLogitsOptions>();
  registry->Register<RegressStage, RegressOptions>();
  registry->Register<WeightedMedianStage, WeightedMedianOptions>();
}

}  // namespace stereo::refine
