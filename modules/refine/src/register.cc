#include "stereo/refine/refine.h"

namespace stereo::refine {

void RegisterRefineStages(StageRegistry* registry) {
  registry->BeginModule("refine");
  const StageKind kind = StageKind::kRefinement;
  registry->Register<LrCheckStage, LrCheckOptions>(
      "lr_check", kind, "left-right consistency check; classifies rejects as occlusion/mismatch");
  registry->Register<SpeckleStage, SpeckleOptions>(
      "speckle", kind, "invalidates connected regions of similar disparity smaller than size");
  registry->Register<FillStage, FillOptions>(
      "fill", kind, "scanline hole filling: background for occlusions, colour/linear for mismatches");
  registry->Register<RegionVotingStage, RegionVotingOptions>(
      "region_voting", kind, "fills outliers by voting in cross-based support regions (Mei et al.)");
  registry->Register<InterpolateStage, InterpolateOptions>(
      "interpolate", kind, "fills outliers from the nearest valid pixels in 16 directions (Mei et al.)");
  registry->Register<DiscontinuityStage, DiscontinuityOptions>(
      "discontinuity", kind, "moves disparity edges to the neighbour with the better matching cost");
  registry->Register<SubpixelEnhanceStage, SubpixelEnhanceOptions>(
      "subpixel_enhance", kind, "parabola fit on the matching cost around each disparity (Mei et al.)");
  registry->Register<MedianStage, MedianOptions>("median", kind, "NaN-aware 3x3 or 5x5 median filter");
  registry->Register<ToLogitsStage, ToLogitsOptions>(
      "to_logits", StageKind::kAggregation, "cost volume -> logits (-cost / T), for regress or learned stages");
  registry->Register<RegressStage, RegressOptions>(
      "regress", StageKind::kOptimization,
      "softmax over the disparities + regression (LaC unimodal window, or soft-argmin with window=0)");
  registry->Register<WeightedMedianStage, WeightedMedianOptions>(
      "weighted_median", kind, "weighted median guided by colour similarity and distance");
}

}  // namespace stereo::refine
