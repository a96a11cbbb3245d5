#include "stereo/census/census.h"

namespace stereo::census {

void RegisterCensusStages(StageRegistry* registry) {
  registry->Register<AdCostStage, BtCostStage, GradCostStage, CensusCostStage, CsCensusCostStage,
                     AdCensusCostStage, OpenCvSgbmStage>();
}

}  // namespace stereo::census
