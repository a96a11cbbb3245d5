// Reverse-mode autograd: grad mode and the hook that ops use to record themselves.
//
// Every differentiable op computes its output, then calls RecordOp with its inputs and a backward
// rule (a closure mapping the output's gradient to one gradient per input). The rule lives in the
// same file as the op. Nothing is recorded under NoGradGuard or when no input requires grad.
// Backward rules run with grad mode off (no higher-order gradients).
//
// A closure must not capture the op's output Tensor itself (that would form a reference cycle);
// capture output.Detach() instead, which shares the data but not the history.
#pragma once

#include <functional>
#include <vector>

#include "stereo/nn/tensor.h"

namespace stereo::nn {

// True unless a NoGradGuard is alive on this thread.
bool GradEnabled();

// Disables tape recording on this thread for its lifetime (nests).
class NoGradGuard {
 public:
  NoGradGuard();
  ~NoGradGuard();
  NoGradGuard(const NoGradGuard&) = delete;
  NoGradGuard& operator=(const NoGradGuard&) = delete;

 private:
  bool previous_;
};

// True if grad mode is on and any defined input requires grad.
bool AnyRequiresGrad(const std::vector<Tensor>& inputs);

// Gradients for each input, in order; an undefined Tensor means "no gradient" (treated as zero).
// Each defined gradient must have its input's shape and dtype.
using BackwardFn = std::function<std::vector<Tensor>(const Tensor& grad_output)>;

// Attaches `backward` to `output` (which then requires grad) if AnyRequiresGrad(inputs).
// `op_name` appears in error messages raised during the backward sweep.
void RecordOp(const char* op_name, const std::vector<Tensor>& inputs, Tensor* output,
              BackwardFn backward);

// The backward rule RecordOp attached to `output`, or an empty function when none was recorded
// (grad mode off, no input requiring grad, or a leaf). For benchmarks that time one op's rule on
// its own; the rule keeps what it saved alive after `output` is gone.
BackwardFn RecordedBackward(const Tensor& output);

// Gradient checkpointing. Runs `segment(inputs)` without recording its internals and records one
// node that keeps only `inputs`; when the backward sweep reaches it, the segment runs again with
// the tape on and is back-propagated, so its activations are alive only during its own backward
// (a second forward of the segment is the price). Gradients, values and BatchNorm running
// statistics are bit-identical to running the segment directly: the segment must be
// deterministic, and InRecompute() tells ops that the replay must not update state. Parameters
// the segment uses receive their gradients during the replay. Without grad mode it just runs.
using Segment = std::function<Tensor(const std::vector<Tensor>& inputs)>;
Tensor Recompute(const char* name, const Segment& segment, const std::vector<Tensor>& inputs);

// True while a Recompute replay runs on this thread (BatchNorm then leaves its running
// statistics alone: the first run already updated them).
bool InRecompute();

}  // namespace stereo::nn
