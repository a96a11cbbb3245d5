#include "stereo/aggregation/aggregation.h"

namespace stereo::aggregation {

void RegisterAggregationStages(StageRegistry* registry) {
  registry->BeginModule("aggregation");
  registry->Register<BoxStage, CbcaStage, SgmStage, ScanlineStage, WtaStage>();
}

}  // namespace stereo::aggregation
