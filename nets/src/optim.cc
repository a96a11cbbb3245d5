#include "stereo/nn/optim.h"

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "op_util.h"
#include "stereo/base/error.h"
#include "stereo/nn/autograd.h"

namespace stereo::nn {
namespace {
using detail::DispatchFloat;

template <typename Options>
void Validate(const Options& options, const char* what) {
  std::string error;
  if (!options.IsValid(&error)) throw InvalidArgument(std::string(what) + ": " + error);
}
}  // namespace

Optimizer::Optimizer(std::vector<ParamGroup> groups, double lr, std::vector<std::string> slot_names)
    : groups_(std::move(groups)), lr_(lr), slot_names_(std::move(slot_names)) {
  for (size_t g = 0; g < groups_.size(); ++g) {
    if (!(groups_[g].lr_scale >= 0.0)) {
      throw InvalidArgument("Optimizer: group " + std::to_string(g) + " lr_scale must be >= 0");
    }
    for (const Tensor& p : groups_[g].params) {
      if (!p.defined() || !p.requires_grad() || !p.is_leaf()) {
        throw InvalidArgument("Optimizer: group " + std::to_string(g) + " holds a tensor that is not a trainable leaf");
      }
    }
    slots_.emplace_back(groups_[g].params.size(), std::vector<Tensor>(slot_names_.size()));
  }
}

void Optimizer::ZeroGrad() {
  for (ParamGroup& g : groups_)
    for (Tensor& p : g.params) p.ZeroGrad();
}

void Optimizer::set_lr(double lr) {
  if (!(lr >= 0.0)) throw InvalidArgument("Optimizer: lr = " + std::to_string(lr) + ", expected >= 0");
  lr_ = lr;
}

Tensor& Optimizer::Slot(size_t g, size_t i, size_t s) {
  Tensor& t = slots_[g][i][s];
  if (!t.defined()) t = Tensor::Zeros(groups_[g].params[i].shape(), groups_[g].params[i].dtype());
  return t;
}

TensorMap Optimizer::StateDict() const {
  TensorMap m;
  m["step"] = Tensor::FromVector(std::vector<int64_t>{step_count_}, {});
  for (size_t g = 0; g < slots_.size(); ++g)
    for (size_t i = 0; i < slots_[g].size(); ++i)
      for (size_t s = 0; s < slot_names_.size(); ++s)
        if (slots_[g][i][s].defined()) {
          m[std::to_string(g) + "." + std::to_string(i) + "." + slot_names_[s]] = slots_[g][i][s];
        }
  return m;
}

void Optimizer::LoadStateDict(const TensorMap& state) {
  auto step = state.find("step");
  if (step == state.end() || step->second.dtype() != DType::kI64 || step->second.numel() != 1) {
    throw InvalidArgument("Optimizer::LoadStateDict: missing I64 scalar \"step\"");
  }
  for (const auto& [key, t] : state) {
    if (key == "step") continue;
    size_t g = 0, i = 0;
    char name[64] = {0};
    if (std::sscanf(key.c_str(), "%zu.%zu.%63s", &g, &i, name) != 3 || g >= slots_.size() || i >= slots_[g].size()) {
      throw InvalidArgument("Optimizer::LoadStateDict: unexpected key \"" + key + "\"");
    }
    auto it = std::find(slot_names_.begin(), slot_names_.end(), std::string(name));
    if (it == slot_names_.end()) throw InvalidArgument("Optimizer::LoadStateDict: unknown slot in \"" + key + "\"");
    const Tensor& p = groups_[g].params[i];
    if (t.shape() != p.shape()) {
      throw InvalidArgument("Optimizer::LoadStateDict: \"" + key + "\" has shape " + ShapeString(t.shape()) +
                            ", parameter has " + ShapeString(p.shape()));
    }
    Slot(g, i, static_cast<size_t>(it - slot_names_.begin())).CopyFrom(t);
  }
  step_count_ = static_cast<int64_t>(step->second.Get(0));
}

bool SgdOptions::IsValid(std::string* error) const {
  if (!(lr > 0.0) || !(momentum >= 0.0 && momentum <= 1.0) || !(weight_decay >= 0.0)) {
    if (error) *error = "lr > 0, momentum in [0, 1], weight_decay >= 0 required";
    return false;
  }
  return true;
}

Sgd::Sgd(std::vector<ParamGroup> groups, const SgdOptions& options)
    : Optimizer(std::move(groups), options.lr, {"momentum_buffer"}), options_(options) {
  Validate(options, "Sgd");
}

void Sgd::Step() {
  NoGradGuard no_grad;
  step_count_++;
  for (size_t g = 0; g < groups_.size(); ++g) {
    const double lr = lr_ * groups_[g].lr_scale, scale = groups_[g].grad_scale;
    for (size_t i = 0; i < groups_[g].params.size(); ++i) {
      Tensor p = groups_[g].params[i];
      const Tensor grad = p.grad();
      if (!grad.defined()) continue;
      const bool use_momentum = options_.momentum > 0.0;
      // torch.optim.SGD starts the buffer at the first gradient, not at zero.
      const bool fresh = use_momentum && !HasSlot(g, i, 0);
      Tensor buffer = use_momentum ? Slot(g, i, 0) : Tensor();
      DispatchFloat(p.dtype(), "Sgd", [&](auto zero) {
        using T = decltype(zero);
        T* w = p.data<T>();
        const T* gr = grad.data<T>();
        T* b = use_momentum ? buffer.data<T>() : nullptr;
        for (int64_t k = 0; k < p.numel(); ++k) {
          double d = gr[k] * scale + options_.weight_decay * w[k];
          if (use_momentum) {
            d = fresh ? d : options_.momentum * b[k] + d;
            b[k] = static_cast<T>(d);
          }
          w[k] = static_cast<T>(w[k] - lr * d);
        }
      });
    }
  }
}

bool AdamOptions::IsValid(std::string* error) const {
  if (!(lr > 0.0) || !(beta1 >= 0.0 && beta1 < 1.0) || !(beta2 >= 0.0 && beta2 < 1.0) || !(eps > 0.0) ||
      !(weight_decay >= 0.0)) {
    if (error) *error = "lr > 0, beta1 and beta2 in [0, 1), eps > 0, weight_decay >= 0 required";
    return false;
  }
  return true;
}

Adam::Adam(std::vector<ParamGroup> groups, const AdamOptions& options)
    : Optimizer(std::move(groups), options.lr, {"exp_avg", "exp_avg_sq"}), options_(options) {
  Validate(options, "Adam");
}

void Adam::Step() {
  NoGradGuard no_grad;
  step_count_++;
  const double bias1 = 1.0 - std::pow(options_.beta1, static_cast<double>(step_count_));
  const double bias2 = 1.0 - std::pow(options_.beta2, static_cast<double>(step_count_));
  for (size_t g = 0; g < groups_.size(); ++g) {
    const double lr = lr_ * groups_[g].lr_scale, scale = groups_[g].grad_scale;
    for (size_t i = 0; i < groups_[g].params.size(); ++i) {
      Tensor p = groups_[g].params[i];
      const Tensor grad = p.grad();
      if (!grad.defined()) continue;
      Tensor m = Slot(g, i, 0), v = Slot(g, i, 1);
      DispatchFloat(p.dtype(), "Adam", [&](auto zero) {
        using T = decltype(zero);
        T* w = p.data<T>();
        const T* gr = grad.data<T>();
        T* pm = m.data<T>();
        T* pv = v.data<T>();
        const double step_size = lr / bias1, sqrt_bias2 = std::sqrt(bias2);
        for (int64_t k = 0; k < p.numel(); ++k) {
          const double d = gr[k] * scale + options_.weight_decay * w[k];
          pm[k] = static_cast<T>(options_.beta1 * pm[k] + (1.0 - options_.beta1) * d);
          pv[k] = static_cast<T>(options_.beta2 * pv[k] + (1.0 - options_.beta2) * d * d);
          const double denom = std::sqrt(static_cast<double>(pv[k])) / sqrt_bias2 + options_.eps;
          w[k] = static_cast<T>(w[k] - step_size * pm[k] / denom);
        }
      });
    }
  }
}

StepLr::StepLr(double base_lr, int step_size, double gamma) : base_lr_(base_lr), step_size_(step_size), gamma_(gamma) {
  if (step_size < 1 || !(base_lr > 0.0) || !(gamma > 0.0)) {
    throw InvalidArgument("StepLr: step_size >= 1, base_lr > 0, gamma > 0 required (got " + std::to_string(step_size) + ")");
  }
}

double StepLr::LrAt(int epoch) const { return base_lr_ * std::pow(gamma_, std::max(0, epoch) / step_size_); }

MultiStepLr::MultiStepLr(double base_lr, std::vector<int> milestones, double gamma)
    : base_lr_(base_lr), milestones_(std::move(milestones)), gamma_(gamma) {
  if (!std::is_sorted(milestones_.begin(), milestones_.end()) || !(base_lr > 0.0) || !(gamma > 0.0)) {
    throw InvalidArgument("MultiStepLr: milestones must be increasing, base_lr > 0, gamma > 0");
  }
}

double MultiStepLr::LrAt(int epoch) const {
  int passed = 0;
  for (int m : milestones_) passed += epoch >= m;
  return base_lr_ * std::pow(gamma_, passed);
}

void SaveCheckpoint(const std::string& path, const Module& model, const Optimizer& optimizer, const Metadata& metadata) {
  TensorMap all;
  for (const auto& [k, t] : model.StateDict()) all["model." + k] = t;
  for (const auto& [k, t] : optimizer.StateDict()) all["optimizer." + k] = t;
  WriteSafetensors(path, all, metadata);
}

Metadata LoadCheckpoint(const std::string& path, Module* model, Optimizer* optimizer) {
  SafetensorsContent content = ReadSafetensors(path);
  TensorMap model_state, optim_state;
  for (const auto& [k, t] : content.tensors) {
    if (k.rfind("model.", 0) == 0) model_state[k.substr(6)] = t;
    else if (k.rfind("optimizer.", 0) == 0) optim_state[k.substr(10)] = t;
    else throw FormatError("'" + path + "': checkpoint key \"" + k + "\" is neither model.* nor optimizer.*");
  }
  model->LoadStateDict(model_state);
  optimizer->LoadStateDict(optim_state);
  return content.metadata;
}

}  // namespace stereo::nn
