#include "stereo/costs/costs.h"

namespace stereo::costs {

void RegisterCostStages(StageRegistry* registry) {
  registry->BeginModule("costs");
  registry->Register<AdCostStage, AdOptions>(
      "ad", StageKind::kCost, "absolute intensity difference (mean over colour channels), optionally truncated; float32");
  registry->Register<BtCostStage, BtOptions>(
      "bt", StageKind::kCost, "Birchfield-Tomasi sampling-insensitive dissimilarity (mean over channels); float32");
  registry->Register<GradCostStage, GradOptions>(
      "grad", StageKind::kCost, "gradient difference cost, optionally mixed with AD; float32");
  registry->Register<AdCensusCostStage, AdCensusOptions>(
      "adcensus", StageKind::kCost, "AD-Census (Mei et al. 2011): exp-normalised AD + Census; float32");
}

}  // namespace stereo::costs
