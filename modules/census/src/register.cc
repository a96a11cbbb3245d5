#include "stereo/census/census.h"

namespace stereo::census {

void RegisterCensusStages(StageRegistry* registry) {
  registry->Register<AdCostStage, AdOptions>();
  registry->Register<BtCostStage, BtOptions>();
  registry->Register<GradCostStage, GradOptions>();
  registry->Register<CensusCostStage, CensusOptions>();
  registry->Register<CsCensusCostStage, CsCensusOptions>();
  registry->Register<AdCensusCostStage, AdCensusOptions>();
  registry->Register<OpenCvSgbmStage, OpenCvSgbmOptions>();
}

}  // namespace stereo::census
