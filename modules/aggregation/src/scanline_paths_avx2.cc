// The AVX2 forms of scanline's row sweep and column steps (RowSweepFn, ColumnStepsFn,
// scanline_step.h), after the AVX-512 ones: the row sweep runs both horizontal directions as
// two interleaved chains and the column steps two columns side by side, so that one chain's
// steps fill the time the other waits for its path minimum, and the column steps scan the cells
// they read for non-computable ones (one read of the volume's rows instead of two). The general
// forms (scanline_recursion.h) run one chain at a time through a call of the AVX2 step per pixel.
// Eight disparities per instruction; the paths live in small buffers padded with +inf (16 ymm
// registers cannot hold a D = 128 path, let alone two). Per disparity the same float operations
// as the general step in the same order, so the same bits: min(a + P1, b + P1) is min(a, b) + P1
// (rounding is monotonic) and min and max are exact.
#include "scanline_step.h"

#include "stereo/core/simd.h"

#ifdef STEREO_SIMD_X86
#include <immintrin.h>

#include <algorithm>
#include <cfloat>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <limits>
#include <utility>
#include <vector>

namespace stereo::aggregation::scanline_internal {
namespace {

// The geometry of one row's disparities: `full` whole 8-lane blocks, then a partial one of
// nd - full lanes (tail_lanes) when nd is not a multiple of 8.
struct Blocks {
  int nd, full;
  __m256i tail_lanes;
  bool has_tail() const { return full < nd; }
};

STEREO_TARGET_AVX2 inline Blocks BlocksOf(int nd) {
  Blocks b{nd, nd / 8 * 8, _mm256_setzero_si256()};
  const int rest = nd - b.full;
  b.tail_lanes = _mm256_cmpgt_epi32(_mm256_set1_epi32(rest), _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7));
  return b;
}

// min over the 8 lanes, in every lane.
STEREO_TARGET_AVX2 inline __m256 BroadcastMin(__m256 m) {
  m = _mm256_min_ps(m, _mm256_permute2f128_ps(m, m, 1));
  m = _mm256_min_ps(m, _mm256_permute_ps(m, 0x4e));
  return _mm256_min_ps(m, _mm256_permute_ps(m, 0xb1));
}

// Edge flags of 8 disparities as lane masks (er is readable 8 bytes past nd: ReversedFlags).
STEREO_TARGET_AVX2 inline __m256 EdgeMask(const uint8_t* er) {
  int64_t bytes;
  std::memcpy(&bytes, er, 8);
  return _mm256_castsi256_ps(_mm256_cmpgt_epi32(_mm256_cvtepu8_epi32(_mm_cvtsi64_si128(bytes)), _mm256_setzero_si256()));
}

// One chain's path: element 0 at data(), +inf at [-1] and in the lanes from nd to the end of
// the last block, so the d -+ 1 neighbours need no bounds tests.
class PathSlot {
 public:
  void Reset(int nd) {
    const size_t n = static_cast<size_t>((nd + 7) / 8 * 8) + 16;
    v_.assign(n, std::numeric_limits<float>::infinity());
  }
  float* data() { return v_.data() + 8; }

