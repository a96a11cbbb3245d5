#include "stereo/nn/stages/register.h"

#include "stereo/nn/stages/lac_gwcnet_stage.h"
#include "stereo/nn/stages/learned_cost_stage.h"

namespace stereo::nn {

void RegisterLearnedStages(StageRegistry* registry) {
  registry->Register<LacGwcNetStage, LacGwcNetStageOptions>(
      "lac_gwcnet", StageKind::kCost,
      "LaC + GwcNet network (LSP + cost self-reassembling, AAAI 2022); needs weights=FILE");
  registry->Register<LearnedCostStage, LearnedCostOptions>(
      "learned_cost", StageKind::kCost,
      "learned descriptor cost (MC-CNN idea: 4 conv layers + LSP, 1 - cosine); embedded weights or weights=FILE");
}

}  // namespace stereo::nn
