// Private helpers shared by the aggregation stages: typed dispatch and "computable" tests.
#pragma once

#include <cfloat>
#include <cstdint>

#include "stereo/core/cost_volume.h"

namespace stereo::aggregation::internal {

// Calls f(T{}) with T the element type of `volume`.
template <typename F>
void DispatchType(const CostVolume& volume, F&& f) {
  switch (volume.type()) {
    case CostType::kU8: f(uint8_t{}); break;
    case CostType::kU16: f(uint16_t{}); break;
    case CostType::kF32: f(float{}); break;
  }
}

// True when `v` is a real cost: not the volume's worst value and (for floats) finite.
template <typename T>
inline bool Computable(T v, T worst) {
  if constexpr (sizeof(T) == 4) {
    return v != worst && v < FLT_MAX && v > -FLT_MAX;  // NaN fails both comparisons
  } else {
    return v != worst;
  }
}

}  // namespace stereo::aggregation::internal
