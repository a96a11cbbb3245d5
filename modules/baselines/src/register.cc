#include "stereo/baselines/baselines.h"

namespace stereo::baselines {

void RegisterBaselineStages(StageRegistry* registry) {
  registry->BeginModule("baselines");
  registry->Register<OpenCvSgbmStage>();
}

}  // namespace stereo::baselines
