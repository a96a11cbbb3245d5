// Context: run-wide settings that are not stage options (threads, memory budget, progress).
// Weights files are stage options (e.g. lac_gwcnet(weights=FILE)); see ApplyWeightsOption.
#pragma once

#include <cstddef>
#include <functional>
#include <string>

namespace stereo {

struct Context {
  // Worker threads; -1 = all cores. Results never depend on it (fixed work split, see parallel.h).
  int num_threads = -1;
  // Upper bound on one stage's big buffers (cost volumes, activations) in bytes; 0 = no limit.
  // Stages that would exceed it throw ResourceError stating needed and allowed bytes: classical
  // stages check their volumes up front (CheckMemoryBudget); learned stages also run inside a
  // ScopedMemoryBudget of this size (stereo/base/buffer_allocator.h), which holds every tensor
  // and volume they allocate to it.
  size_t max_memory_bytes = 0;
  // Run registered fused kernels in place of adjacent stages (fusion.h; results are identical,
  // frame->cost is then not kept). false = every stage on its own (the CLI's --no-fuse).
  bool fuse = true;
  // Learned refinements also write StereoFrame::sampling (their neighbour positions). Off by
  // default: the copy is for pictures only and stays out of the normal run.
  bool keep_sampling = false;
  // Optional progress report in [0, 1] for long stages; may be empty. Stages call it from the
  // thread that runs them, never concurrently (ProgressCounter, progress.h, for parallel work).
  std::function<void(double fraction)> progress;
};

// Throws ResourceError if `bytes` exceeds context.max_memory_bytes (when set). `what` names the
// buffer, e.g. "census cost volume 1242x375x128 uint16".
void CheckMemoryBudget(const Context& context, size_t bytes, const std::string& what);

}  // namespace stereo
