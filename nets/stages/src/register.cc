#include "stereo/nn/stages/register.h"

#include "stereo/nn/stages/lac_gwcnet_stage.h"

namespace stereo::nn {

void RegisterLearnedStages(StageRegistry* registry) {
  registry->BeginModule("nn_stages");
  registry->Register<LacGwcNetStage, LacGwcNetStageOptions>(
      "lac_gwcnet", StageKind::kCost,
      "LaC + GwcNet network (LSP + cost self-reassembling, AAAI 2022); needs weights=FILE");
}

}  // namespace stereo::nn
