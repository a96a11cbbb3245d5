#include "stereo/aggregation/aggregation.h"

namespace stereo::aggregation {

void RegisterAggregationStages(StageRegistry* registry) {
  registry->BeginModule("aggregation");
  registry->Register<BoxStage, BoxOptions>(
      "box", StageKind::kAggregation, "mean cost over a (2r+1)^2 window per disparity (SAD with ad)");
  registry->Register<CbcaStage, CbcaOptions>(
      "cbca", StageKind::kAggregation,
      "cross-based cost aggregation (Zhang 2009 / Mei 2011), iterated, mean over the support");
  registry->Register<SgmStage, SgmOptions>(
      "sgm", StageKind::kAggregation, "semi-global matching path costs, 4/8/16 paths, summed");
  registry->Register<ScanlineStage, ScanlineOptions>(
      "scanline", StageKind::kAggregation,
      "AD-Census scanline optimisation (Mei 2011), 4 directions, colour-adaptive penalties");
  registry->Register<WtaStage, WtaOptions>(
      "wta", StageKind::kOptimization,
      "winner-takes-all disparity with uniqueness, sub-pixel fit and optional right view");
}

}  // namespace stereo::aggregation
