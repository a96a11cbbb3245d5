// Fused kernels: one Stage that does the work of several adjacent stages in one pass, so that the
// fields passed between them (a cost volume) are never materialised.
//
// A module registers a kernel under the names of the stages it replaces, in order:
//   FusionRegistry::Global().Add({{"census", "sgm", "wta"}, &MakeFusedCensusSgmWta});
// Pipeline::Run (unless Context::fuse is false) looks for registered runs of adjacent stages and
// asks the kernel's factory for a fused stage; the factory reads the stages' options and returns
// nullptr when it cannot reproduce them exactly (options outside the kernel's range), in which
// case the stages run one by one. Contract of a fused stage: for every frame, the fields the
// replaced stages would leave (except the intermediate fields named in FusedKernel::drops) are
// bit-identical to the staged run's. The Pipeline never fuses when a later stage reads a dropped
// field before another stage writes it.
#pragma once

#include <functional>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "stereo/core/frame.h"
#include "stereo/core/stage.h"

namespace stereo {

struct FusedKernel {
  std::vector<std::string> stages;  // adjacent stage names, in pipeline order, >= 2
  FieldSet drops = kFieldCost;      // fields the staged run leaves but the fused one does not
  // The fused stage for these stages (stages.size() pointers), or nullptr if it does not apply.
  std::function<std::unique_ptr<Stage>(const std::vector<const Stage*>& stages)> make;
};

class FusionRegistry {
 public:
  static FusionRegistry& Global();
  // Adds a kernel; a second kernel for the same stage names replaces the first. Thread-safe.
  void Add(FusedKernel kernel);
  // The kernels, longest run first (a longer fusion is preferred where both apply).
  std::vector<FusedKernel> Kernels() const;

 private:
  mutable std::mutex mutex_;
  std::vector<FusedKernel> kernels_;
};

}  // namespace stereo
