#include "stereo/stages/builtin.h"

#include <memory>
#include <mutex>
#include <vector>

#include "stereo/base/error.h"
#include "stereo/core/registry.h"
#include "stereo/core/spec.h"

#include "stereo/aggregation/aggregation.h"
#include "stereo/aggregation/fused.h"
#include "stereo/baselines/baselines.h"
#include "stereo/census/census.h"
#include "stereo/costs/costs.h"
#include "stereo/lsp/lsp_cost.h"
#include "stereo/nn/stages/register.h"
#include "stereo/refine/lr_check.h"
#include "stereo/refine/refine.h"

namespace stereo {
namespace {

// lr_check as the fused census > sgm > wta kernel's row stage (stereo/aggregation/fused.h): the
// check of a row runs right after its WTA row, in the kernel's parallel region.
class FusedLrCheckRows : public aggregation::FusedRowStage {
 public:
  explicit FusedLrCheckRows(const refine::LrCheckStage* stage) : stage_(stage) {}
  const Stage& stage() const override { return *stage_; }
  void Begin(StereoFrame* frame) const override { stage_->Begin(frame); }
  void Row(StereoFrame* frame, int y, std::vector<unsigned char>* scratch) const override {
    stage_->Row(frame, y, scratch);
  }
  void End(StereoFrame* frame) const override { stage_->End(frame); }

