#include "stereo/costs/costs.h"

namespace stereo::costs {

void RegisterCostStages(StageRegistry* registry) {
  registry->BeginModule("costs");
  registry->Register<AdCostStage, BtCostStage, GradCostStage, AdCensusCostStage>();
}

}  // namespace stereo::costs
