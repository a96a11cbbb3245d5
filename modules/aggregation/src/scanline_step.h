// Private to scanline.cc: one step of the scanline recursion over a pixel's D path costs,
//   l[k] = (cp[k] + min(lq[k], lq[k -+ 1] + P1, minq + P2)) - minq,
// with P1, P2 = the `off` values where the right image's edge flag er[k] is 0, else the `on`
// ones. lq and l are padded with +inf at [-1] and [nd]. Returns min_k l[k].
#pragma once

#include <algorithm>
#include <cfloat>
#include <cstddef>
#include <cstdint>

namespace stereo::aggregation::scanline_internal {

struct StepPenalties {
  float p1_off, p1_on, p2_off, p2_on;
};

// The scalar step over disparity indices [k, nd): the whole step from k = 0 (the recursion's
// general form) or the tail of a SIMD form. Writes l[k, nd) and returns min(out_min, them).
inline float StepCells(const float* __restrict cp, const float* __restrict lq, float minq,
                       const uint8_t* er, int k, int nd, const StepPenalties& pen,
                       float* __restrict l, float out_min) {
  for (; k < nd; ++k) {
    const bool on = er[k] != 0;
    const float p1 = on ? pen.p1_on : pen.p1_off, p2 = on ? pen.p2_on : pen.p2_off;
    float m = lq[k];
    m = std::min(m, lq[k - 1] + p1);
    m = std::min(m, lq[k + 1] + p1);
    m = std::min(m, minq + p2);
    l[k] = cp[k] + m - minq;
    out_min = std::min(out_min, l[k]);
  }
  return out_min;
}

// The AVX-512 form, 16 disparities per instruction; the same float operations in the same order
// per disparity as the scalar recursion, so the same bits (min is exact). Null when the build
// has no x86 SIMD paths; call only when ActiveSimd() is avx512 (stereo/core/simd.h).
using StepFn = float (*)(const float* cp, const float* lq, float minq, const uint8_t* er, int nd,
                         const StepPenalties& p, float* l);
StepFn StepAvx512();

// Both horizontal sweeps of one image row (left -> right and right -> left) and the four-way mean
// written over the row's cells, per cell
//   out[k] = (((left_right[k] + right_left[k]) + top_down[k]) + bottom_up[k]) * 0.25f
// (left_right, right_left: the two directions' path costs at the cell).
// The step between x - 1 and x (either direction) uses the left flag left_ex[x] (d1: penalties
// p1[d1] / p2[d1] without a right-image edge, p1[d1 + 1] / p2[d1 + 1] with one) and the right
// flags (right_ex - x)[k] of disparity index k.
struct RowSweep {
  float* cells;               // w cells of nd floats (the row's costs, overwritten)
  int w, nd;
  const uint8_t* left_ex;     // w flags
  const uint8_t* right_ex;    // reversed right-image flags, readable from right_ex - (w - 1)
  const float* p1;            // [3]: no, one or two colour edges
  const float* p2;            // [3]
  const float* top_down;      // pixel x's path at top_down + x * path
  const float* bottom_up;
  size_t path;
  float* left_right;          // w * nd scratch (the paths of one direction until the other reaches them)
};
using RowSweepFn = void (*)(const RowSweep& row);
// The AVX-512 form with the path in registers, for nd <= 256 (else null, as when the build has
// no x86 SIMD paths); the same bits as the general step. Call only when ActiveSimd() is avx512.
RowSweepFn RowSweepAvx512(int nd);
// The AVX2 form (scanline_paths_avx2.cc), two interleaved chains, any nd; the same bits; null
// without x86 SIMD paths; call only when ActiveSimd() >= avx2.
RowSweepFn RowSweepAvx2();

// A run of up to kMaxColumnRows rows of vertical steps over columns [x0, x1), each column's path
// kept in registers from row to row: pixel x's path src + x * path (minimum src_min[x]) steps
// through rows r = 0, 1, ..., rows - 1, with row r's costs cells[r] + x * nd, the pair's left
// flag left_ey[r][x] and right flags (right_ey[r] - x)[k]; row r's path is stored at
// dst[r] + x * path (minimum dst_min[r][x]) where dst[r] is not null, as it must be for the last
// row. dst[r] may be src (each pixel's path is read whole before any is written).
constexpr int kMaxColumnRows = 8;
struct ColumnSteps {
  int x0, x1, nd, rows;
  const float* p1;  // [3] as RowSweep
  const float* p2;
  const float* src;
  const float* src_min;
  size_t path;
  const float* cells[kMaxColumnRows];
  const uint8_t* left_ey[kMaxColumnRows];
  const uint8_t* right_ey[kMaxColumnRows];
  float* dst[kMaxColumnRows];
  float* dst_min[kMaxColumnRows];
  // Optional (scan_max null: none): the scan for non-computable cells (ScanCellsFn below) of the
  // cells the steps read, so that a sweep reads them once: *scan_max = max(*scan_max, the
  // computable costs), and for row r, *scan_first[r] / *scan_last[r] = min / max of themselves
  // and every pixel holding a non-computable cost, *scan_bad = true if there is one.
  float* scan_max;
  bool* scan_bad;
  int* scan_first[kMaxColumnRows];
  int* scan_last[kMaxColumnRows];
};
using ColumnStepsFn = void (*)(const ColumnSteps& steps);
// The AVX-512 form, path in registers (nd <= 256, else null); the general step's bits. It
// carries the optional scan; the general form (scanline_recursion.h) does not.
ColumnStepsFn ColumnStepsAvx512(int nd);
// The AVX2 form (scanline_paths_avx2.cc), paths in L1 buffers, any nd, with the optional scan;
// null without x86 SIMD paths; call only when ActiveSimd() >= avx2.
ColumnStepsFn ColumnStepsAvx2();

// The scan for non-computable cells over pixels [x0, x1) of a row whose pixel x has its nd costs
// at cells + x * nd: *m = max(*m, the computable costs) for *m >= +0 (computable: |v| < FLT_MAX;
// a value replaces *m only when it is larger, as std::max), and *first / *last = the first /
// last such pixel holding a non-computable cost (left as they are if none does); returns whether
// one does. The AVX-512 form for nd <= 256 (else null, as when the build has no x86 SIMD paths);
// call only when ActiveSimd() is avx512.
using ScanCellsFn = bool (*)(const float* cells, int nd, int x0, int x1, float* m, int* first, int* last);
ScanCellsFn ScanCellsAvx512(int nd);
// The AVX2 form, any nd (null without x86 SIMD paths); call only when ActiveSimd() >= avx2.
ScanCellsFn ScanCellsAvx2();

// The replacement of non-computable costs (|v| >= FLT_MAX, NaN) among cell[0, nd) by cmax, in
// place; from index k: the whole cell (k = 0) or the tail of the AVX2 form.
inline void ReplaceNonComputableFrom(int k, float* cell, int nd, float cmax) {
  for (; k < nd; ++k) cell[k] = cell[k] < FLT_MAX && cell[k] > -FLT_MAX ? cell[k] : cmax;
}
inline void ReplaceNonComputable(float* cell, int nd, float cmax) { ReplaceNonComputableFrom(0, cell, nd, cmax); }
using ReplaceFn = void (*)(float* cell, int nd, float cmax);
// The AVX2 form, the same values (a select); null without x86 SIMD paths; call only when
// ActiveSimd() >= avx2.
ReplaceFn ReplaceNonComputableAvx2();

}  // namespace stereo::aggregation::scanline_internal
