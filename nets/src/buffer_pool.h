// Process-wide pool of 64-byte aligned buffers keyed by size class.
#pragma once

#include <cstddef>

namespace stereo::nn {

void* PoolAllocate(size_t bytes);
void PoolRelease(void* data, size_t bytes);

}  // namespace stereo::nn
