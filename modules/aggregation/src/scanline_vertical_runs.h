// Private to scanline.cc: the vertical sweeps of its two-halves schedule, with the AVX-512 column
// steps (each column's path kept in registers through a run of rows) or the general ones
// (scanline_recursion.h): each half's sweep to its checkpoints with the scan for non-computable
// cells and the largest cost, and one band's bottom -> top and top -> bottom paths.
#pragma once

#include <algorithm>
#include <cfloat>
#include <cstddef>
#include <cstdint>
#include <vector>

#include "scanline_recursion.h"
#include "scanline_step.h"
#include "volume_access.h"

namespace stereo::aggregation::scanline_internal {

// *m = max(*m, the cell's computable values) for *m >= +0 (worst = FLT_MAX: computable means
// |v| < FLT_MAX); returns whether the cell holds a non-computable value. A value replaces *m only
// when it is larger (as std::max), so the result, its sign included, is the scalar loop's.
inline bool CellMax(const float* p, int nd, float* m) {
  int k = 0;
  bool bad = false;
  float best = *m;
  for (; k < nd; ++k) {
    if (internal::Computable(p[k], FLT_MAX)) best = std::max(best, p[k]);
    else bad = true;
  }
  *m = best;
  return bad;
}

// Rows per band of the in-place schedule: the bottom -> top paths are recomputed band by band
// from checkpoints every kBand rows, so the extra memory is ~(2 * kBand + H / kBand) image rows
// of path costs instead of a second volume. 8 rather than the memory-optimal ~sqrt(H / 2) (14 at
// KITTI size): the two band buffers (5 MB each there) then stay in the cache between the
// vertical sweeps that write them and the horizontal pass that reads them (~18 % faster than 16
// in alternated runs, for ~7 more rows of checkpoints). The schedule never changes a value.
constexpr int kBand = 8;

// The vertical sweeps step a chunk of columns through a run of rows (up to kBand: from one
// checkpoint or band edge to the next), keeping only the rows that later steps read. Chunk widths
// of the AVX-512 column steps (path in registers); the general steps use 32 columns (16 KB of a
// row's cells per step at D = 128, ~8 % faster than 16). Values do not depend on them.
constexpr int kRegisterChunk = 128;       // the sweeps to the checkpoints
constexpr int kRegisterBandChunk = 64;    // bands: the band's cells stay in L2 for top -> bottom
constexpr int kColumnBlock = 32;
static_assert(kBand <= scanline_internal::kMaxColumnRows, "a run of column steps spans at most a band");

// A run of vertical steps over columns [x0, x1) from the paths in `src`'s slot (pixel x's path
// costs start at rows->Costs(slot, w, 0) + x * rows->path).
struct VerticalRun {
  scanline_internal::ColumnSteps steps;
  VerticalRun(const Context2& c, int x0, int x1, PathRows* src, int src_slot)
      : steps{x0, x1, c.nd, 0, c.p1, c.p2, src->Costs(src_slot, c.w, 0), &src->Min(src_slot, c.w, 0), src->path,
              {}, {}, {}, {}, {}, nullptr, nullptr, {}, {}} {}
  // The next step: into the row of costs `cells`, across the pair of rows whose lower one is ye;
  // its paths are kept in dst's slot, or not at all (dst null).
  void Add(const Context2& c, const float* cells, int ye, PathRows* dst, int dst_slot) {
    const int r = steps.rows++;
    steps.cells[r] = cells;
    steps.left_ey[r] = &c.left->ey[static_cast<size_t>(ye) * c.w];
    steps.right_ey[r] = c.right_y->Row(ye, 0, c.dmin);
    steps.dst[r] = dst != nullptr ? dst->Costs(dst_slot, c.w, 0) : nullptr;
    steps.dst_min[r] = dst != nullptr ? &dst->Min(dst_slot, c.w, 0) : nullptr;
  }
  // The scan of the last added row's cells (row y), by the steps themselves.
  void ScanLastRow(float* max, bool* bad, int* first, int* last) {
    const int r = steps.rows - 1;
    steps.scan_max = max;
    steps.scan_bad = bad;
    steps.scan_first[r] = first;
    steps.scan_last[r] = last;
  }
  void Run(const Context2& c) const { Columns(c, steps); }
};

// Path = costs (the first pixel of a path), for columns [x0, x1) of row `cells`.
inline void StartPaths(const float* cells, int nd, int w, int x0, int x1, PathRows* dst, int slot) {
  for (int x = x0; x < x1; ++x) {
    float* l = dst->Costs(slot, w, x);
    const float* cp = cells + static_cast<size_t>(x) * nd;
    for (int k = 0; k < nd; ++k) l[k] = cp[k];
    dst->Min(slot, w, x) = MinOf(l, nd);
  }
}

// What the sweeps to the checkpoints note about the cells they step over, per half and column
// chunk: the largest computable cost and whether any cell is non-computable; per row and chunk,
// the first and last pixel holding one (w and -1 if none). Each chunk of a half writes only its
// own entries (the halves' rows are disjoint).
struct ChunkScan {
  int chunks = 0;
  std::vector<float> max;
  std::vector<uint8_t> bad;      // [Index(half, chunk)]
  std::vector<int> first, last;  // [chunk * h + y]
  void Reset(int num_chunks, int h, int w) {
    chunks = num_chunks;
    max.assign(2 * static_cast<size_t>(chunks), 0.0f);
    bad.assign(2 * static_cast<size_t>(chunks), 0);
    first.assign(static_cast<size_t>(chunks) * h, w);
    last.assign(static_cast<size_t>(chunks) * h, -1);
  }
  size_t Index(int half, int chunk) const { return static_cast<size_t>(half) * chunks + chunk; }
};

// *m = max(*m, computable costs of row y's pixels [x0, x1)); notes the row's first and last pixel
// with a non-computable cell in *first / *last (left as they are if there is none).
template <typename At>
bool ScanCells(const Context2& c, const At& at, int nd, int y, int x0, int x1, float* m, int* first, int* last) {
  if (c.scan_simd != nullptr) return c.scan_simd(at(y, 0), nd, x0, x1, m, first, last);
  bool bad = false;
  for (int x = x0; x < x1; ++x) {
    if (CellMax(at(y, x), nd, m)) {
      *first = std::min(*first, x);
      *last = x;
      bad = true;
    }
  }
  return bad;
}

// Where a sweep to the checkpoints notes its scan of the cells it steps over (one chunk's entries
// of ChunkScan); max null: no scan (a chunk's second sweep). The AVX-512 column steps scan the
// cells they step over themselves (one read of the volume's rows instead of two); rows that are
// not stepped, and the general steps, get a separate scan, run before the run's steps so that
// these find the cells in the cache.
struct SweepScan {
  float* max = nullptr;
  bool* bad = nullptr;
  int* first = nullptr;  // [y]
  int* last = nullptr;   // [y]
  template <typename At>
  void Row(const Context2& c, const At& at, int y, int x0, int x1) const {
    if (max != nullptr && ScanCells(c, at, c.nd, y, x0, x1, max, first + y, last + y)) *bad = true;
  }
  // Row y, just added to `run` as the cells of its last step.
  template <typename At>
  void SteppedRow(const Context2& c, const At& at, int y, int x0, int x1, VerticalRun* run) const {
    if (max != nullptr && c.columns_simd != nullptr) run->ScanLastRow(max, bad, first + y, last + y);
    else Row(c, at, y, x0, x1);
  }
};

// The rows' split between the schedule's two halves (scanline.cc). The top half, rows [0, m),
// sweeps top -> bottom keeping the paths of rows kBand - 1, 2 kBand - 1, ..., m - 1 (the down
// checkpoints); the bottom half, rows [m, h), sweeps bottom -> top keeping rows lowest,
// lowest + kBand, ... (the up checkpoints), lowest = m, or kBand where there is no top half
// (the first band's paths then start at row 0). m is a whole number of bands near h / 2, or 0
// (no top half) for a single band or without `split`.
struct Halves {
  int h, num_bands, split_band, m, lowest;
  Halves(int height, bool split)
      : h(height),
        num_bands((height + kBand - 1) / kBand),
        split_band(num_bands < 2 || !split ? 0 : std::clamp((height + kBand) / (2 * kBand), 1, num_bands - 1)),
        m(split_band * kBand),
        lowest(m > 0 ? m : kBand) {}
  int NumDown() const { return split_band; }
  int NumUp() const { return h - 1 >= lowest ? (h - 1 - lowest) / kBand + 1 : 0; }
  int DownSlot(int row) const { return (row + 1) / kBand - 1; }
  int UpSlot(int row) const { return (row - lowest) / kBand; }
};

// The top half's sweep for columns [x0, x1): top -> bottom over rows [0, m), keeping the down
// checkpoints, with the scan of every row's cells. `state` holds the path row between
// checkpoints.
template <typename At>
void SweepDown(const Context2& c, const At& at, const Halves& g, int x0, int x1, PathRows* state,
               PathRows* down, const SweepScan& scan) {
  if (g.m == 0) return;
  scan.Row(c, at, 0, x0, x1);
  StartPaths(at(0, 0), c.nd, c.w, x0, x1, state, 0);
  PathRows* src = state;
  int src_slot = 0;
  for (int y_first = 1; y_first < g.m;) {
    const int y_kept = (y_first / kBand + 1) * kBand - 1;  // the run's checkpoint row
    VerticalRun run(c, x0, x1, src, src_slot);
    for (int y = y_first; y <= y_kept; ++y) {
      run.Add(c, at(y, 0), y, y == y_kept ? down : nullptr, g.DownSlot(y_kept));
      scan.SteppedRow(c, at, y, x0, x1, &run);
    }
    run.Run(c);
    src = down;
    src_slot = g.DownSlot(y_kept);
    y_first = y_kept + 1;
  }
}

// The bottom half's sweep for columns [x0, x1): bottom -> top over rows [lowest, h), keeping the
// up checkpoints; rows [m, lowest) (the first band where there is no top half) are only scanned.
template <typename At>
void SweepUp(const Context2& c, const At& at, const Halves& g, int x0, int x1, PathRows* state,
             PathRows* up, const SweepScan& scan) {
  const int h = c.h;
  for (int y = g.m; y < std::min(h, g.lowest); ++y) scan.Row(c, at, y, x0, x1);
  if (h - 1 < g.lowest) return;
  // Row h - 1's path lives in its checkpoint slot if it is one, else in `state`.
  const bool start_kept = (h - 1) % kBand == 0;
  PathRows* src = start_kept ? up : state;
  int src_slot = start_kept ? g.UpSlot(h - 1) : 0;
  scan.Row(c, at, h - 1, x0, x1);
  StartPaths(at(h - 1, 0), c.nd, c.w, x0, x1, src, src_slot);
  for (int y_top = h - 2; y_top >= g.lowest;) {
    const int y_low = y_top / kBand * kBand;  // the run's checkpoint row
    VerticalRun run(c, x0, x1, src, src_slot);
    for (int y = y_top; y >= y_low; --y) {
      run.Add(c, at(y, 0), y + 1, y == y_low ? up : nullptr, g.UpSlot(y_low));
      scan.SteppedRow(c, at, y, x0, x1, &run);
    }
    run.Run(c);
    src = up;
    src_slot = g.UpSlot(y_low);
    y_top = y_low - 1;
  }
}

// One band's vertical paths for columns [x0, x1), into its half's rings (slot y % kBand). Each
// direction starts at the image edge, at a checkpoint (the band's own half's, recomputing that
// direction, or the other half's boundary row), or from the ring's row next to the band (the band
// processed just before, in the same half: the bottom half goes down, the top half up).
template <typename At>
void BandPaths(const Context2& c, const At& at, const Halves& g, int band, int x0, int x1, PathRows* down,
               PathRows* up, PathRows* bottom_up, PathRows* top_down) {
  const int w = c.w, h = c.h, nd = c.nd;
  const int y_begin = band * kBand, y_end = std::min(h, y_begin + kBand);
  // Bottom -> top through the band, from row y_end.
  int y_top = y_end - 1;
  PathRows* src = y_end >= g.lowest ? up : bottom_up;
  int src_slot = y_end >= g.lowest ? g.UpSlot(y_end) : y_end % kBand;
  if (y_end == h) {
    StartPaths(at(y_top, 0), nd, w, x0, x1, bottom_up, y_top % kBand);
    src = bottom_up;
    src_slot = y_top-- % kBand;
  }
  VerticalRun bt(c, x0, x1, src, src_slot);
  for (int y = y_top; y >= y_begin; --y) bt.Add(c, at(y, 0), y + 1, bottom_up, y % kBand);
  bt.Run(c);
  // Top -> bottom through the band, from row y_begin - 1.
  int y_first = y_begin;
  src = y_begin <= g.m ? down : top_down;
  src_slot = y_begin <= g.m ? g.DownSlot(y_begin - 1) : (y_begin - 1) % kBand;
  if (y_first == 0) {
    StartPaths(at(0, 0), nd, w, x0, x1, top_down, 0);
    src = top_down;
    src_slot = y_first++;
  }
  VerticalRun tb(c, x0, x1, src, src_slot);
  for (int y = y_first; y < y_end; ++y) tb.Add(c, at(y, 0), y, top_down, y % kBand);
  tb.Run(c);
}

}  // namespace stereo::aggregation::scanline_internal
