// Private to the fused kernels: which 8-bit sweep class runs a problem (directions, adaptive P2,
// 64- or 32-lane form), as a type handed to a generic callback, so a driver is written once for
// all of them: WithSweepType(p, [&](auto tag) { using SweepT = typename decltype(tag)::type; ... }).
#pragma once

#include "sgm_internal.h"
#include "sgm_sweep8.h"
#include "sgm_sweep8_avx512.h"

#ifdef STEREO_SIMD_X86
namespace stereo::aggregation::sgm_internal {

template <typename T>
struct SweepTag {
  using type = T;
};

template <int kDirs, bool kAdaptive, typename F>
void WithSweepWidth(const Problem& p, F&& f) {
#ifdef STEREO_SGM_AVX512
  if (UseSweep8x64(p)) {
    f(SweepTag<Sweep8x64<kDirs, kAdaptive>>{});
    return;
  }
#endif
  f(SweepTag<Sweep8<kDirs, kAdaptive>>{});
}

template <bool kAdaptive, typename F>
void WithSweepDirs(const Problem& p, F&& f) {
  switch (p.dirs.size()) {
    case 2: WithSweepWidth<2, kAdaptive>(p, f); break;
    case 4: WithSweepWidth<4, kAdaptive>(p, f); break;
    default: WithSweepWidth<8, kAdaptive>(p, f); break;
  }
}

template <typename F>
void WithSweepType(const Problem& p, F&& f) {
  if (p.adaptive) {
    WithSweepDirs<true>(p, f);
  } else {
    WithSweepDirs<false>(p, f);
  }
}

}  // namespace stereo::aggregation::sgm_internal
#endif
