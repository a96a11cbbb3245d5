// A 64-bit FNV-1a digest of a volume's bytes, for golden tests that pin the exact floats a stage
// produced before its kernels were rewritten (and that every SIMD path must reproduce).
#pragma once

#include <cstddef>
#include <cstdint>

#include "stereo/core/cost_volume.h"

namespace stereo::aggregation::testing {

inline uint64_t VolumeDigest(const CostVolume& volume) {
  const unsigned char* p = static_cast<const unsigned char*>(volume.raw());
  uint64_t hash = 14695981039346656037ull;
  for (size_t i = 0; i < volume.size_bytes(); ++i) {
    hash ^= p[i];
    hash *= 1099511628211ull;
  }
  return hash;
}

}  // namespace stereo::aggregation::testing
