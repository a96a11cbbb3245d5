// learned_cost as a Trainable: the descriptor network with the patch hinge loss
// (models/learned_cost_loss.h) on the cosine similarity volume of each training crop.
#include "learned_cost_trainable.h"


#include "stereo/base/error.h"
#include "stereo/core/registry.h"
#include "stereo/nn/models/learned_cost_loss.h"
#include "stereo/nn/stages/learned_cost_stage.h"

namespace stereo::nn::train {
namespace {

constexpr int kDefaultMaxDisparity = 64;  // similarity volume depth when the config sets none

class LearnedCostTrainable : public Trainable {
 public:
  LearnedCostTrainable(const StageSpec& spec, const TrainConfig& config, uint64_t seed) {
    options_ = StageRegistry::BuildOptions<LearnedCostOptions>("learned_cost", spec.options);
    std::string error;
    if (!options_.IsValid(&error)) throw InvalidArgument("learned_cost: " + error);
    max_disparity_ = config.max_disp != 0 ? config.max_disp : kDefaultMaxDisparity;
    margin_ = config.margin;
    if (options_.weights.empty()) {
      Rng rng(seed);
      net_ = std::make_unique<models::LearnedCostNet>(options_.ToModelOptions(), &rng);
    } else {
      net_ = LoadLearnedCostNet(options_);  // fine-tuning from a file
    }
    spec_ = CanonicalSpec("learned_cost", options_, {"weights"});
  }

  Module& module() override { return *net_; }
  int max_disparity() const override { return max_disparity_; }
  std::string spec() const override { return spec_; }

  LossTerms Loss(const Batch& batch) override {
    const Tensor similarity = Similarity(batch);
    const models::PatchHingeLoss loss = models::ComputePatchHingeLoss(similarity, batch.gt, margin_);
    LossTerms terms;
    terms.total = loss.total;
    terms.parts = {{"hinge_hard", loss.hard}, {"hinge_random", loss.random}};
    terms.disparity = models::SimilarityWta(similarity);
    return terms;
  }

  Tensor Predict(const Batch& batch) override { return models::SimilarityWta(Similarity(batch)); }

 private:
  Tensor Similarity(const Batch& batch) {
    return models::CosineVolume(net_->Forward(batch.left), net_->Forward(batch.right), max_disparity_);
  }

  LearnedCostOptions options_;
  int max_disparity_ = kDefaultMaxDisparity;
  double margin_ = 0.2;
  std::unique_ptr<models::LearnedCostNet> net_;
  std::string spec_;
};

}  // namespace

std::unique_ptr<Trainable> MakeLearnedCostTrainable(const StageSpec& spec, const TrainConfig& config, uint64_t seed) {
  return std::make_unique<LearnedCostTrainable>(spec, config, seed);
}

}  // namespace stereo::nn::train
