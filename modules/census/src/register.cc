#include "stereo/census/census.h"

namespace stereo::census {

void RegisterCensusStages(StageRegistry* registry) {
  registry->BeginModule("census");
  registry->Register<CensusCostStage, CensusOptions>(
      "census", StageKind::kCost, "Census transform (odd window up to 9x9) + Hamming distance; uint8");
  registry->Register<CsCensusCostStage, CsCensusOptions>(
      "cs_census", StageKind::kCost, "center-symmetric Census + Hamming distance; uint8");
}

}  // namespace stereo::census
