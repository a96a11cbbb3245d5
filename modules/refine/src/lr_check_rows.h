// Private to lr_check.cc: the two row loops of the left-right check (lr_check.h), in a scalar
// form and AVX-512 and AVX2 forms with the same results bit for bit (lr_check_test compares them
// with the naive reference; simd_scalar.* and simd_avx2.* reruns force the narrower forms).
//   RowHits:     hit[x] = 1 iff some valid right pixel xr has an integer candidate c = x - xr in
//                [min_d, max_d) with |c - right[xr]| <= max_diff (the mismatch test), else 0.
//   RowClassify: the consistency test of every left pixel; rejects become NaN with the class
//                kMismatch where hit[x], else kOcclusion.
#pragma once

#include <algorithm>
#include <cstdint>

namespace stereo::refine::internal {

// One row's inputs and outputs; `hit` holds width bytes.
struct LrRow {
  const float* right = nullptr;
  float* left = nullptr;
  unsigned char* classes = nullptr;
  int width = 0;
  int min_disparity = 0, max_disparity = 0;  // [min, max), max exclusive
  float max_diff = 0.0f;
};

// The vector forms' interval stores: left pixels [starts[l], ends[l]] of each of n lanes are
// hit (starts[l] == ends[l] == width: none; hit[width] is scratch), by plain byte stores.
inline void SetHits(const int32_t* starts, const int32_t* ends, int n, unsigned char* hit) {
  for (int l = 0; l < n; ++l) {
    const int a = starts[l], b = ends[l];
    hit[a] = 1;
    hit[std::min(a + 1, b)] = 1;
    hit[b] = 1;
    for (int x = a + 2; x < b; ++x) hit[x] = 1;
  }
}

void RowHitsScalar(const LrRow& row, unsigned char* hit);
void RowClassifyScalar(const LrRow& row, const unsigned char* hit);
// The same for the pixels from xr_begin / x_begin on (RowHitsScalarFrom does not clear `hit`):
// the vector forms' last partial group.
void RowHitsScalarFrom(const LrRow& row, int xr_begin, unsigned char* hit);
void RowClassifyScalarFrom(const LrRow& row, int x_begin, const unsigned char* hit);

// AVX-512 forms; call only when ActiveSimd() is avx512 (stereo/core/simd.h). RowHitsAvx512's
// `hit` holds width + 1 bytes (the last one is scratch).
void RowHitsAvx512(const LrRow& row, unsigned char* hit);
void RowClassifyAvx512(const LrRow& row, const unsigned char* hit);

// Whether this build carries the AVX-512 forms (x86 with GCC or Clang).
bool HaveLrRowsAvx512();

// AVX2 forms (lr_check_avx2.cc), 8 pixels per instruction; call only when ActiveSimd() >= avx2.
// RowHitsAvx2's `hit` holds width + 1 bytes (the last one is scratch).
void RowHitsAvx2(const LrRow& row, unsigned char* hit);
void RowClassifyAvx2(const LrRow& row, const unsigned char* hit);
bool HaveLrRowsAvx2();

}  // namespace stereo::refine::internal
