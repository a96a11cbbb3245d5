// Private to cbca: the long-arm form of the aggregation (l1 > cbca_planes::kPlanesMaxArm), line
// by line on the pixel-major volume (disparity innermost) with prefix sums in double.
#pragma once

#include <cstdint>
#include <vector>

#include "cbca_arm_pairs.h"
#include "stereo/aggregation/cbca.h"

namespace stereo::aggregation::cbca_internal {

// Everything the long-arm form allocates, kept by a stage between frames (fresh pages cost a
// zeroing fault on first touch, ~16 us per 4 KiB page on the shared build machine).
struct LongArmBuffers {
  std::vector<uint8_t> counts;  // the count volume, grown as needed
  ArmPair horizontal, vertical;
};

// Aggregates the float32 volume in place; right_arms is null when the right image is not used.
// Throws (CheckMemoryBudget) where the count volume does not fit the context's budget.
void AggregateLongArms(const Context& context, const CrossArms& left_arms,
                       const CrossArms* right_arms, const CbcaOptions& options,
                       CostVolume* volume, LongArmBuffers* buffers);

}  // namespace stereo::aggregation::cbca_internal
