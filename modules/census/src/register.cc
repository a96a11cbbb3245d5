#include "stereo/census/census.h"

namespace stereo::census {

void RegisterCensusStages(StageRegistry* registry) {
  registry->BeginModule("census");
  registry->Register<CensusCostStage, CsCensusCostStage>();
}

}  // namespace stereo::census
