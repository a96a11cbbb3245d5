// Optimisers (SGD with momentum, Adam), learning-rate schedules and checkpoints.
//
// Parameters come in groups; each group may scale its learning rate and its gradients (LaC
// multiplies the offset convolutions' gradients by 0.01 before the update). Updates follow
// torch.optim exactly (Adam: L2 weight decay added to the gradient, bias-corrected moments).
//
//   Adam adam({{model.Parameters()}}, AdamOptions{});
//   for (...) { model.ZeroGrad(); loss.Backward(); adam.Step(); }
//   MultiStepLr schedule(1e-3, {10, 12, 14}, 0.5); adam.set_lr(schedule.LrAt(epoch));
//   SaveCheckpoint("ckpt.safetensors", model, adam, {{"epoch", "3"}});
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "stereo/nn/module.h"
#include "stereo/nn/safetensors.h"
#include "stereo/nn/tensor.h"

namespace stereo::nn {

struct ParamGroup {
  std::vector<Tensor> params;
  double lr_scale = 1.0;    // this group's lr = optimiser lr * lr_scale, >= 0
  double grad_scale = 1.0;  // gradients are multiplied by this before the update
};

class Optimizer {
 public:
  virtual ~Optimizer() = default;
  // One update of every parameter that has a gradient (others are skipped, as in PyTorch).
  virtual void Step() = 0;
  void ZeroGrad();
  double lr() const { return lr_; }
  void set_lr(double lr);
  int64_t step_count() const { return step_count_; }
  // Optimiser state as named tensors ("step", "<group>.<index>.<slot>") for checkpoints.
  TensorMap StateDict() const;
  // Restores a StateDict of an optimiser built over the same parameter shapes; throws
  // InvalidArgument naming any missing or wrong-shaped entry.
  void LoadStateDict(const TensorMap& state);
  const std::vector<ParamGroup>& groups() const { return groups_; }

 protected:
  Optimizer(std::vector<ParamGroup> groups, double lr, std::vector<std::string> slot_names);
  // Slot s (momentum buffer, exp_avg, ...) of parameter i of group g, allocated as zeros.
  Tensor& Slot(size_t g, size_t i, size_t s);
  bool HasSlot(size_t g, size_t i, size_t s) const { return slots_[g][i][s].defined(); }
  std::vector<ParamGroup> groups_;
  double lr_;
  int64_t step_count_ = 0;

 private:
  std::vector<std::string> slot_names_;
  std::vector<std::vector<std::vector<Tensor>>> slots_;  // [group][param][slot]
};

struct SgdOptions {
  double lr = 0.01;           // > 0
  double momentum = 0.0;      // 0..1; buffer = momentum * buffer + grad (first step: grad)
  double weight_decay = 0.0;  // >= 0, L2 added to the gradient
  bool IsValid(std::string* error) const;
};

class Sgd : public Optimizer {
 public:
  Sgd(std::vector<ParamGroup> groups, const SgdOptions& options);
  void Step() override;

 private:
  SgdOptions options_;
};

struct AdamOptions {
  double lr = 1e-3;           // > 0
  double beta1 = 0.9;         // [0, 1)
  double beta2 = 0.999;       // [0, 1)
  double eps = 1e-8;          // > 0
  double weight_decay = 0.0;  // >= 0, L2 added to the gradient (not decoupled)
  bool IsValid(std::string* error) const;
};

class Adam : public Optimizer {
 public:
  Adam(std::vector<ParamGroup> groups, const AdamOptions& options);
  void Step() override;

 private:
  AdamOptions options_;
};

// lr = base * gamma ^ floor(epoch / step_size)  (torch StepLR).
class StepLr {
 public:
  StepLr(double base_lr, int step_size, double gamma);
  double LrAt(int epoch) const;

 private:
  double base_lr_;
  int step_size_;
  double gamma_;
};

// lr = base * gamma ^ (number of milestones <= epoch)  (torch MultiStepLR).
class MultiStepLr {
 public:
  MultiStepLr(double base_lr, std::vector<int> milestones, double gamma);
  double LrAt(int epoch) const;

 private:
  double base_lr_;
  std::vector<int> milestones_;
  double gamma_;
};

// One safetensors file holding "model.<key>" and "optimizer.<key>" tensors plus metadata,
// written atomically (a crash never leaves a half-written checkpoint).
void SaveCheckpoint(const std::string& path, const Module& model, const Optimizer& optimizer,
                    const Metadata& metadata = {});
// Restores both (strictly) and returns the metadata.
Metadata LoadCheckpoint(const std::string& path, Module* model, Optimizer* optimizer);

}  // namespace stereo::nn
