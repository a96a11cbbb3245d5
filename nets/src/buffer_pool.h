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

namespace stereo::nn {

void* PoolAllocate(size_t bytes);
void PoolRelease(void* data, size_t bytes);

// Byte counters of the pool (size-class bytes), for benchmarks and tests.
struct PoolUsage {
  int64_t live_bytes = 0;        // handed out, not yet released
  int64_t cached_bytes = 0;      // held for reuse
  int64_t peak_live_bytes = 0;   // max of live_bytes since the last ResetPoolPeaks
  int64_t peak_total_bytes = 0;  // max of live_bytes + cached_bytes since the last ResetPoolPeaks
};
PoolUsage GetPoolUsage();
// Restarts both peaks, and the live high-water mark of the footprint rule, at the current values.
void ResetPoolPeaks();
// true (default): the footprint rule above. false: cache every released buffer up to 1 GiB (the
// earlier behaviour; kept so bench-nn --memory can show both).
void SetPoolFootprintBound(bool on);

}  // namespace stereo::nn
