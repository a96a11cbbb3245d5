// Modules: named parameters, buffers and children with PyTorch-compatible dotted names.
//
// A subclass registers its pieces in the constructor, in the order PyTorch would:
//   class Block : public Module {
//    public:
//     explicit Block(Rng* rng) {
//       conv_ = RegisterModule("conv", std::make_shared<layers::Conv2d>(Conv2dOptions{...}, rng));
//       bn_ = RegisterModule("bn", std::make_shared<layers::BatchNorm2d>(BatchNormOptions{...}));
//     }
//     Tensor Forward(const Tensor& x) override { return Relu(bn_->Forward(conv_->Forward(x))); }
//   };
// gives the keys "conv.weight", "bn.weight", "bn.running_mean", ... Sequential names its children
// "0", "1", ... Parameter tensors are created once; loading a state dict copies values into them,
// so handles held by an optimiser stay valid.
#pragma once

#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "stereo/nn/safetensors.h"
#include "stereo/nn/tensor.h"

namespace stereo::nn {

using NamedTensors = std::vector<std::pair<std::string, Tensor>>;

struct LoadStateDictOptions {
  std::string strip_prefix;  // removed from every key that has it, e.g. "module." (DataParallel)
  bool strict = true;        // throw if any key is missing or unexpected (wrong shapes always throw)
};

// What LoadStateDict found; with strict = false it is returned instead of thrown.
struct LoadStateDictReport {
  std::vector<std::string> missing;      // in the module, not in the file
  std::vector<std::string> unexpected;   // in the file, not in the module
  std::vector<std::string> mismatched;   // "key: file [..] F32 vs module [..] F32"
  int64_t loaded = 0;
  bool ok() const { return missing.empty() && unexpected.empty() && mismatched.empty(); }
  std::string ToString() const;  // every problem by name
};

class Module {
 public:
  virtual ~Module() = default;

  // Single-input forward; modules with other signatures add their own methods and keep this
  // default, which throws InvalidArgument.
  virtual Tensor Forward(const Tensor& x);
  // Forward on an input the caller gives up: elementwise layers (BatchNorm in eval mode, ReLU)
  // may then write over it in NoGrad inference (see Relu(Tensor&&)), and the input is released
  // as soon as this returns. Same values as Forward. Default: Forward(x).
  virtual Tensor ForwardConsuming(Tensor x) { return Forward(x); }

  void Train(bool training = true);  // recursive
  void Eval() { Train(false); }
  bool training() const { return training_; }

  // Dotted names in registration order (own entries first, then children depth-first).
  NamedTensors NamedParameters() const;
  NamedTensors NamedBuffers() const;
  std::vector<Tensor> Parameters() const;
  // Parameters and buffers together, as PyTorch's state_dict().
  NamedTensors StateDict() const;
  TensorMap StateDictMap() const;
  int64_t NumParameters() const;
  void ZeroGrad();

  // Copies matching entries into the module's tensors (F32/F64 values convert; I64 only from
  // I64). Throws InvalidArgument listing every missing, unexpected and wrong-shaped key when the
  // load is not clean (wrong shapes always; missing/unexpected when options.strict).
  LoadStateDictReport LoadStateDict(const TensorMap& state, const LoadStateDictOptions& options = {});
  void SaveSafetensors(const std::string& path, const Metadata& metadata = {}) const;
  LoadStateDictReport LoadSafetensors(const std::string& path, const LoadStateDictOptions& options = {});

  // Child by name (nullptr if absent).
  std::shared_ptr<Module> Child(const std::string& name) const;
  const std::vector<std::pair<std::string, std::shared_ptr<Module>>>& children() const { return children_; }

 protected:
  // Registers a trainable tensor (set_requires_grad(true) is applied) and returns it.
  Tensor RegisterParameter(const std::string& name, Tensor value);
  Tensor RegisterBuffer(const std::string& name, Tensor value);
  template <typename M>
  std::shared_ptr<M> RegisterModule(const std::string& name, std::shared_ptr<M> module) {
    AddChild(name, module);
    return module;
  }

 private:
  void AddChild(const std::string& name, std::shared_ptr<Module> module);
  void CheckNewName(const std::string& name) const;
  void Collect(const std::string& prefix, bool parameters, bool buffers, NamedTensors* out) const;

  NamedTensors parameters_;
  NamedTensors buffers_;
  std::vector<std::pair<std::string, std::shared_ptr<Module>>> children_;
  bool training_ = true;
};

// Children named "0", "1", ...; Forward applies them in order.
class Sequential : public Module {
 public:
  Sequential() = default;
  template <typename M>
  std::shared_ptr<M> Add(std::shared_ptr<M> module) {
    return RegisterModule(std::to_string(children().size()), std::move(module));
  }
  Tensor Forward(const Tensor& x) override;
  // Hands each child's output over to the next child.
  Tensor ForwardConsuming(Tensor x) override;
  size_t size() const { return children().size(); }
};

}  // namespace stereo::nn
