// Private to cbca_long_arms.cc: the per-cell steps of its prefix-sum line stages in AVX-512
// and AVX2 form, chosen at run time (stereo/core/simd.h). Each does the same double operations per
// disparity as the scalar forms below (adds, differences and quotients of the
// same values, rounded the same way), only eight or sixteen disparities per instruction, so the
// results are the same bits.
#pragma once

#include <algorithm>
#include <cfloat>
#include <cstdint>

namespace stereo::aggregation::cbca_internal {

// The scalar forms of the steps below for disparities [k, nd): the whole step where there is no
// vector form, else the tail the vectors leave.
inline void AddValuesFrom(int k, const float* c, const double* prev, double* next, int nd) {
  for (; k < nd; ++k) {
    const float v = c[k];
    const bool ok = v < FLT_MAX && v > -FLT_MAX;  // NaN too is not computable
    next[2 * k] = prev[2 * k] + (ok ? static_cast<double>(v) : 0.0);
    next[2 * k + 1] = prev[2 * k + 1] + (ok ? 1.0 : 0.0);
  }
}
template <typename CountT>
inline void AddSumsFrom(int k, const float* c, const CountT* n, const double* prev, double* next,
                        int nd) {
  for (; k < nd; ++k) {
    next[2 * k] = prev[2 * k] + static_cast<double>(c[k]);
    next[2 * k + 1] = prev[2 * k + 1] + static_cast<double>(n[k]);
  }
}
inline void SegmentOffsetsFrom(int k, int i, int lo0, int hi0, const int16_t* far_lo,
                               const int16_t* far_hi, int nd, int ring_mask, int32_t* off_lo,
                               int32_t* off_hi) {
  const int row = 2 * nd;
  for (; k < nd; ++k) {
    const int lo = std::min<int>(lo0, far_lo[k]), hi = std::min<int>(hi0, far_hi[k]);
    off_lo[k] = ((i - lo) & ring_mask) * row + 2 * k;
    off_hi[k] = ((i + hi + 1) & ring_mask) * row + 2 * k;
  }
}
template <typename CountT>
inline void StoreSumsFrom(int k, const double* ring, const int32_t* off_lo, const int32_t* off_hi,
                          int nd, float* c, CountT* n) {
  for (; k < nd; ++k) {
    c[k] = static_cast<float>(ring[off_hi[k]] - ring[off_lo[k]]);
    n[k] = static_cast<CountT>(ring[off_hi[k] + 1] - ring[off_lo[k] + 1]);
  }
}
inline void StoreMeansFrom(int k, const double* ring, const int32_t* off_lo, const int32_t* off_hi,
                           int nd, float empty, float* c) {
  for (; k < nd; ++k) {
    const double sum = ring[off_hi[k]] - ring[off_lo[k]];
    const double count = ring[off_hi[k] + 1] - ring[off_lo[k] + 1];
    c[k] = count > 0.0 ? static_cast<float>(sum / count) : empty;
  }
}

struct LineKernels {
  // Prefix entry `next` = `prev` + cell c: (value, 1) where computable, else (+0, +0).
  void (*add_values)(const float* c, const double* prev, double* next, int nd);
  // Prefix entry `next` = `prev` + (stage-1 sum, count) per disparity.
  void (*add_sums_u8)(const float* c, const uint8_t* n, const double* prev, double* next, int nd);
  void (*add_sums_u16)(const float* c, const uint16_t* n, const double* prev, double* next, int nd);
  // Ring offsets (doubles) of prefix entries i - lo and i + hi + 1 per disparity k, where
  // lo = min(lo0, far_lo[k]), hi = min(hi0, far_hi[k]); the ring has ring_mask + 1 slots of
  // 2 * nd doubles.
  void (*segment_offsets)(int i, int lo0, int hi0, const int16_t* far_lo, const int16_t* far_hi,
                          int nd, int ring_mask, int32_t* off_lo, int32_t* off_hi);
  // Stage-1 output: float(sum) and the count of each segment.
  void (*store_sums_u8)(const double* ring, const int32_t* off_lo, const int32_t* off_hi, int nd,
                        float* c, uint8_t* n);
  void (*store_sums_u16)(const double* ring, const int32_t* off_lo, const int32_t* off_hi, int nd,
                         float* c, uint16_t* n);
  // Stage-2 output: float(sum / count), or `empty` where the count is 0.
  void (*store_means)(const double* ring, const int32_t* off_lo, const int32_t* off_hi, int nd,
                      float empty, float* c);
};

// Null when the build has no x86 SIMD paths; use only when ActiveSimd() is avx512.
const LineKernels* Avx512LineKernels();
// The AVX2 forms (cbca_line_avx2.cc); null without x86 SIMD paths; only when ActiveSimd() >= avx2.
const LineKernels* Avx2LineKernels();

}  // namespace stereo::aggregation::cbca_internal
