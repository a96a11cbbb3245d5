#include "stereo/aggregation/aggregation.h"

namespace stereo::aggregation {

void RegisterAggregationStages(StageRegistry* registry) {
  registry->Register<BoxStage, BoxOptions>();
  registry->Register<CbcaStage, CbcaOptions>();
  registry->Register<SgmStage, SgmOptions>();
  registry->Register<ScanlineStage, ScanlineOptions>();
  registry->Register<WtaStage, WtaOptions>();
}

}  // namespace stereo::aggregation
