// What the trainer needs from a learned model: the module, its training forward with the loss,
// and its prediction. A learned stage becomes trainable by registering a factory under its stage
// name; `stereo train` then accepts its specs.
//
//   class MyTrainable : public Trainable { ... };
//   TrainableRegistry::Global().Register("my_stage", [](const StageSpec& spec, const TrainConfig& c,
//                                                      uint64_t seed) { return std::make_unique<MyTrainable>(...); });
#pragma once

#include <functional>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "stereo/core/spec.h"
#include "stereo/nn/module.h"
#include "stereo/nn/optim.h"
#include "stereo/nn/train/config.h"
#include "stereo/nn/train/data.h"

namespace stereo::nn::train {

struct LossTerms {
  Tensor total;                                        // scalar, what Backward starts from
  std::vector<std::pair<std::string, double>> parts;   // named scalars for the log
  Tensor disparity;                                    // the final prediction (N x H x W), detached
};

class Trainable {
 public:
  virtual ~Trainable() = default;
  virtual Module& module() = 0;
  // Parameter groups for Adam (default: one group of every parameter).
  virtual std::vector<ParamGroup> ParamGroups() { return {ParamGroup{module().Parameters()}}; }
  // Training-mode forward and loss on one micro-batch. The module is in training mode.
  virtual LossTerms Loss(const Batch& batch) = 0;
  // Eval-mode prediction (called under NoGradGuard with the module in eval mode): N x H x W.
  virtual Tensor Predict(const Batch& batch) = 0;
  // The network's disparity range [0, max): GT outside is ignored by loss and metrics.
  virtual int max_disparity() const = 0;
  // Canonical spec of the model (logged, stored in checkpoints, checked on resume).
  virtual std::string spec() const = 0;
};

using TrainableFactory =
    std::function<std::unique_ptr<Trainable>(const StageSpec& spec, const TrainConfig& config, uint64_t seed)>;
// A learned stage that refines the output of classical stages (dsr, csr): `input` is the spec
// of the stages before it (their outputs are computed on the fly for every batch).
using RefinementFactory = std::function<std::unique_ptr<Trainable>(
    const StageSpec& spec, const PipelineSpec& input, const TrainConfig& config, uint64_t seed)>;

class TrainableRegistry {
 public:
  static TrainableRegistry& Global();  // holds lac_gwcnet and learned_cost from the start
  void Register(const std::string& stage, TrainableFactory factory);
  void RegisterRefinement(const std::string& stage, RefinementFactory factory);
  std::vector<std::string> Names() const;
  // Resolves `spec_text` (a preset name or a text spec), finds its stage's factory and builds the
  // model with `seed`. The spec is one learned stage, or for a refinement (dsr, csr) classical
  // stages followed by it ("census > sgm > wta > fill > dsr"; the stages must be registered in
  // StageRegistry::Global()). Throws SpecError / InvalidArgument naming the problem (unknown or
  // non-learned stage, several stages where one is needed, bad options).
  std::unique_ptr<Trainable> Create(const std::string& spec_text, const TrainConfig& config, uint64_t seed) const;

 private:
  std::map<std::string, TrainableFactory> factories_;
  std::map<std::string, RefinementFactory> refinements_;
};

}  // namespace stereo::nn::train
