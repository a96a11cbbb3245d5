// The tape and the reverse sweep.
#include "stereo/nn/autograd.h"

#include <unordered_map>
#include <unordered_set>

#include "op_util.h"
#include "tensor_impl.h"

namespace stereo::nn {
namespace {
thread_local bool g_grad_enabled = true;

// out += g, elementwise (same shape and dtype), without recording.
void Accumulate(Tensor* out, const Tensor& g) {
  detail::DispatchFloat(g.dtype(), "Backward", [&](auto zero) {
    using T = decltype(zero);
    T* o = out->data<T>();
    const T* s = g.data<T>();
    const int n = detail::ToInt(g.numel(), "Backward");
    ParallelFor(0, n, detail::kElementwiseGrain, [&](int b, int e) {
      for (int i = b; i < e; ++i) o[i] += s[i];
    });
  });
}

Tensor Copy(const Tensor& g) {
  Tensor c = Tensor::Empty(g.shape(), g.dtype());
  c.CopyFrom(g);
  return c;
}
}  // namespace

bool GradEnabled() { return g_grad_enabled; }

NoGradGuard::NoGradGuard() : previous_(g_grad_enabled) { g_grad_enabled = false; }
NoGradGuard::~NoGradGuard() { g_grad_enabled = previous_; }

bool AnyRequiresGrad(const std::vector<Tensor>& inputs) {
  if (!g_grad_enabled) return false;
  for (const Tensor& t : inputs) {
    if (t.defined() && t.requires_grad()) return true;
  }
  return false;
}

void RecordOp(const char* op_name, const std::vector<Tensor>& inputs, Tensor* output,
              BackwardFn backward) {
  if (!AnyRequiresGrad(inputs)) return;
  auto node = std::make_shared<Node>();
  node->op_name = op_name;
  for (const Tensor& t : inputs) {
    node->inputs.push_back(t.defined() && t.requires_grad() ? t.impl() : nullptr);
  }
  node->backward = std::move(backward);
  // A view op returns a fresh impl, so attaching history never touches the input's impl.
  output->impl()->grad_fn = std::move(node);
  output->impl()->requires_grad = true;
}

BackwardFn RecordedBackward(const Tensor& output) {
  if (!output.defined() || output.impl()->grad_fn == nullptr) return {};
  return output.impl()->grad_fn->backward;
}

void Tensor::Backward() const {
  if (!defined()) throw InvalidArgument("Backward: undefined tensor");
  if (!requires_grad()) {
    throw InvalidArgument("Backward: tensor of shape " + ShapeString(shape()) +
                          " does not require grad (no input was marked set_requires_grad(true), "
                          "or it was computed under NoGradGuard)");
  }
  if (numel() != 1) {
    throw InvalidArgument("Backward: expected a one-element (scalar) tensor, got shape " +
                          ShapeString(shape()));
  }
  // Topological order by iterative DFS (post-order), then a reverse sweep.
  std::vector<TensorImpl*> order;
  std::unordered_set<TensorImpl*> visited;
  std::vector<std::pair<TensorImpl*, size_t>> stack{{impl_.get(), 0}};
  visited.insert(impl_.get());
  while (!stack.empty()) {
    auto& [impl, next] = stack.back();
    Node* node = impl->grad_fn.get();
    if (node != nullptr && next < node->inputs.size()) {
      TensorImpl* child = node->inputs[next++].get();
      if (child != nullptr && visited.insert(child).second) stack.push_back({child, 0});
      continue;
    }
    order.push_back(impl);
    stack.pop_back();
  }
  std::unordered_map<TensorImpl*, Tensor> pending;
  std::unordered_set<TensorImpl*> owned;  // pending gradients that are private copies
  pending[impl_.get()] = Tensor::Ones(shape(), dtype());
  NoGradGuard no_grad;  // backward rules are not themselves recorded
  for (auto it = order.rbegin(); it != order.rend(); ++it) {
    TensorImpl* impl = *it;
    auto found = pending.find(impl);
    if (found == pending.end()) continue;
    Tensor g = found->second;
    pending.erase(found);
    Node* node = impl->grad_fn.get();
    if (node == nullptr) {
      if (!impl->requires_grad) continue;
      if (impl->grad == nullptr) {
        impl->grad = Copy(g).impl();
      } else {
        Tensor existing(impl->grad);
        Accumulate(&existing, g);
      }
      continue;
    }
    if (node->consumed) {
      throw InvalidArgument(std::string("Backward: the graph through '") + node->op_name +
                            "' was already consumed by an earlier Backward; recompute the forward pass");
    }
    std::vector<Tensor> grads = node->backward(g);
    node->consumed = true;
    node->backward = nullptr;  // frees the saved tensors now
    if (grads.size() != node->inputs.size()) {
      throw InvalidArgument(std::string("Backward: '") + node->op_name + "' returned " +
                            std::to_string(grads.size()) + " gradients for " +
                            std::to_string(node->inputs.size()) + " inputs");
    }
    for (size_t i = 0; i < grads.size(); ++i) {
      TensorImpl* input = node->inputs[i].get();
      if (input == nullptr || !grads[i].defined()) continue;
      if (grads[i].shape() != input->shape || grads[i].dtype() != input->dtype) {
        throw InvalidArgument(std::string("Backward: '") + node->op_name + "' gradient " +
                              std::to_string(i) + " has shape " + ShapeString(grads[i].shape()) +
                              ", input has " + ShapeString(input->shape));
      }
      auto slot = pending.find(input);
      if (slot == pending.end()) {
        pending.emplace(input, grads[i]);
      } else {
        // Never accumulate into a buffer that a backward rule may alias (a view of its
        // incoming gradient, a saved tensor): the first accumulation makes a private copy.
        if (owned.insert(input).second) slot->second = Copy(slot->second);
        Accumulate(&slot->second, grads[i]);
      }
    }
  }
}

}  // namespace stereo::nn
