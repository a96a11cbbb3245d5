#include "stereo/nn/train/trainable.h"

#include <algorithm>
#include <cstring>
#include <tuple>

#include "stereo/base/error.h"
#include "learned_cost_trainable.h"
#include "self_reassembly_trainable.h"
#include "stereo/nn/autograd.h"
#include "stereo/nn/models/lac_loss.h"
#include "stereo/nn/stages/ganet_stage.h"
#include "stereo/nn/stages/lac_gwcnet_stage.h"

namespace stereo::nn::train {
namespace {

// lac_gwcnet: every option combination of the stage; the official loss (models/lac_loss.h).
class LacTrainable : public Trainable {
 public:
  LacTrainable(const StageSpec& spec, const TrainConfig& config, uint64_t seed) {
    options_ = StageRegistry::BuildOptions<LacGwcNetStageOptions>("lac_gwcnet", spec.options);
    if (config.max_disp != 0) {
      for (const auto& [key, value] : spec.options) {
        if (key == "maxdisp" && value != std::to_string(config.max_disp)) {
          throw InvalidArgument("the config's max_disp " + std::to_string(config.max_disp) +
                                " contradicts the model spec's maxdisp=" + value);
        }
      }
      options_.max_disparity = config.max_disp;
    }
    std::string error;
    if (!options_.IsValid(&error)) throw InvalidArgument("lac_gwcnet: " + error);
    loss_options_.head_weights = config.head_weights;
    loss_options_.refined_weight = config.refined_weight;
    loss_options_.mu = config.mu;
    loss_options_.laplace_scale = config.laplace_scale;
    if (!loss_options_.IsValid(&error)) throw InvalidArgument("loss: " + error);
    Rng rng(seed);
    net_ = std::make_unique<models::LacGwcNet>(options_.ToModelOptions(), &rng);  // official init
    if (!options_.weights.empty()) LoadLacWeights(options_.weights, net_.get());
    net_->set_keep_volumes(false);  // the loss reads probabilities, not logits
    net_->set_recompute(config.recompute);
    spec_ = CanonicalSpec("lac_gwcnet", options_, {"weights", "cost"});
  }

  Module& module() override { return *net_; }
  int max_disparity() const override { return options_.max_disparity; }
  std::string spec() const override { return spec_; }

  LossTerms Loss(const Batch& batch) override {
    const models::LacGwcNetOutput out = net_->Run(batch.left, batch.right);
    const models::LacLoss loss = models::ComputeLacLoss(out, batch.gt, net_->options(), loss_options_);
    LossTerms terms;
    terms.total = loss.total;
    const char* names[4] = {"1", "2", "3", "r"};
    for (size_t k = 0; k < loss.smooth_l1.size(); ++k) terms.parts.emplace_back(std::string("sl1_") + names[k], loss.smooth_l1[k].item());
    for (size_t k = 0; k < loss.cross_entropy.size(); ++k) terms.parts.emplace_back(std::string("ce_") + names[k], loss.cross_entropy[k].item());
    terms.disparity = out.disparity.Detach();
    return terms;
  }

  Tensor Predict(const Batch& batch) override { return net_->Run(batch.left, batch.right).disparity; }

 private:
  LacGwcNetStageOptions options_;
  models::LacLossOptions loss_options_;
  std::unique_ptr<models::LacGwcNet> net_;
  std::string spec_;
};

// ganet_deep / lac_ganet: GANet's 0.2 / 0.6 / 1.0 head weights (the config's head_weights are
// LaC-GwcNet's and do not apply); with unimodal, LaC's mu * smooth-L1 + cross-entropy (config mu,
// laplace_scale). Inputs are normalised per image (invariant to the data's ImageNet mapping).
template <typename StageOptions>
class GanetTrainable : public Trainable {
 public:
  GanetTrainable(const StageSpec& spec, const TrainConfig& config, uint64_t seed) : config_(config) {
    const char* name = StageOptions::StageName();
    StageOptions options = StageRegistry::BuildOptions<StageOptions>(name, spec.options);
    if (config.max_disp != 0) {
      for (const auto& [key, value] : spec.options) {
        if (key == "maxdisp" && value != std::to_string(config.max_disp)) {
          throw InvalidArgument("the config's max_disp " + std::to_string(config.max_disp) +
                                " contradicts the model spec's maxdisp=" + value);
        }
      }
      options.max_disparity = config.max_disp;
    }
    std::string error;
    if (!options.IsValid(&error)) throw InvalidArgument(std::string(name) + ": " + error);
    for (const auto& [w, h, what] : {std::tuple<int, int, const char*>{config.crop_width, config.crop_height, "crop"},
                                     {config.val_crop_width, config.val_crop_height, "val_crop"}}) {
      if (w % 48 != 0 || h % 48 != 0) {
        throw InvalidArgument(std::string(name) + " needs image sizes that are multiples of 48: the config's " + what +
                              " is [" + std::to_string(w) + ", " + std::to_string(h) + "]");
      }
    }
    models::LacGanetOptions model = options.ToModelOptions();
    model.seed = seed;
    net_ = std::make_unique<models::LacGanet>(model);
    if (!options.weights.empty()) LoadGanetWeights(options.weights, name, net_.get());
    options_ = options;
    spec_ = CanonicalGanetSpec(name, options);
  }

