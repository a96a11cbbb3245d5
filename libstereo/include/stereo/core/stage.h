// Stage: one step of a stereo pipeline.
//
//   cost computation -> aggregation -> optimisation -> refinement
//
// A stage is built from its options struct (see registry.h), declares which StereoFrame fields it
// reads and writes, and transforms a frame in Run(). Subclasses override exactly:
//   name(), kind(), inputs(), outputs(), Run().
// Run() must be const and thread-safe with respect to other stages: scratch buffers that are
// reused across calls are `mutable` members guarded by the stage itself.
#pragma once

#include <string>
#include <string_view>

#include "stereo/core/context.h"
#include "stereo/core/frame.h"

namespace stereo {

enum class StageKind { kCost, kAggregation, kOptimization, kRefinement };
const char* StageKindName(StageKind kind);  // "cost", "aggregation", "optimisation", "refinement"

class Stage {
 public:
  virtual ~Stage() = default;
  // The registry name, e.g. "census".
  virtual std::string_view name() const = 0;
  virtual StageKind kind() const = 0;
  // Fields that must have been produced before this stage runs (kFieldImages is always there).
  virtual FieldSet inputs() const = 0;
  // Fields this stage writes (it may also overwrite its inputs, e.g. a refinement).
  virtual FieldSet outputs() const = 0;
  // Throws stereo::Error subclasses on bad input (sizes, ranges, budgets).
  virtual void Run(const Context& context, StereoFrame* frame) const = 0;
};

}  // namespace stereo
