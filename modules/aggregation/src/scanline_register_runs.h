// Private to scanline.cc: the band schedule's vertical sweeps with the AVX-512 column steps
// (each column's path kept in registers through a run of rows), the checkpoint pass with its scan
// for non-computable cells and the largest cost, and one band's bottom -> top and top -> bottom
// paths. Same values as the scalar Step (scanline_recursion.h).
#pragma once

#if defined(__AVX2__)
#include <immintrin.h>
#endif

#include <algorithm>
#include <cfloat>
#include <cstddef>
#include <vector>

#include "stereo/base/parallel.h"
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
#if defined(__AVX2__)
  if (nd >= 8) {
    const __m256 limit = _mm256_set1_ps(FLT_MAX);
    const __m256 abs_mask = _mm256_castsi256_ps(_mm256_set1_epi32(0x7fffffff));
    __m256 lanes = _mm256_set1_ps(best);
    __m256 all_ok = _mm256_castsi256_ps(_mm256_set1_epi32(-1));
    for (; k + 8 <= nd; k += 8) {
      const __m256 v = _mm256_loadu_ps(p + k);
      const __m256 ok = _mm256_cmp_ps(_mm256_and_ps(v, abs_mask), limit, _CMP_LT_OQ);
      all_ok = _mm256_and_ps(all_ok, ok);
      // max_ps(a, b) returns b unless a > b: non-computable lanes (a = 0 after the mask, or
      // -0) never replace a lane value >= +0.
      lanes = _mm256_max_ps(_mm256_and_ps(v, ok), lanes);
    }
    bad = _mm256_movemask_ps(all_ok) != 0xff;
    alignas(32) float l[8];
    _mm256_store_ps(l, lanes);
    for (float v : l) best = std::max(best, v);
  }
#endif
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

// The vertical sweeps with the AVX-512 column steps (path in registers): a task takes a chunk of
// columns and steps each column through a run of rows (up to kBand: from one checkpoint or band
// edge to the next), keeping only the rows that later steps read. Same values as Step.
constexpr int kRegisterChunk = 128;       // checkpoint pass
constexpr int kRegisterBandChunk = 64;    // bands: the band's cells stay in L2 for top -> bottom
static_assert(kBand <= scanline_internal::kMaxColumnRows, "a run of column steps spans at most a band");

// A run of vertical steps over columns [x0, x1) from the paths in `src`'s slot (pixel x's path
// costs start at rows->Costs(slot, w, 0) + x * rows->path).
struct VerticalRun {
  scanline_internal::ColumnSteps steps;
  VerticalRun(const Context2& c, int x0, int x1, PathRows* src, int src_slot)
      : steps{x0, x1, c.nd, 0, c.p1, c.p2, src->Costs(src_slot, c.w, 0), &src->Min(src_slot, c.w, 0), src->path,
              {}, {}, {}, {}, {}} {}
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
  void Run(const Context2& c) const {
    if (steps.rows > 0) c.columns_simd(steps);
  }
};

// Path = costs (the first pixel of a path), for columns [x0, x1) of row `cells`.
void StartPaths(const float* cells, int nd, int w, int x0, int x1, PathRows* dst, int slot) {
  for (int x = x0; x < x1; ++x) {
    float* l = dst->Costs(slot, w, x);
    const float* cp = cells + static_cast<size_t>(x) * nd;
    for (int k = 0; k < nd; ++k) l[k] = cp[k];
    dst->Min(slot, w, x) = MinOf(l, nd);
  }
}

