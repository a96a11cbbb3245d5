// Private tensor internals shared by the op implementations.
#pragma once

#include <cstddef>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "stereo/nn/tensor.h"

namespace stereo::nn {

// A pooled buffer; returns itself to the pool when the last tensor/view lets go.
struct Storage {
  void* data = nullptr;
  size_t bytes = 0;
  explicit Storage(size_t bytes);
  ~Storage();
  Storage(const Storage&) = delete;
  Storage& operator=(const Storage&) = delete;
};

struct Node;

struct TensorImpl {
  Shape shape;
  DType dtype = DType::kF32;
  std::shared_ptr<Storage> storage;
  int64_t offset = 0;  // in elements
  bool requires_grad = false;
  std::shared_ptr<TensorImpl> grad;  // leaves only
  std::shared_ptr<Node> grad_fn;     // set for recorded op outputs
};

// One recorded op: its inputs (the edges of the tape) and the backward rule.
struct Node {
  const char* op_name = "";
  std::vector<std::shared_ptr<TensorImpl>> inputs;  // entries may be null (undefined input)
  std::function<std::vector<Tensor>(const Tensor&)> backward;
  bool consumed = false;
};

}  // namespace stereo::nn