 private:
  const refine::LrCheckStage* stage_;
};

// census > sgm > wta(right=true) > lr_check as one fused kernel (longer runs are preferred, so
// the three-stage kernel remains for chains without lr_check).
void RegisterFusedLrCheck(FusionRegistry* registry) {
  FusedKernel kernel;
  kernel.stages = {"census", "sgm", "wta", "lr_check"};
  kernel.drops = kFieldCost;
  kernel.make = [](const std::vector<const Stage*>& stages) -> std::unique_ptr<Stage> {
    const auto* lr_check = stages.size() == 4 ? dynamic_cast<const refine::LrCheckStage*>(stages[3]) : nullptr;
    if (lr_check == nullptr) return nullptr;
    return aggregation::MakeFusedCensusSgmWta(stages, std::make_unique<FusedLrCheckRows>(lr_check));
  };
  registry->Add(std::move(kernel));
}

struct PresetDefinition {
  const char* name;
  const char* spec;
  const char* description;
};

const PresetDefinition kPresets[] = {
    {"sad", "ad > box(r=3) > wta(subpixel=parabola,right=true) > lr_check > fill > median(k=3)",
     "absolute differences, 7x7 box aggregation, winner-takes-all with left-right check and fill"},
    // sgm: P1/P2, the left-right tolerance and the 5x5 median were chosen on the developer set
    // (../shared/data: every dataset's error went down against P1/P2 = 7/86, max_diff 1, 3x3;
    // adaptive P2 helped Middlebury/ETH3D but hurt KITTI, so it stays off).
    {"sgm",
     "census > sgm(paths=8,p1=8,p2=77) > wta(subpixel=parabola,right=true) > lr_check(max_diff=2) > "
     "fill > median(k=5)",
     "Census cost + 8-path semi-global matching (Hirschmueller 2008) with left-right check and fill"},
    // adcensus: Mei et al. 2011's chain with subpixel_enhance before the median. Mei's lambda_AD
    // = 10 and Pi1/Pi2 = 1/3 lost to sgbm on KITTI and ETH3D (gray pairs with exposure changes,
    // where the AD term misleads), hence the weak AD term (lambda_ad 300) and max_diff 2. Mei's
    // 34-pixel arms (cbca l1) average the cost over up to 69 rows, so slanted surfaces (KITTI's
    // road) came out as horizontal bands of one disparity and the preset lost to sgm there
    // (Out3_noc 12.9 vs 6.7 on the train split's KITTI 2012 scenes). Chosen on the train split
    // of datasets/splits/preset_tuning.txt only (stereo eval): a KITTI sweep over arms 34/17,
    // 24/12, 17/8, 10/5, 2 or 4 iterations, tau1 10 or 20 and Pi1/Pi2 0.3..1.5 / 3..6, then the
    // 6 best and the old defaults on all 11 scenes; arms l1/l2 = 7/3 with Pi1/Pi2 = 0.5/6 had the lowest mean of each
    // scene's figure relative to sgm's (0.85; old defaults 1.28): KITTI 2012 12.9 -> 6.8, KITTI
    // 2015 4.2 -> 3.9, Middlebury 10.3 -> 6.1, ETH3D 7.1 -> 6.0, SceneFlow 39.7 -> 37.3. The
    // README reports the held-out scenes.
    {"adcensus",
     "adcensus(lambda_ad=300) > cbca(l1=7,l2=3) > scanline(pi1=0.5,pi2=6) > wta(right=true) > "
     "lr_check(max_diff=2) > region_voting > interpolate > discontinuity > subpixel_enhance > median(k=5)",
     "AD-Census (Mei et al. 2011): cross-based aggregation, scanline optimisation, full refinement"},
    // lsp / lsp_census: the classical LSP cost (modules/lsp) in the sgm chain. The LSP distance
    // is on a 32-bit scale (census 9x7: 62), so lsp halves the sgm penalties (8/77 lost on
    // every dataset of ../shared/data but ETH3D); lsp_census adds 0.5 x census to it.
    {"lsp",
     "lsp > sgm(paths=8,p1=4,p2=40) > wta(subpixel=parabola,right=true) > lr_check(max_diff=2) > fill > "
     "median(k=5)",
     "LSP cost (cosine similarities to dilated neighbours, L1) + 8-path SGM, left-right check and fill"},
    {"lsp_census",
     "lsp_census > sgm(paths=8,p1=8,p2=77) > wta(subpixel=parabola,right=true) > lr_check(max_diff=2) > "
     "fill > median(k=5)",
     "LSP + 0.5 x Census (the lsp+census combination) + 8-path SGM, left-right check and fill"},
    // hybrid: the learned_cost descriptors (embedded weights, configs/learned_cost.yaml) mixed with
    // a 9x7 Census in the sgm chain: cost = (1 - cosine) + 2 x Hamming / 62, in [0, 4]. The mix
    // weight, P1/P2 and float_scale were chosen on the train split of
    // datasets/splits/preset_tuning.txt only (README "Hybrid pipelines").
    {"hybrid",
     "learned_cost(census_weight=2) > sgm(paths=8,p1=0.5,p2=5,float_scale=256) > "
     "wta(subpixel=parabola,right=true) > lr_check(max_diff=2) > fill > median(k=5)",
     "learned CNN + LSP descriptors (embedded weights, 1 - cosine) + 2 x Census, 8-path SGM, left-right check and fill"},
    // sgm+dsr / sgm+csr: LaC's self-reassembling refinements after the sgm chain, with the
    // weights compiled into the library (configs/sgm_dsr.yaml, configs/sgm_csr.yaml train the
    // chains up to dsr / csr; README "Learned refinement after classical stages"). The median
    // after dsr won on the train split (mean headline figure 15.05 against 16.14 without it);
    // csr's T = 128: regress alone is as good at 16..256 on two train scenes, and at 16 the SGM
    // distribution is so peaked that training flattened it by blending neighbours (README).
    {"sgm+dsr",
     "census > sgm(paths=8,p1=8,p2=77) > wta(subpixel=parabola,right=true) > lr_check(max_diff=2) > fill > dsr > "
     "median(k=5)",
     "the sgm chain, then DSR (learned neighbours re-assemble the disparity; embedded weights) and a median"},
    {"sgm+csr", "census > sgm(paths=8,p1=8,p2=77) > to_logits(t=128) > csr > regress",
     "Census + 8-path SGM as a distribution (softmax of -cost / 128), CSR re-assembles it, regression (embedded "
     "weights)"},
    {"sgbm", "opencv_sgbm", "OpenCV's cv::StereoSGBM, the reference baseline"},
    // The paper's final model: LSP (full multi-level setting), CSR with N = 2, unimodal
    // regression. Its network is built on first run; it needs --weights (or weights=FILE).
    {"lac_gwcnet", "lac_gwcnet",
     "LaC + GwcNet (AAAI 2022): LSP + cost self-reassembling network; needs --weights FILE"},
    // GA-Net-deep as the official code, and LaC on it: LSP (full) in the cost volume, CSR (N = 2,
    // unimodal) in place of the final LGA head.
    {"ganet_deep", "ganet_deep", "GA-Net-deep (CVPR 2019): SGA / LGA guided aggregation network; needs --weights FILE"},
    {"lac_ganet", "lac_ganet", "LaC + GA-Net-deep: LSP in the cost volume, CSR instead of LGA; needs --weights FILE"},
};

std::mutex& Mutex() {
  static std::mutex mutex;
  return mutex;
}

std::vector<UnavailablePreset>& Unavailable() {
  static std::vector<UnavailablePreset> list;
  return list;
}

// The modules that named themselves while RegisterBuiltinStages ran (not those of other code that
// registers into the global registry too).
std::vector<std::string>& Modules() {
  static std::vector<std::string> list;
  return list;
}

}  // namespace

std::vector<std::string> BuiltinModules() {
  RegisterBuiltinStages();
  std::lock_guard<std::mutex> lock(Mutex());
  return Modules();
}

void RegisterBuiltinStages() {
  std::lock_guard<std::mutex> lock(Mutex());
  static bool done = false;
  if (done) return;
  done = true;
  StageRegistry& registry = StageRegistry::Global();
  const size_t modules_before = registry.Modules().size();
  census::RegisterCensusStages(&registry);
  costs::RegisterCostStages(&registry);
  baselines::RegisterBaselineStages(&registry);
  lsp::RegisterLspCostStages(&registry);
  aggregation::RegisterAggregationStages(&registry);
  refine::RegisterRefineStages(&registry);
  nn::RegisterLearnedStages(&registry);
  Modules().assign(registry.Modules().begin() + modules_before, registry.Modules().end());
  aggregation::RegisterFusedKernels(&FusionRegistry::Global());
  RegisterFusedLrCheck(&FusionRegistry::Global());
  PresetRegistry& presets = PresetRegistry::Global();
  for (const PresetDefinition& p : kPresets) {
    // A preset is offered only when it builds (every stage exists and accepts its options), so
    // a broken preset definition shows up in `stereo presets` instead of failing every command.
    try {
      BuildPipeline(ParsePipelineSpec(p.spec), registry);
      presets.Add(p.name, p.spec, p.description);
    } catch (const Error& e) {
      Unavailable().push_back({p.name, p.spec, e.what()});
    }
  }
}

std::vector<UnavailablePreset> UnavailablePresets() {
  RegisterBuiltinStages();
  std::lock_guard<std::mutex> lock(Mutex());
  return Unavailable();
}

std::string DefaultPresetName() {
  RegisterBuiltinStages();
  for (const char* name : {"sgm", "sad"}) {
    if (PresetRegistry::Global().Find(name) != nullptr) return name;
  }
  throw InvalidArgument("no default pipeline: this build has neither the 'sgm' nor the 'sad' preset; "
                        "pass one with -p (see `stereo stages`)");
}

}  // namespace stereo
