#include "stereo/core/fusion.h"

#include <algorithm>

#include "stereo/base/error.h"

namespace stereo {

FusionRegistry& FusionRegistry::Global() {
  static FusionRegistry registry;
  return registry;
}

void FusionRegistry::Add(FusedKernel kernel) {
  if (kernel.stages.size() < 2 || !kernel.make) {
    throw InvalidArgument("fused kernel: needs at least two stage names and a factory");
  }
  std::lock_guard<std::mutex> lock(mutex_);
  for (FusedKernel& k : kernels_) {
    if (k.stages == kernel.stages) {
      k = std::move(kernel);
      return;
    }
  }
  kernels_.push_back(std::move(kernel));
  std::stable_sort(kernels_.begin(), kernels_.end(), [](const FusedKernel& a, const FusedKernel& b) {
    return a.stages.size() > b.stages.size();
  });
}

std::vector<FusedKernel> FusionRegistry::Kernels() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return kernels_;
}

}  // namespace stereo
