// Private to cbca's long-arm form (cbca_long_arms.cc): CellSteps, which routes each per-cell step
// of its prefix-sum line stages to the AVX-512 or AVX2 form (cbca_line.h) chosen at run time, or
// to the scalar form. All forms do the same double operations per disparity, so the same bits.
#pragma once

#include <cstdint>

#include "cbca_line.h"

namespace stereo::aggregation::cbca_internal {

// The per-cell steps through the SIMD forms where the line's scratch holds them (same bits).
struct CellSteps {
  const LineKernels* simd = nullptr;  // null: the scalar forms (cbca_line.h)

  void Values(const float* c, const double* prev, double* next, int nd) const {
    if (simd != nullptr) simd->add_values(c, prev, next, nd);
    else AddValuesFrom(0, c, prev, next, nd);
  }
  template <typename CountT>
  void Sums(const float* c, const CountT* n, const double* prev, double* next, int nd) const {
    if (simd == nullptr) AddSumsFrom(0, c, n, prev, next, nd);
    else if constexpr (sizeof(CountT) == 1) simd->add_sums_u8(c, n, prev, next, nd);
    else simd->add_sums_u16(c, n, prev, next, nd);
  }
  void Offsets(int i, int lo0, int hi0, const int16_t* far_lo, const int16_t* far_hi, int nd,
               int ring_mask, int32_t* off_lo, int32_t* off_hi) const {
    if (simd != nullptr) simd->segment_offsets(i, lo0, hi0, far_lo, far_hi, nd, ring_mask, off_lo, off_hi);
    else SegmentOffsetsFrom(0, i, lo0, hi0, far_lo, far_hi, nd, ring_mask, off_lo, off_hi);
  }
  template <typename CountT>
  void StoreSegmentSums(const double* ring, const int32_t* off_lo, const int32_t* off_hi, int nd,
                        float* c, CountT* n) const {
    if (simd == nullptr) StoreSumsFrom(0, ring, off_lo, off_hi, nd, c, n);
    else if constexpr (sizeof(CountT) == 1) simd->store_sums_u8(ring, off_lo, off_hi, nd, c, n);
    else simd->store_sums_u16(ring, off_lo, off_hi, nd, c, n);
  }
  void StoreSegmentMeans(const double* ring, const int32_t* off_lo, const int32_t* off_hi, int nd,
                         float empty, float* c) const {
    if (simd != nullptr) simd->store_means(ring, off_lo, off_hi, nd, empty, c);
    else StoreMeansFrom(0, ring, off_lo, off_hi, nd, empty, c);
  }
};

}  // namespace stereo::aggregation::cbca_internal
