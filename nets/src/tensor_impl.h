// Private tensor internals shared by the op implementations.
#pragma once

#include <atomic>
#include <cstddef>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "stereo/nn/tensor.h"

namespace stereo::nn {

// A buffer of the toolkit's recycling allocator (stereo/base/buffer_allocator.h); goes back to it
// when the last tensor/view lets go. Throws ResourceError beyond an open ScopedMemoryBudget and
// std::bad_alloc when the system has no memory left.
struct Storage {
  void* data = nullptr;
  size_t bytes = 0;     // requested
  size_t capacity = 0;  // handed out by the allocator
  explicit Storage(size_t bytes);
  ~Storage();
  Storage(const Storage&) = delete;
  Storage& operator=(const Storage&) = delete;
};

struct Node;

struct TensorImpl {
  Shape shape;
  DType dtype = DType::kF32;
  std::shared_ptr<Storage> storage;  // null while `expanded` (see below)
  int64_t offset = 0;  // in elements
  // A broadcast view made by Tensor::Expand holds no buffer of its own: its elements are those of
  // `expand_source` (a plain tensor whose shape, right-aligned, has 1 wherever `shape` repeats
  // it). Broadcasting ops read the source directly (ExpandSource); any other access materialises
  // the full buffer once (MaterializeExpanded), after which the impl is a plain tensor. Guarded by
  // a global mutex, so concurrent first reads are safe.
  std::atomic<bool> expanded{false};
  std::shared_ptr<TensorImpl> expand_source;
  bool requires_grad = false;
  std::shared_ptr<TensorImpl> grad;  // leaves only
  std::shared_ptr<Node> grad_fn;     // set for recorded op outputs
};

// One input of a recorded op as the backward sweep needs it: where its gradient goes (the node of
// the op that produced it, or a leaf that accumulates .grad) and its shape and dtype for checks.
// An edge holds no reference to an intermediate tensor's data: an activation stays alive between
// forward and backward only if a backward rule saved it (or the caller still holds it).
struct Edge {
  std::shared_ptr<Node> producer;    // set for the output of a recorded op
  std::shared_ptr<TensorImpl> leaf;  // set for a leaf that requires grad
  Shape shape;
  DType dtype = DType::kF32;
  bool needs_grad() const { return producer != nullptr || leaf != nullptr; }
};

// One recorded op: its inputs (the edges of the tape) and the backward rule.
struct Node {
  const char* op_name = "";
  std::vector<Edge> inputs;  // an edge that needs no gradient: undefined input or no grad required
  std::function<std::vector<Tensor>(const Tensor&)> backward;
  bool consumed = false;
};

// The compact source of an unmaterialised broadcast view, or null for a plain tensor.
std::shared_ptr<TensorImpl> ExpandSource(const TensorImpl& impl);
// Gives an unmaterialised broadcast view its own full buffer (no-op for a plain tensor).
void MaterializeExpanded(TensorImpl* impl);
// Writes the elements of `impl` (plain or broadcast view) contiguously to dst, without
// materialising a broadcast view.
void CopyElementsTo(const TensorImpl& impl, void* dst);

}  // namespace stereo::nn
