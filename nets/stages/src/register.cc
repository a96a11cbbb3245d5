#include "stereo/nn/stages/register.h"

#include "stereo/nn/stages/ganet_stage.h"
#include "stereo/nn/stages/lac_gwcnet_stage.h"
#include "stereo/nn/stages/learned_cost_stage.h"
#include "stereo/nn/stages/self_reassembly_stage.h"

namespace stereo::nn {

void RegisterLearnedStages(StageRegistry* registry) {
  registry->BeginModule("nn_stages");
  registry->Register<LacGwcNetStage>();
  // One stage class serves both GA-Net networks, so each registration names its own options.
  registry->Register<GanetStage, GanetDeepStageOptions>(
      "ganet_deep", StageKind::kCost, "GA-Net-deep (CVPR 2019, official module names); needs weights=FILE");
  registry->Register<GanetStage, LacGanetStageOptions>(
      "lac_ganet", StageKind::kCost, "LaC + GA-Net-deep (LSP in the cost volume, CSR instead of LGA); needs weights=FILE");
  registry->Register<LearnedCostStage, LearnedCostOptions>(
      "learned_cost", StageKind::kCost,
      "learned descriptor cost (MC-CNN idea: 4 conv layers + LSP, 1 - cosine); embedded weights or weights=FILE");
  registry->Register<DsrStage, SelfReassemblyStageOptions>(
      "dsr", StageKind::kRefinement,
      "LaC disparity self-reassembling: U-Net neighbours from the left image re-assemble the disparity; embedded "
      "weights or weights=FILE");
  registry->Register<CsrStage, SelfReassemblyStageOptions>(
      "csr", StageKind::kAggregation,
      "LaC cost self-reassembling of a to_logits volume (then regress); embedded weights or weights=FILE");
}

}  // namespace stereo::nn
