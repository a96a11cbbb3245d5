#include "stereo/nn/stages/register.h"

#include "stereo/nn/stages/lac_gwcnet_stage.h"

namespace stereo::nn {

void RegisterLearnedStages(StageRegistry* registry) {
  registry->BeginModule("nn_stages");
  registry->Register<LacGwcNetStage>();
}

}  // namespace stereo::nn
