// The tape and the reverse sweep.
#include "stereo/nn/autograd.h"

#include <unordered_map>
#include <unordered_set>

#include "op_util.h"
#include "tensor_impl.h"

namespace stereo::nn {
namespace {
thread_local bool g_grad_enabled = true;
thread_local int g_recompute_depth = 0;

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

namespace {
Edge EdgeTo(const Tensor& t) {
  Edge e;
  if (!t.defined() || !t.requires_grad()) return e;
  if (t.impl()->grad_fn != nullptr) e.producer = t.impl()->grad_fn;
  else e.leaf = t.impl();
  e.shape = t.shape();
  e.dtype = t.dtype();
  return e;
}

void AttachNode(const char* op_name, const std::vector<Tensor>& inputs, Tensor* output, BackwardFn backward) {
  auto node = std::make_shared<Node>();
  node->op_name = op_name;
  for (const Tensor& t : inputs) node->inputs.push_back(EdgeTo(t));
  node->backward = std::move(backward);
  // A view op returns a fresh impl, so attaching history never touches the input's impl.
  output->impl()->grad_fn = std::move(node);
  output->impl()->requires_grad = true;
}

// The reverse sweep from `root` with incoming gradient `seed` (root's shape and dtype).
void RunBackward(const std::shared_ptr<TensorImpl>& root, const Tensor& seed) {
  NoGradGuard no_grad;  // backward rules are not themselves recorded
  // Leaf gradients are summed in arrival order, then added to .grad once the sweep ends.
  std::vector<std::pair<TensorImpl*, Tensor>> leaf_sums;
  std::unordered_map<TensorImpl*, size_t> leaf_slot;
  std::unordered_set<TensorImpl*> leaf_owned;
  auto to_leaf = [&](const std::shared_ptr<TensorImpl>& leaf, const Tensor& g) {
    auto [it, fresh] = leaf_slot.emplace(leaf.get(), leaf_sums.size());
    if (fresh) {
      leaf_sums.emplace_back(leaf.get(), g);
    } else {
      Tensor& sum = leaf_sums[it->second].second;
      if (leaf_owned.insert(leaf.get()).second) sum = Copy(sum);
      Accumulate(&sum, g);
    }
  };
  if (root->grad_fn == nullptr) {
    to_leaf(root, seed);
  } else {
    // Topological order of the nodes by iterative DFS (post-order), then a reverse sweep.
    std::vector<Node*> order;
    std::unordered_set<Node*> visited;
    std::vector<std::pair<Node*, size_t>> stack{{root->grad_fn.get(), 0}};
    visited.insert(root->grad_fn.get());
    while (!stack.empty()) {
      auto& [node, next] = stack.back();
      if (next < node->inputs.size()) {
        Node* child = node->inputs[next++].producer.get();
        if (child != nullptr && visited.insert(child).second) stack.push_back({child, 0});
        continue;
      }
      order.push_back(node);
      stack.pop_back();
    }
    std::unordered_map<Node*, Tensor> pending;
    std::unordered_set<Node*> owned;  // pending gradients that are private copies
    pending[root->grad_fn.get()] = seed;
    for (auto it = order.rbegin(); it != order.rend(); ++it) {
      Node* node = *it;
      auto found = pending.find(node);
      if (found == pending.end()) continue;
      Tensor g = found->second;
      pending.erase(found);
      if (node->consumed) {
        throw InvalidArgument(std::string("Backward: the graph through '") + node->op_name +
                              "' was already consumed by an earlier Backward; recompute the forward pass");
      }
      std::vector<Tensor> grads = node->backward(g);
      g = Tensor();
      node->consumed = true;
      node->backward = nullptr;  // frees the saved tensors now
      if (grads.size() != node->inputs.size()) {
        throw InvalidArgument(std::string("Backward: '") + node->op_name + "' returned " +
                              std::to_string(grads.size()) + " gradients for " +
                              std::to_string(node->inputs.size()) + " inputs");
      }
      for (size_t i = 0; i < grads.size(); ++i) {
        const Edge& input = node->inputs[i];
        if (!input.needs_grad() || !grads[i].defined()) continue;
        if (grads[i].shape() != input.shape || grads[i].dtype() != input.dtype) {
          throw InvalidArgument(std::string("Backward: '") + node->op_name + "' gradient " +
                                std::to_string(i) + " has shape " + ShapeString(grads[i].shape()) +
                                ", input has " + ShapeString(input.shape));
        }
        if (input.leaf != nullptr) {
          to_leaf(input.leaf, grads[i]);
          continue;
        }
        Node* producer = input.producer.get();
        auto slot = pending.find(producer);
        if (slot == pending.end()) {
          pending.emplace(producer, grads[i]);
        } else {
          // Never accumulate into a buffer that a backward rule may alias (a view of its
          // incoming gradient, a saved tensor): the first accumulation makes a private copy.
          if (owned.insert(producer).second) slot->second = Copy(slot->second);
          Accumulate(&slot->second, grads[i]);
        }
      }
    }
  }
  for (auto& [leaf, g] : leaf_sums) {
    if (leaf->grad == nullptr) {
      leaf->grad = leaf_owned.count(leaf) ? g.impl() : Copy(g).impl();
    } else {
      Tensor existing(leaf->grad);
      Accumulate(&existing, g);
    }
    g = Tensor();  // one sum and one copy alive at a time
  }
}
}  // namespace

void RecordOp(const char* op_name, const std::vector<Tensor>& inputs, Tensor* output,
              BackwardFn backward) {
  if (!AnyRequiresGrad(inputs)) return;
  AttachNode(op_name, inputs, output, std::move(backward));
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
  RunBackward(impl_, Tensor::Ones(shape(), dtype()));
}

bool InRecompute() { return g_recompute_depth > 0; }

Tensor Recompute(const char* name, const Segment& segment, const std::vector<Tensor>& inputs) {
  if (!GradEnabled()) return segment(inputs);
  Tensor out;
  {
    NoGradGuard no_grad;
    out = segment(inputs);
  }
  std::vector<Tensor> saved;
  for (const Tensor& t : inputs) saved.push_back(t.defined() ? t.Detach() : Tensor());
  std::vector<bool> wants_grad;
  for (const Tensor& t : inputs) wants_grad.push_back(t.defined() && t.requires_grad());
  // The node is recorded even when no input requires grad: the segment's parameters may.
  BackwardFn replay_backward = [segment, saved, wants_grad, name](const Tensor& g) {
    std::vector<Tensor> replay;
    for (size_t i = 0; i < saved.size(); ++i) {
      Tensor t = saved[i].defined() ? saved[i].Detach() : Tensor();
      if (wants_grad[i]) t.set_requires_grad(true);
      replay.push_back(t);
    }
    Tensor again;
    {
      const bool previous = g_grad_enabled;
      g_grad_enabled = true;  // the sweep runs rules with grad mode off; the replay records
      ++g_recompute_depth;
      try {
        again = segment(replay);
      } catch (...) {
        --g_recompute_depth;
        g_grad_enabled = previous;
        throw;
      }
      --g_recompute_depth;
      g_grad_enabled = previous;
    }
    if (again.shape() != g.shape()) {
      throw InvalidArgument(std::string("Backward: the replay of '") + name + "' returned " +
                            ShapeString(again.shape()) + ", the first run " + ShapeString(g.shape()));
    }
    if (again.requires_grad()) RunBackward(again.impl(), g);
    std::vector<Tensor> grads;
    for (size_t i = 0; i < replay.size(); ++i) grads.push_back(wants_grad[i] ? replay[i].grad() : Tensor());
    return grads;
  };
  Tensor result = out.Detach();
  AttachNode(name, inputs, &result, std::move(replay_backward));
  return result;
}

}  // namespace stereo::nn