// What the checkpoint pass notes about the cells it steps over (rows kBand .. h - 1), per column
// chunk: the largest computable cost, whether any cell is non-computable, and per row the first
// and last pixel holding one (w and -1 if none). Each chunk writes only its own entries.
struct ChunkScan {
  std::vector<float> max;
  std::vector<uint8_t> bad;
  std::vector<int> first, last;  // [chunk * h + y]
  void Reset(int chunks, int h, int w) {
    max.assign(chunks, 0.0f);
    bad.assign(chunks, 0);
    first.assign(static_cast<size_t>(chunks) * h, w);
    last.assign(static_cast<size_t>(chunks) * h, -1);
  }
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

// The bottom -> top paths of every column, keeping rows kBand, 2 kBand, ... as checkpoints.
// With `scan`, each chunk also scans the cells it steps over (ChunkScan): the scan rides on the
// sweep's one read of the volume instead of a pass of its own, and a chunk whose cells turn out
// to hold non-computable values is stepped again, after their replacement, with `redo` = the
// chunks to step (scan.bad). Each column is its own recursion, so chunks are independent.
template <typename At>
void RegisterCheckpoints(const Context2& c, const At& at, PathRows* checkpoints, ChunkScan* scan,
                         const std::vector<uint8_t>* redo) {
  const int w = c.w, h = c.h, nd = c.nd;
  static thread_local PathRows state;  // the path row between checkpoint rows
  ParallelFor(0, (w + kRegisterChunk - 1) / kRegisterChunk, 1, [&](int c0, int c1) {
    state.Reset(1, w, static_cast<size_t>(nd) + 2);
    for (int chunk = c0; chunk < c1; ++chunk) {
      if (redo != nullptr && !(*redo)[chunk]) continue;
      const int x0 = chunk * kRegisterChunk, x1 = std::min(w, x0 + kRegisterChunk);
      float chunk_max = 0.0f;
      bool chunk_bad = false;
      // Before the row's steps, so that they find the cells in the cache.
      auto scan_row = [&](int y) {
        if (scan == nullptr) return;
        const size_t i = static_cast<size_t>(chunk) * h + y;
        chunk_bad |= ScanCells(c, at, nd, y, x0, x1, &chunk_max, &scan->first[i], &scan->last[i]);
      };
      // Row h - 1's path lives in its checkpoint slot if it is one, else in `state`; the runs
      // step from one checkpoint to the next (rows kBand, 2 kBand, ...), keeping only those.
      if (h - 1 < kBand) continue;
      const bool start_kept = (h - 1) % kBand == 0;
      PathRows* src = start_kept ? checkpoints : &state;
      int src_slot = start_kept ? (h - 1) / kBand - 1 : 0;
      scan_row(h - 1);
      StartPaths(at(h - 1, 0), nd, w, x0, x1, src, src_slot);
      for (int y_top = h - 2; y_top >= kBand;) {
        const int y_low = y_top / kBand * kBand;  // the run's checkpoint row
        VerticalRun run(c, x0, x1, src, src_slot);
        for (int y = y_top; y >= y_low; --y) {
          scan_row(y);
          run.Add(c, at(y, 0), y + 1, y == y_low ? checkpoints : nullptr, y_low / kBand - 1);
        }
        run.Run(c);
        src = checkpoints;
        src_slot = y_low / kBand - 1;
        y_top = y_low - 1;
      }
      if (scan != nullptr) {
        scan->max[chunk] = chunk_max;
        scan->bad[chunk] = chunk_bad;
      }
    }
  });
}

template <typename At>
void RegisterBand(const Context2& c, const At& at, int band, PathRows& checkpoints, PathRows* bottom_up,
                  PathRows* top_down) {
  const int w = c.w, h = c.h, nd = c.nd;
  const int y_begin = band * kBand, y_end = std::min(h, y_begin + kBand);
  ParallelFor(0, (w + kRegisterBandChunk - 1) / kRegisterBandChunk, 1, [&](int c0, int c1) {
    for (int chunk = c0; chunk < c1; ++chunk) {
      const int x0 = chunk * kRegisterBandChunk, x1 = std::min(w, x0 + kRegisterBandChunk);
      // Bottom -> top through the band, from the checkpoint row y_end (or the image bottom).
      int y_top = y_end - 1;
      PathRows* src = &checkpoints;
      int src_slot = band;
      if (y_top == h - 1) {
        StartPaths(at(y_top, 0), nd, w, x0, x1, bottom_up, y_top % kBand);
        src = bottom_up;
        src_slot = y_top-- % kBand;
      }
      VerticalRun up(c, x0, x1, src, src_slot);
      for (int y = y_top; y >= y_begin; --y) up.Add(c, at(y, 0), y + 1, bottom_up, y % kBand);
      up.Run(c);
      // Top -> bottom, carried from the band above.
      int y_first = y_begin;
      if (y_first == 0) StartPaths(at(0, 0), nd, w, x0, x1, top_down, 0), ++y_first;
      VerticalRun down(c, x0, x1, top_down, (y_first - 1) % kBand);
      for (int y = y_first; y < y_end; ++y) down.Add(c, at(y, 0), y, top_down, y % kBand);
      down.Run(c);
    }
  });
}

}  // namespace stereo::aggregation::scanline_internal
