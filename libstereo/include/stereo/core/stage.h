// Stage: one step of a stereo pipeline.
//
//   cost computation -> aggregation -> optimisation -> refinement
//
// A stage is built from its options struct (see registry.h), declares which StereoFrame fields it
// reads and writes, and transforms a frame in Run(). Subclasses override exactly:
//   name(), kind(), inputs(), outputs(), Run().
// A registered stage derives from RegisteredStage<Self, SelfOptions> and states its name, kind and
// help once, in `static constexpr StageRegistration kRegistration`; name(), kind() and
// StageRegistry::Register<Self>() read them (and the options type) from there:
//
//   class BoxStage : public RegisteredStage<BoxStage, BoxOptions> {
//    public:
//     static constexpr StageRegistration kRegistration{"box", StageKind::kAggregation, "mean cost ..."};
//     ...
//   };
//
// Run() must be const and thread-safe: it may not change the stage or any process-wide state
// (settings such as a choice of kernels travel in the options or the Context); scratch buffers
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

// A stage's registry entry: its name in specs, its kind and the one-line help `stereo stages` shows.
struct StageRegistration {
  const char* name;
  StageKind kind;
  const char* help;
};

// Implements name() and kind() from Derived::kRegistration (see the top of this file); Options is
// the struct the registry parses a spec's key=value pairs into (Derived's constructor argument).
template <typename Derived, typename OptionsT>
class RegisteredStage : public Stage {
 public:
  using Options = OptionsT;
  std::string_view name() const final { return Derived::kRegistration.name; }
  StageKind kind() const final { return Derived::kRegistration.kind; }
};

}  // namespace stereo
