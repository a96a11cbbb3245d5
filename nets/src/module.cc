#include "stereo/nn/module.h"

#include <set>

#include "stereo/base/error.h"
#include "stereo/nn/autograd.h"

namespace stereo::nn {

std::string LoadStateDictReport::ToString() const {
  std::string s;
  auto list = [&s](const char* what, const std::vector<std::string>& keys) {
    if (keys.empty()) return;
    s += std::string(s.empty() ? "" : "; ") + what + " (" + std::to_string(keys.size()) + "): ";
    for (size_t i = 0; i < keys.size(); ++i) s += (i ? ", " : "") + keys[i];
  };
  list("missing keys", missing);
  list("unexpected keys", unexpected);
  list("shape/dtype mismatches", mismatched);
  return s.empty() ? "ok" : s;
}

Tensor Module::Forward(const Tensor&) {
  throw InvalidArgument("Module::Forward: this module has no single-input forward");
}

void Module::Train(bool training) {
  training_ = training;
  for (auto& [name, child] : children_) child->Train(training);
}

void Module::CheckNewName(const std::string& name) const {
  if (name.empty() || name.find('.') != std::string::npos) {
    throw InvalidArgument("Module: invalid name \"" + name + "\" (non-empty, no dots)");
  }
  for (const auto& [n, t] : parameters_) if (n == name) throw InvalidArgument("Module: duplicate name \"" + name + "\"");
  for (const auto& [n, t] : buffers_) if (n == name) throw InvalidArgument("Module: duplicate name \"" + name + "\"");
  for (const auto& [n, m] : children_) if (n == name) throw InvalidArgument("Module: duplicate name \"" + name + "\"");
}

Tensor Module::RegisterParameter(const std::string& name, Tensor value) {
  CheckNewName(name);
  value.set_requires_grad(true);
  parameters_.emplace_back(name, value);
  return value;
}

Tensor Module::RegisterBuffer(const std::string& name, Tensor value) {
  CheckNewName(name);
  buffers_.emplace_back(name, value);
  return value;
}

void Module::AddChild(const std::string& name, std::shared_ptr<Module> module) {
  CheckNewName(name);
  if (!module) throw InvalidArgument("Module: null child \"" + name + "\"");
  children_.emplace_back(name, std::move(module));
}

std::shared_ptr<Module> Module::Child(const std::string& name) const {
  for (const auto& [n, m] : children_) if (n == name) return m;
  return nullptr;
}

void Module::Collect(const std::string& prefix, bool parameters, bool buffers, NamedTensors* out) const {
  // PyTorch's state_dict order: own parameters, own buffers, then each child.
  if (parameters) for (const auto& [n, t] : parameters_) out->emplace_back(prefix + n, t);
  if (buffers) for (const auto& [n, t] : buffers_) out->emplace_back(prefix + n, t);
  for (const auto& [n, child] : children_) child->Collect(prefix + n + ".", parameters, buffers, out);
}

NamedTensors Module::NamedParameters() const {
  NamedTensors out;
  Collect("", true, false, &out);
  return out;
}

NamedTensors Module::NamedBuffers() const {
  NamedTensors out;
  Collect("", false, true, &out);
  return out;
}

NamedTensors Module::StateDict() const {
  NamedTensors out;
  Collect("", true, true, &out);
  return out;
}

TensorMap Module::StateDictMap() const {
  TensorMap m;
  for (auto& [n, t] : StateDict()) m[n] = t;
  return m;
}

std::vector<Tensor> Module::Parameters() const {
  std::vector<Tensor> out;
  for (auto& [n, t] : NamedParameters()) out.push_back(t);
  return out;
}

int64_t Module::NumParameters() const {
  int64_t n = 0;
  for (auto& [name, t] : NamedParameters()) n += t.numel();
  return n;
}

void Module::ZeroGrad() {
  for (auto& [name, t] : NamedParameters()) {
    Tensor handle = t;
    handle.ZeroGrad();
  }
}

LoadStateDictReport Module::LoadStateDict(const TensorMap& raw_state, const LoadStateDictOptions& options) {
  TensorMap state;
  for (const auto& [key, t] : raw_state) {
    const bool strip = !options.strip_prefix.empty() && key.compare(0, options.strip_prefix.size(), options.strip_prefix) == 0;
    state[strip ? key.substr(options.strip_prefix.size()) : key] = t;
  }
  LoadStateDictReport report;
  std::set<std::string> known;
  std::vector<std::pair<Tensor, Tensor>> copies;  // (destination, source), applied only if clean
  for (auto& [name, dst] : StateDict()) {
    known.insert(name);
    auto it = state.find(name);
    if (it == state.end()) {
      report.missing.push_back(name);
      continue;
    }
    const Tensor& src = it->second;
    const bool dtype_ok = (src.dtype() == DType::kI64) == (dst.dtype() == DType::kI64);
    if (src.shape() != dst.shape() || !dtype_ok) {
      report.mismatched.push_back(name + ": file " + ShapeString(src.shape()) + " " + DTypeName(src.dtype()) +
                                  " vs module " + ShapeString(dst.shape()) + " " + DTypeName(dst.dtype()));
      continue;
    }
    copies.emplace_back(dst, src);
  }
  for (const auto& [key, t] : state) {
    if (!known.count(key)) report.unexpected.push_back(key);
  }
  if (!report.mismatched.empty() || (options.strict && !report.ok())) {
    throw InvalidArgument("LoadStateDict: " + report.ToString());
  }
  NoGradGuard no_grad;
  for (auto& [dst, src] : copies) {
    Tensor d = dst;
    d.CopyFrom(src);
    report.loaded++;
  }
  return report;
}

void Module::SaveSafetensors(const std::string& path, const Metadata& metadata) const {
  WriteSafetensors(path, StateDictMap(), metadata);
}

LoadStateDictReport Module::LoadSafetensors(const std::string& path, const LoadStateDictOptions& options) {
  return LoadStateDict(ReadSafetensors(path).tensors, options);
}

Tensor Sequential::Forward(const Tensor& x) { return ForwardConsuming(x); }

Tensor Sequential::ForwardConsuming(Tensor x) {
  for (const auto& [name, child] : children()) x = child->ForwardConsuming(std::move(x));
  return x;
}

}  // namespace stereo::nn
