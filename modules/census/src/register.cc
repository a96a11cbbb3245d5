#include "stereo/census/census.h"

namespace stereo::census {

void RegisterCensusStages(StageRegistry* registry) {
  registry->Register<AdCostStage, AdOptions>(
      "ad", StageKind::kCost, "absolute intensity difference (mean over colour channels), optionally truncated; float32");
  registry->Register<BtCostStage, BtOptions>(
      "bt", StageKind::kCost, "Birchfield-Tomasi sampling-insensitive dissimilarity (mean over channels); float32");
  registry->Register<GradCostStage, GradOptions>(
      "grad", StageKind::kCost, "gradient difference cost, optionally mixed with AD; float32");
}

}  // namespace stereo::census