 private:
  std::vector<float> v_;
};

// The start of a chain: the path is the pixel's costs; returns their minimum in every lane.
STEREO_TARGET_AVX2 inline __m256 StartPath(const float* cp, const Blocks& b, float* path) {
  const __m256 inf = _mm256_set1_ps(std::numeric_limits<float>::infinity());
  __m256 lmin = inf;
  int k = 0;
  for (; k < b.full; k += 8) {
    const __m256 c = _mm256_loadu_ps(cp + k);
    _mm256_storeu_ps(path + k, c);
    lmin = _mm256_min_ps(lmin, c);
  }
  if (b.has_tail()) {
    const __m256 c = _mm256_blendv_ps(inf, _mm256_maskload_ps(cp + k, b.tail_lanes), _mm256_castsi256_ps(b.tail_lanes));
    _mm256_storeu_ps(path + k, c);
    lmin = _mm256_min_ps(lmin, c);
  }
  return BroadcastMin(lmin);
}

// A step's per-lane constants: P1 and mq + P2 without and with a right-image edge.
struct StepConstants {
  __m256 p1a, p1b, jump_a, jump_b, mq;
};

// Disparities [k, k + 8) of a step: (c + min(lq, min(lq[k - 1], lq[k + 1]) + P1, mq + P2)) - mq.
STEREO_TARGET_AVX2 __attribute__((always_inline)) inline __m256 StepBlock(const StepConstants& s, const uint8_t* er,
                                                                         const float* lq, int k, __m256 c) {
  const __m256 edge = EdgeMask(er + k);
  const __m256 p1 = _mm256_blendv_ps(s.p1a, s.p1b, edge), jump = _mm256_blendv_ps(s.jump_a, s.jump_b, edge);
  const __m256 near = _mm256_min_ps(_mm256_loadu_ps(lq + k - 1), _mm256_loadu_ps(lq + k + 1));
  __m256 best = _mm256_min_ps(_mm256_loadu_ps(lq + k), _mm256_add_ps(near, p1));
  best = _mm256_min_ps(best, jump);
  return _mm256_sub_ps(_mm256_add_ps(c, best), s.mq);
}

// The scan of the cells a step reads (ColumnSteps::scan_max): the running maximum of the
// computable costs (max(v, max) keeps max unless v is larger, as std::max; non-computable lanes
// count as +0, which never replaces a maximum >= +0) and whether a computable test failed.
// Lanes past nd load as 0 and count as computable, as in ScanCells.
struct CellScan {
  __m256 max;
  __m256 all_ok;
};

STEREO_TARGET_AVX2 __attribute__((always_inline)) inline void ScanBlock(__m256 c, CellScan* scan) {
  const __m256 abs = _mm256_and_ps(c, _mm256_castsi256_ps(_mm256_set1_epi32(0x7fffffff)));
  const __m256 ok = _mm256_cmp_ps(abs, _mm256_set1_ps(FLT_MAX), _CMP_LT_OQ);
  scan->all_ok = _mm256_and_ps(scan->all_ok, ok);
  scan->max = _mm256_max_ps(_mm256_and_ps(c, ok), scan->max);
}

// One step of the recursion: lq (the previous pixel's path, minimum mq in every lane) into l at
// the pixel of costs cp with right edge flags er[k]; returns l's minimum in every lane. With
// Scan, the cells also go through *scan.
template <bool Scan = false>
STEREO_TARGET_AVX2 __attribute__((always_inline)) inline __m256 StepPath(const float* cp, const uint8_t* er,
                                                                        const Blocks& b, const StepPenalties& pen,
                                                                        __m256 mq, const float* lq, float* l,
                                                                        CellScan* scan = nullptr) {
  const __m256 inf = _mm256_set1_ps(std::numeric_limits<float>::infinity());
  const StepConstants s{_mm256_set1_ps(pen.p1_off), _mm256_set1_ps(pen.p1_on),
                        _mm256_add_ps(mq, _mm256_set1_ps(pen.p2_off)), _mm256_add_ps(mq, _mm256_set1_ps(pen.p2_on)),
                        mq};
  __m256 lmin0 = inf, lmin1 = inf;  // two running minima: consecutive blocks do not wait
  int k = 0;
  for (; k + 16 <= b.full; k += 16) {
    const __m256 c0 = _mm256_loadu_ps(cp + k), c1 = _mm256_loadu_ps(cp + k + 8);
    if constexpr (Scan) ScanBlock(c0, scan), ScanBlock(c1, scan);
    const __m256 v0 = StepBlock(s, er, lq, k, c0);
    const __m256 v1 = StepBlock(s, er, lq, k + 8, c1);
    _mm256_storeu_ps(l + k, v0);
    _mm256_storeu_ps(l + k + 8, v1);
    lmin0 = _mm256_min_ps(lmin0, v0);
    lmin1 = _mm256_min_ps(lmin1, v1);
  }
  for (; k < b.full; k += 8) {
    const __m256 c = _mm256_loadu_ps(cp + k);
    if constexpr (Scan) ScanBlock(c, scan);
    const __m256 v = StepBlock(s, er, lq, k, c);
    _mm256_storeu_ps(l + k, v);
    lmin0 = _mm256_min_ps(lmin0, v);
  }
  if (b.has_tail()) {
    const __m256 lanes = _mm256_castsi256_ps(b.tail_lanes);
    const __m256 c = _mm256_maskload_ps(cp + k, b.tail_lanes);
    if constexpr (Scan) ScanBlock(c, scan);
    const __m256 v = _mm256_blendv_ps(inf, StepBlock(s, er, lq, k, c), lanes);
    _mm256_storeu_ps(l + k, v);
    lmin1 = _mm256_min_ps(lmin1, v);
  }
  return BroadcastMin(_mm256_min_ps(lmin0, lmin1));
}

// path[0, nd) = src[0, nd), the lanes past nd +inf (src: a padded path of a PathRows row).
STEREO_TARGET_AVX2 inline void LoadPath(const float* src, const Blocks& b, float* path) {
  int k = 0;
  for (; k < b.full; k += 8) _mm256_storeu_ps(path + k, _mm256_loadu_ps(src + k));
  if (b.has_tail()) {
    const __m256 inf = _mm256_set1_ps(std::numeric_limits<float>::infinity());
    const __m256 v = _mm256_maskload_ps(src + k, b.tail_lanes);
    _mm256_storeu_ps(path + k, _mm256_blendv_ps(inf, v, _mm256_castsi256_ps(b.tail_lanes)));
  }
}

// dst[0, nd) = path[0, nd).
STEREO_TARGET_AVX2 inline void CopyPath(const float* path, const Blocks& b, float* dst) {
  int k = 0;
  for (; k < b.full; k += 8) _mm256_storeu_ps(dst + k, _mm256_loadu_ps(path + k));
  if (b.has_tail()) _mm256_maskstore_ps(dst + k, b.tail_lanes, _mm256_loadu_ps(path + k));
}

// out = (((lr + rl) + tb) + bt) * 1/4 over cell x, the general form's order.
STEREO_TARGET_AVX2 inline void StoreMean(const RowSweep& r, const Blocks& b, const float* lr, const float* rl, int x) {
  const float* tb = r.top_down + static_cast<size_t>(x) * r.path;
  const float* bt = r.bottom_up + static_cast<size_t>(x) * r.path;
  float* out = r.cells + static_cast<size_t>(x) * r.nd;
  const __m256 quarter = _mm256_set1_ps(0.25f);
  int k = 0;
  for (; k < b.full; k += 8) {
    __m256 s = _mm256_add_ps(_mm256_loadu_ps(lr + k), _mm256_loadu_ps(rl + k));
    s = _mm256_add_ps(s, _mm256_loadu_ps(tb + k));
    s = _mm256_add_ps(s, _mm256_loadu_ps(bt + k));
    _mm256_storeu_ps(out + k, _mm256_mul_ps(s, quarter));
  }
  if (b.has_tail()) {
    const __m256i m = b.tail_lanes;
    __m256 s = _mm256_add_ps(_mm256_maskload_ps(lr + k, m), _mm256_maskload_ps(rl + k, m));
    s = _mm256_add_ps(s, _mm256_maskload_ps(tb + k, m));
    s = _mm256_add_ps(s, _mm256_maskload_ps(bt + k, m));
    _mm256_maskstore_ps(out + k, m, _mm256_mul_ps(s, quarter));
  }
}

// How far ahead the sweeps fetch a cell, in pixels (the AVX-512 form's distance).
constexpr int kRowAhead = 8;

// Left -> right at x = i and right -> left at x = w - 1 - i; until they meet each keeps its path
// in `left_right` (the left half holds left -> right, the right half right -> left), after that
// each finds the other's path of its pixel there and writes the mean. A cell is overwritten only
// after both chains have read its costs.
STEREO_TARGET_AVX2 void SweepRow(const RowSweep& r) {
  const int nd = r.nd, w = r.w;
  const Blocks b = BlocksOf(nd);
  static thread_local PathSlot slots[4];
  for (PathSlot& s : slots) s.Reset(nd);
  float* lr = slots[0].data();
  float* lr_next = slots[1].data();
  float* rl = slots[2].data();
  float* rl_next = slots[3].data();
  auto cell = [&](int x) { return r.cells + static_cast<size_t>(x) * nd; };
  auto saved = [&](int x) { return r.left_right + static_cast<size_t>(x) * nd; };
  auto penalties = [&](int hi) {  // the pair (hi - 1, hi)
    const int d1 = r.left_ex[hi];
    return StepPenalties{r.p1[d1], r.p1[d1 + 1], r.p2[d1], r.p2[d1 + 1]};
  };
  const int cell_bytes = nd * static_cast<int>(sizeof(float));
  auto prefetch = [&](const float* p) {
    for (int o = 0; o < cell_bytes; o += 64) _mm_prefetch(reinterpret_cast<const char*>(p) + o, _MM_HINT_T0);
  };
  __m256 lr_min = StartPath(cell(0), b, lr);
  __m256 rl_min = StartPath(cell(w - 1), b, rl);
  for (int i = 0; i < w; ++i) {
    const int xl = i, xr = w - 1 - i;
    if (i + kRowAhead < w) prefetch(cell(xl + kRowAhead)), prefetch(cell(xr - kRowAhead));
    if (i > 0) {
      lr_min = StepPath(cell(xl), r.right_ex - xl, b, penalties(xl), lr_min, lr, lr_next);
      rl_min = StepPath(cell(xr), r.right_ex - (xr + 1), b, penalties(xr + 1), rl_min, rl, rl_next);
      std::swap(lr, lr_next);
      std::swap(rl, rl_next);
    }
    if (xl < xr) {
      CopyPath(lr, b, saved(xl));
      CopyPath(rl, b, saved(xr));
    } else if (xl == xr) {
      StoreMean(r, b, lr, rl, xl);
    } else {
      StoreMean(r, b, lr, saved(xl), xl);
      StoreMean(r, b, saved(xr), rl, xr);
    }
  }
}

// One column's path through a run: its two buffers (the previous row's path and the next) and
// minimum.
struct ColumnPath {
  float* path;
  float* next;
  __m256 min;
};

// Column x's path from the run's source row, in the buffers `path` and `next`. (A function, not
// a lambda: a lambda would not carry the target attribute.)
STEREO_TARGET_AVX2 inline ColumnPath StartColumn(const ColumnSteps& s, const Blocks& b, int x, float* path,
                                                 float* next) {
  LoadPath(s.src + static_cast<size_t>(x) * s.path, b, path);
  return ColumnPath{path, next, _mm256_set1_ps(s.src_min[x])};
}

// Row r's step of column x; keeps the path where the run says so.
template <bool Scan>
STEREO_TARGET_AVX2 __attribute__((always_inline)) inline void StepColumn(const ColumnSteps& s, const Blocks& b, int r,
                                                                        int x, ColumnPath* p, CellScan* scan) {
  const int d1 = s.left_ey[r][x];
  const StepPenalties pen{s.p1[d1], s.p1[d1 + 1], s.p2[d1], s.p2[d1 + 1]};
  const float* cells = s.cells[r] + static_cast<size_t>(x) * s.nd;
  if constexpr (Scan) {
    const __m256 all = _mm256_castsi256_ps(_mm256_set1_epi32(-1));
    scan->all_ok = all;
    p->min = StepPath<true>(cells, s.right_ey[r] - x, b, pen, p->min, p->path, p->next, scan);
    if (_mm256_movemask_ps(scan->all_ok) != 0xff) {
      *s.scan_first[r] = std::min(*s.scan_first[r], x);
      *s.scan_last[r] = std::max(*s.scan_last[r], x);
      *s.scan_bad = true;
    }
  } else {
    p->min = StepPath(cells, s.right_ey[r] - x, b, pen, p->min, p->path, p->next);
  }
  std::swap(p->path, p->next);
  if (s.dst[r] != nullptr) {
    CopyPath(p->path, b, s.dst[r] + static_cast<size_t>(x) * s.path);
    s.dst_min[r][x] = _mm256_cvtss_f32(p->min);
  }
}

STEREO_TARGET_AVX2 inline void PrefetchColumn(const ColumnSteps& s, int r, int x) {
  const char* ahead = reinterpret_cast<const char*>(s.cells[r] + static_cast<size_t>(x) * s.nd);
  for (int o = 0; o < s.nd * static_cast<int>(sizeof(float)); o += 64) _mm_prefetch(ahead + o, _MM_HINT_T0);
}

// Two columns (independent recursions) side by side through the run's rows, so that their
// chains overlap; the run's rows are a volume row apart, one stream each: fetch two columns
// ahead.
template <bool Scan>
STEREO_TARGET_AVX2 void StepColumnsOf(const ColumnSteps& s) {
  const Blocks b = BlocksOf(s.nd);
  static thread_local PathSlot slots[4];
  for (PathSlot& slot : slots) slot.Reset(s.nd);
  CellScan scan{_mm256_set1_ps(Scan ? *s.scan_max : 0.0f), _mm256_setzero_ps()};
  int x = s.x0;
  for (; x + 1 < s.x1; x += 2) {
    ColumnPath a = StartColumn(s, b, x, slots[0].data(), slots[1].data());
    ColumnPath c = StartColumn(s, b, x + 1, slots[2].data(), slots[3].data());
    for (int r = 0; r < s.rows; ++r) {
      if (x + 3 < s.x1) PrefetchColumn(s, r, x + 2), PrefetchColumn(s, r, x + 3);
      StepColumn<Scan>(s, b, r, x, &a, &scan);
      StepColumn<Scan>(s, b, r, x + 1, &c, &scan);
    }
  }
  if (x < s.x1) {
    ColumnPath a = StartColumn(s, b, x, slots[0].data(), slots[1].data());
    for (int r = 0; r < s.rows; ++r) StepColumn<Scan>(s, b, r, x, &a, &scan);
  }
  if (Scan) {
    alignas(32) float lanes[8];
    _mm256_store_ps(lanes, scan.max);
    float m = *s.scan_max;
    for (float v : lanes) m = std::max(m, v);
    *s.scan_max = m;
  }
}

STEREO_TARGET_AVX2 void StepColumns(const ColumnSteps& s) {
  if (s.rows == 0) return;
  if (s.scan_max != nullptr) StepColumnsOf<true>(s);
  else StepColumnsOf<false>(s);
}

}  // namespace

RowSweepFn RowSweepAvx2() { return SweepRow; }
ColumnStepsFn ColumnStepsAvx2() { return StepColumns; }

}  // namespace stereo::aggregation::scanline_internal

#else

namespace stereo::aggregation::scanline_internal {
RowSweepFn RowSweepAvx2() { return nullptr; }
ColumnStepsFn ColumnStepsAvx2() { return nullptr; }
}  // namespace stereo::aggregation::scanline_internal

#endif
