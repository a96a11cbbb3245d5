// Process-wide pool of 64-byte aligned buffers keyed by size class.
//
// Footprint rule: the pool never holds more than the high-water mark of live bytes (since the last
// ResetPoolPeaks). A request that
// no cached buffer of its size class can serve first returns cached buffers of other classes to
// the system (largest first) until live + cached + request fits under that mark, so dead
// activations of an inference pass (NoGradGuard) cannot pile up beside the live ones.
#pragma once

#include <cstddef>
#include <cstdint>

#include "stereo/nn/tensor.h"

namespace stereo::nn {

void* PoolAllocate(size_t bytes);
void PoolRelease(void* data, size_t bytes);

// The pool's byte counters and the footprint switch (PoolUsage, GetPoolUsage, ResetPoolPeaks,
// SetPoolFootprintBound) are public, in stereo/nn/tensor.h.

}  // namespace stereo::nn
