// Private to cost_volume.cc: the recycling allocator behind CostVolume buffers (see
// cost_volume.h, "Buffer reuse").
#pragma once

#include <cstddef>

namespace stereo::volume_cache {

// A 64-byte aligned buffer of at least `bytes` (rounded up to 64): a cached one when one fits
// (best fit), else fresh memory with huge-page advice. Sets *capacity to its real size. Returns
// nullptr when out of memory.
unsigned char* Acquire(size_t bytes, size_t* capacity);

// Gives a buffer back: kept for reuse when it is big and the cache has room, else freed.
void Release(unsigned char* data, size_t capacity);

}  // namespace stereo::volume_cache
