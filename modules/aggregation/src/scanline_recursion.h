// Private to scanline.cc: the general (any D, any SIMD level) form of scanline's recursion over
// one pixel's path costs, its path rows and its per-frame context.
#pragma once

#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <limits>
#include <vector>

#include "scanline_edges.h"
#include "scanline_step.h"

namespace stereo::aggregation::scanline_internal {

// Path-cost rows, each w pixels of `path` floats padded with +inf at both ends, plus the
// minimum of every pixel's costs. Slot s of a set holds one image row.
struct PathRows {
  std::vector<float> v, mins;
  size_t path = 0;
  int rows_ = 0, w_ = 0;
  // Only the +inf padding must hold on entry: every cost and minimum is written before it is
  // read. So a frame of the shape of the last one keeps the buffers as they are (refilling them,
  // ~40 MB at KITTI size, took a fifth of the stage's time), and other shapes keep the vectors'
  // capacity, so a stage's next frame touches no fresh pages.
  void Reset(int rows, int w, size_t path_size) {
    if (rows == rows_ && w == w_ && path_size == path) return;
    v.assign(static_cast<size_t>(rows) * w * path_size, std::numeric_limits<float>::infinity());
    mins.assign(static_cast<size_t>(rows) * w, 0.0f);
    path = path_size;
    rows_ = rows;
    w_ = w;
  }
  float* Costs(int slot, int w, int x) { return &v[(static_cast<size_t>(slot) * w + x) * path + 1]; }
  float& Min(int slot, int w, int x) { return mins[static_cast<size_t>(slot) * w + x]; }
};

struct Context2 {
  const EdgeFlags* left = nullptr;
  const ReversedFlags* right_x = nullptr;  // right-image ex, reversed
  const ReversedFlags* right_y = nullptr;  // right-image ey, reversed
  int w = 0, h = 0, nd = 0, dmin = 0;
  float p1[3] = {}, p2[3] = {};  // penalties for 0, 1 or 2 colour edges (pi / 1, 4, 10)
  scanline_internal::StepFn step_simd = nullptr;  // the AVX-512 step where ActiveSimd() allows it
  scanline_internal::RowSweepFn row_simd = nullptr;  // the AVX-512 horizontal sweeps, likewise
  scanline_internal::ColumnStepsFn columns_simd = nullptr;  // and vertical steps of a run of rows
  scanline_internal::ScanCellsFn scan_simd = nullptr;  // the AVX-512 or AVX2 scan for non-computable cells
  // Non-computable costs to the volume's largest computable one: the AVX2 form where ActiveSimd()
  // allows it (under avx512 too: the replacement visits few cells, ~0.2 % of a KITTI volume).
  scanline_internal::ReplaceFn replace = scanline_internal::ReplaceNonComputable;
};

// Minimum of n floats (min is exact, so the order does not matter).
inline float MinOf(const float* v, int n) {
  int k = 0;
  float m = v[0];
  for (; k < n; ++k) m = std::min(m, v[k]);
  return m;
}

// One step of the recursion into a pixel p from its predecessor q on the path: writes l (D
// values) from the path costs lq of q and the costs cp of p; returns min_k l[k] for the next
// step. d1 is the left image's colour-edge flag of the pair (p, q) and er[k] the right image's at
// disparity index k (EdgeFlags, ReversedFlags: the flags of the pair's pixel that lies to the
// right / below). lq and l point at element 0 of buffers padded with +inf at [-1] and [nd], so the
// +-1 neighbours need no bounds tests (min with +inf is a no-op). Arithmetic as in the reference
// order: l = (cp + min(lq, lq-+1 + P1, minq + P2)) - minq.
inline float Step(const Context2& c, int d1, const uint8_t* er, const float* __restrict cp,
                  const float* __restrict lq, float minq, float* __restrict l) {
  const int nd = c.nd;
  const float p1_off = c.p1[d1], p1_on = c.p1[d1 + 1];
  const float p2_off = c.p2[d1], p2_on = c.p2[d1 + 1];
  const StepPenalties pen{p1_off, p1_on, p2_off, p2_on};
  if (c.step_simd != nullptr) return c.step_simd(cp, lq, minq, er, nd, pen, l);
  return StepCells(cp, lq, minq, er, 0, nd, pen, l, std::numeric_limits<float>::infinity());
}

// A path buffer of nd values padded with +inf on both sides; Data() is element 0.
struct PathBuffer {
  std::vector<float> v;
  float min = 0.0f;  // min over the nd values
  explicit PathBuffer(int nd) : v(nd + 2, std::numeric_limits<float>::infinity()) {}
  float* Data() { return v.data() + 1; }
  void Start(const float* cost, int nd) {
    float* d = Data();
    for (int k = 0; k < nd; ++k) d[k] = cost[k];
    min = MinOf(Data(), nd);
  }
};

// The vertical steps advance a chunk of columns row by row: the chunk's next cells lie a volume
// row away, beyond the hardware prefetchers, and each step would wait for its cell. Fetch the
// run of cells `kPrefetchRows` rows ahead.
constexpr int kPrefetchRows = 2;
inline void PrefetchCells(const float* first, int cells, int nd) {
  const char* p = reinterpret_cast<const char*>(first);
  const size_t bytes = static_cast<size_t>(cells) * nd * sizeof(float);
  for (size_t b = 0; b < bytes; b += 64) __builtin_prefetch(p + b);
}

// ColumnSteps (scanline_step.h) in the general form, any D: row by row across the columns, so
// each step reads one contiguous run of the row's cells; a row that is not kept leaves its paths
// in one of two scratch rows. Row 0 reads `src`, every later row the row before, so a kept row
// may be `src` (the run's first step reads it before any row is written) except row 0's.
inline void ColumnStepsGeneric(const Context2& c, const ColumnSteps& s) {
  const int n = s.x1 - s.x0;
  const size_t path = s.path;
  // Scratch paths padded with +inf (never written: steps write [0, nd) only); refilled only
  // when the padding's place moves.
  static thread_local std::vector<float> scratch[2], scratch_min[2];
  static thread_local size_t scratch_path = 0;
  if (scratch_path != path || scratch[0].size() < static_cast<size_t>(n) * path) {
    for (int i = 0; i < 2; ++i) {
      scratch[i].assign(static_cast<size_t>(n) * path, std::numeric_limits<float>::infinity());
      scratch_min[i].assign(n, 0.0f);
    }
    scratch_path = path;
  }
  auto costs = [&](int r, int x) {
    return s.dst[r] != nullptr ? s.dst[r] + x * path : &scratch[r & 1][(x - s.x0) * path + 1];
  };
  auto min_of = [&](int r, int x) -> float& {
    return s.dst[r] != nullptr ? s.dst_min[r][x] : scratch_min[r & 1][x - s.x0];
  };
  for (int r = 0; r < s.rows; ++r) {
    if (r + kPrefetchRows < s.rows) PrefetchCells(s.cells[r + kPrefetchRows] + static_cast<size_t>(s.x0) * s.nd, n, s.nd);
    for (int x = s.x0; x < s.x1; ++x) {
      const float* lq = r == 0 ? s.src + x * path : costs(r - 1, x);
      const float minq = r == 0 ? s.src_min[x] : min_of(r - 1, x);
      min_of(r, x) = Step(c, s.left_ey[r][x], s.right_ey[r] - x, s.cells[r] + static_cast<size_t>(x) * s.nd, lq,
                          minq, costs(r, x));
    }
  }
}

// RowSweep (scanline_step.h) in the general form, any D: left -> right kept for the row in
// row.left_right, then right -> left with the four-way mean.
inline void RowSweepGeneric(const Context2& c, const RowSweep& row) {
  const int w = row.w, nd = row.nd;
  PathBuffer pa(nd), pb(nd);
  PathBuffer* a = &pa;
  PathBuffer* b = &pb;
  for (int x = 0; x < w; ++x) {
    const float* cp = row.cells + static_cast<size_t>(x) * nd;
    if (x == 0) {
      a->Start(cp, nd);
    } else {
      b->min = Step(c, row.left_ex[x], row.right_ex - x, cp, a->Data(), a->min, b->Data());
      std::swap(a, b);
    }
    float* dst = &row.left_right[static_cast<size_t>(x) * nd];
    const float* la = a->Data();
    for (int k = 0; k < nd; ++k) dst[k] = la[k];
  }
  for (int x = w - 1; x >= 0; --x) {
    float* cell = row.cells + static_cast<size_t>(x) * nd;
    if (x == w - 1) {
      a->Start(cell, nd);
    } else {
      b->min = Step(c, row.left_ex[x + 1], row.right_ex - (x + 1), cell, a->Data(), a->min, b->Data());
      std::swap(a, b);
    }
    const float* lr = &row.left_right[static_cast<size_t>(x) * nd];
    const float* rl = a->Data();
    const float* tb = row.top_down + x * row.path;
    const float* bt = row.bottom_up + x * row.path;
    for (int k = 0; k < nd; ++k) cell[k] = (((lr[k] + rl[k]) + tb[k]) + bt[k]) * 0.25f;
  }
}

// The vertical and horizontal kernels: the AVX-512 ones where the context has them, else the
// general forms.
inline void Columns(const Context2& c, const ColumnSteps& s) {
  if (s.rows == 0) return;
  if (c.columns_simd != nullptr) c.columns_simd(s);
  else ColumnStepsGeneric(c, s);
}
inline void Row(const Context2& c, const RowSweep& row) {
  if (c.row_simd != nullptr) c.row_simd(row);
  else RowSweepGeneric(c, row);
}

}  // namespace stereo::aggregation::scanline_internal