  Module& module() override { return *net_; }
  int max_disparity() const override { return options_.max_disparity; }
  std::string spec() const override { return spec_; }

  LossTerms Loss(const Batch& batch) override {
    const models::LacGanetOutput out = net_->Run(models::GanetNormalize(batch.left), models::GanetNormalize(batch.right));
    const models::LacGanetLoss loss = net_->Loss(out, batch.gt, config_.mu, config_.laplace_scale);
    LossTerms terms;
    terms.total = loss.total;
    for (size_t k = 0; k < loss.smooth_l1.size(); ++k) terms.parts.emplace_back("sl1_" + std::to_string(k), loss.smooth_l1[k].item());
    for (size_t k = 0; k < loss.cross_entropy.size(); ++k) terms.parts.emplace_back("ce_" + std::to_string(k), loss.cross_entropy[k].item());
    terms.disparity = out.disparity.Detach();
    return terms;
  }

  Tensor Predict(const Batch& batch) override {
    return net_->Run(models::GanetNormalize(batch.left), models::GanetNormalize(batch.right)).disparity;
  }

 private:
  TrainConfig config_;
  StageOptions options_;
  std::unique_ptr<models::LacGanet> net_;
  std::string spec_;
};

template <typename StageOptions>
void RegisterGanet(TrainableRegistry* registry) {
  registry->Register(StageOptions::StageName(), [](const StageSpec& spec, const TrainConfig& config, uint64_t seed) {
    return std::unique_ptr<Trainable>(new GanetTrainable<StageOptions>(spec, config, seed));
  });
}

}  // namespace

TrainableRegistry& TrainableRegistry::Global() {
  static TrainableRegistry* registry = [] {
    auto* r = new TrainableRegistry;
    r->Register("lac_gwcnet", [](const StageSpec& spec, const TrainConfig& config, uint64_t seed) {
      return std::unique_ptr<Trainable>(new LacTrainable(spec, config, seed));
    });
    RegisterGanet<GanetDeepStageOptions>(r);
    RegisterGanet<LacGanetStageOptions>(r);
    r->Register("learned_cost", MakeLearnedCostTrainable);
    r->RegisterRefinement("dsr", MakeDsrTrainable);
    r->RegisterRefinement("csr", MakeCsrTrainable);
    return r;
  }();
  return *registry;
}

void TrainableRegistry::Register(const std::string& stage, TrainableFactory factory) {
  if (factories_.count(stage)) throw InvalidArgument("trainable '" + stage + "' is already registered");
  factories_[stage] = std::move(factory);
}

void TrainableRegistry::RegisterRefinement(const std::string& stage, RefinementFactory factory) {
  if (factories_.count(stage) || refinements_.count(stage)) {
    throw InvalidArgument("trainable '" + stage + "' is already registered");
  }
  refinements_[stage] = std::move(factory);
}

std::vector<std::string> TrainableRegistry::Names() const {
  std::vector<std::string> names;
  for (const auto& [name, f] : factories_) names.push_back(name);
  for (const auto& [name, f] : refinements_) names.push_back(name);
  std::sort(names.begin(), names.end());
  return names;
}

std::unique_ptr<Trainable> TrainableRegistry::Create(const std::string& spec_text, const TrainConfig& config,
                                                     uint64_t seed) const {
  const PipelineSpec spec = ResolvePipelineSpec(spec_text);
  std::string names;
  for (const auto& n : Names()) names += (names.empty() ? "" : ", ") + n;
  const StageSpec& last = spec.stages.back();
  if (auto refinement = refinements_.find(last.name); refinement != refinements_.end()) {
    PipelineSpec input = spec;
    input.stages.pop_back();
    if (input.stages.empty()) {
      throw SpecError("stage '" + last.name + "' refines the output of classical stages: name them before it (e.g. " +
                          (last.name == "dsr" ? "\"census > sgm > wta > fill > dsr\"" : "\"census > sgm > to_logits > csr\"") + ")",
                      spec.text, last.name_span);
    }
    for (const StageSpec& s : input.stages) {
      if (factories_.count(s.name) || refinements_.count(s.name)) {
        throw SpecError("only the last stage of a training model is learned; '" + s.name + "' is one too", spec.text,
                        s.name_span);
      }
    }
    try {
      return refinement->second(last, input, config, seed);
    } catch (const OptionError& e) {
      throw SpecError(e.what(), spec.text, last.span);
    }
  }
  if (spec.stages.size() != 1) {
    throw SpecError("a training model is one learned stage (trainable: " + names + "), got " +
                        std::to_string(spec.stages.size()) + " stages",
                    spec.text, SpecSpan{0, spec.text.size()});
  }
  const StageSpec& stage = spec.stages[0];
  auto it = factories_.find(stage.name);
  if (it == factories_.end()) {
    throw SpecError("stage '" + stage.name + "' cannot be trained (trainable: " + names + ")", spec.text,
                    stage.name_span);
  }
  try {
    return it->second(stage, config, seed);
  } catch (const OptionError& e) {
    throw SpecError(e.what(), spec.text, stage.span);
  }
}

}  // namespace stereo::nn::train
