// The AVX-512 forms of scanline's steps (scanline_step.h).
//
// The general step takes a pixel's path from memory, 16 disparities per instruction; a partial
// last block uses masked loads and stores, its lanes past nd neither stored nor part of the
// minimum. The horizontal recursion is serial along the row: each pixel needs the previous
// pixel's path costs and their minimum, and the general step's d -+ 1 loads straddle the stores
// of the step before and cannot be forwarded from them. So the row sweeps and the column steps
// keep a pixel's whole path in registers (nd <= 256: at most 16 vectors), take its d -+ 1
// neighbours from VALIGND of adjacent vectors and reduce the minimum to all lanes without a
// scalar round trip. Per disparity every form does the same float operations in the same order
// (min is exact), so the bits are the same.
#include "scanline_step.h"

#include "stereo/base/simd_kernel.h"
#include "stereo/core/simd.h"

#ifdef STEREO_SIMD_X86
#include <immintrin.h>

#include <algorithm>
#include <cfloat>
#include <cstddef>
#include <limits>

STEREO_IGNORE_GCC105593_BEGIN

namespace stereo::aggregation::scanline_internal {
namespace {

STEREO_TARGET_AVX512 float Step(const float* cp, const float* lq, float minq, const uint8_t* er,
                                int nd, const StepPenalties& p, float* l) {
  const __m512 p1a = _mm512_set1_ps(p.p1_off), p1b = _mm512_set1_ps(p.p1_on);
  const __m512 p2a = _mm512_set1_ps(p.p2_off), p2b = _mm512_set1_ps(p.p2_on);
  const __m512 mq = _mm512_set1_ps(minq);
  const __m512 inf = _mm512_set1_ps(std::numeric_limits<float>::infinity());
  __m512 lmin = inf;
  int k = 0;
  // Whole blocks with plain loads and stores (masked ones cost more on some cores).
  for (; k + 16 <= nd; k += 16) {
    const __m128i flags = _mm_loadu_si128(reinterpret_cast<const __m128i*>(er + k));
    const __mmask16 edge = _mm_test_epi8_mask(flags, flags);
    const __m512 p1 = _mm512_mask_blend_ps(edge, p1a, p1b), p2 = _mm512_mask_blend_ps(edge, p2a, p2b);
    __m512 best = _mm512_loadu_ps(lq + k);
    best = _mm512_min_ps(best, _mm512_add_ps(_mm512_loadu_ps(lq + k - 1), p1));
    best = _mm512_min_ps(best, _mm512_add_ps(_mm512_loadu_ps(lq + k + 1), p1));
    best = _mm512_min_ps(best, _mm512_add_ps(mq, p2));
    const __m512 v = _mm512_sub_ps(_mm512_add_ps(_mm512_loadu_ps(cp + k), best), mq);
    _mm512_storeu_ps(l + k, v);
    lmin = _mm512_min_ps(lmin, v);
  }
  if (k < nd) {
    const __mmask16 m = simd::FirstLanes16(nd - k);
    const __m128i flags = _mm_maskz_loadu_epi8(m, er + k);
    const __mmask16 edge = _mm_test_epi8_mask(flags, flags);
    const __m512 p1 = _mm512_mask_blend_ps(edge, p1a, p1b), p2 = _mm512_mask_blend_ps(edge, p2a, p2b);
    __m512 best = _mm512_maskz_loadu_ps(m, lq + k);
    best = _mm512_min_ps(best, _mm512_add_ps(_mm512_maskz_loadu_ps(m, lq + k - 1), p1));
    best = _mm512_min_ps(best, _mm512_add_ps(_mm512_maskz_loadu_ps(m, lq + k + 1), p1));
    best = _mm512_min_ps(best, _mm512_add_ps(mq, p2));
    const __m512 v = _mm512_sub_ps(_mm512_add_ps(_mm512_maskz_loadu_ps(m, cp + k), best), mq);
    _mm512_mask_storeu_ps(l + k, m, v);
    lmin = _mm512_mask_min_ps(lmin, m, lmin, v);
  }
  return _mm512_reduce_min_ps(lmin);
}

// The path of one pixel in NV vectors; lanes at or beyond nd hold +inf (the padding value of
// the memory form, so the d + 1 neighbour of the last disparity is +inf there too).
template <int NV>
struct Path {
  __m512 v[NV];
};

// min over all lanes of all vectors, in every lane. A pairwise tree rather than a chain: the
// horizontal sweeps wait for this minimum at every step (min is exact: any order, same value).
template <int NV>
STEREO_TARGET_AVX512 inline __m512 BroadcastMin(const Path<NV>& p) {
  __m512 t[NV];
  #pragma GCC unroll 16
  for (int j = 0; j < NV; ++j) t[j] = p.v[j];
  #pragma GCC unroll 4
  for (int step = 1; step < NV; step *= 2) {
    #pragma GCC unroll 16
    for (int j = 0; j + step < NV; j += 2 * step) t[j] = _mm512_min_ps(t[j], t[j + step]);
  }
  __m512 m = t[0];
  m = _mm512_min_ps(m, _mm512_shuffle_f32x4(m, m, 0x4e));
  m = _mm512_min_ps(m, _mm512_shuffle_f32x4(m, m, 0xb1));
  m = _mm512_min_ps(m, _mm512_permute_ps(m, 0x4e));
  return _mm512_min_ps(m, _mm512_permute_ps(m, 0xb1));
}

template <int NV>
STEREO_TARGET_AVX512 inline void LoadCell(const float* cp, __mmask16 tail, Path<NV>* p) {
  const __m512 inf = _mm512_set1_ps(std::numeric_limits<float>::infinity());
  #pragma GCC unroll 16
  for (int j = 0; j < NV - 1; ++j) p->v[j] = _mm512_loadu_ps(cp + 16 * j);
  p->v[NV - 1] = _mm512_mask_loadu_ps(inf, tail, cp + 16 * (NV - 1));
}

template <int NV>
STEREO_TARGET_AVX512 inline void StoreCell(const Path<NV>& p, __mmask16 tail, float* dst) {
  #pragma GCC unroll 16
  for (int j = 0; j < NV - 1; ++j) _mm512_storeu_ps(dst + 16 * j, p.v[j]);
  _mm512_mask_storeu_ps(dst + 16 * (NV - 1), tail, p.v[NV - 1]);
}

// One step: p (the previous pixel's path, minimum mq in every lane) becomes the path at the
// pixel of costs cp, whose pair edge flags per disparity are er[k]; returns its minimum.
// Two operations fewer per vector than the general step, same bits: min(a + P1, b + P1) is
// min(a, b) + P1 (rounding is monotonic, so the smaller sum is the sum of the smaller term), and
// mq + P2 takes one of two values per step, added once and chosen per lane.
// The scan of the cells a step reads (ColumnSteps::scan_max): the running maximum of the
// computable costs (max(v, max) keeps max unless v is larger, as std::max) and whether a
// computable test failed. Lanes past nd load as 0 and count as computable, as in ScanCells.
struct CellScan {
  __m512 max;
  __mmask16 all_ok;
};

template <int NV, bool Scan = false>
__attribute__((always_inline)) STEREO_TARGET_AVX512 inline __m512 StepRegisters(
    const float* cp, const uint8_t* er, __mmask16 tail, const StepPenalties& pen, __m512 mq, Path<NV>* p,
    CellScan* scan = nullptr) {
  const __m512 inf = _mm512_set1_ps(std::numeric_limits<float>::infinity());
  const __m512 p1a = _mm512_set1_ps(pen.p1_off), p1b = _mm512_set1_ps(pen.p1_on);
  const __m512 jump_a = _mm512_add_ps(mq, _mm512_set1_ps(pen.p2_off));
  const __m512 jump_b = _mm512_add_ps(mq, _mm512_set1_ps(pen.p2_on));
  Path<NV> next;
  #pragma GCC unroll 16
  for (int j = 0; j < NV; ++j) {
    const bool last = j == NV - 1;
    const __m128i flags = last ? _mm_maskz_loadu_epi8(tail, er + 16 * j)
                               : _mm_loadu_si128(reinterpret_cast<const __m128i*>(er + 16 * j));
    const __mmask16 edge = _mm_test_epi8_mask(flags, flags);
    const __m512 p1 = _mm512_mask_blend_ps(edge, p1a, p1b);
    const __m512 jump = _mm512_mask_blend_ps(edge, jump_a, jump_b);
    const __m512i cur = _mm512_castps_si512(p->v[j]);
    const __m512i before = _mm512_castps_si512(j > 0 ? p->v[j - 1] : inf);
    const __m512i after = _mm512_castps_si512(last ? inf : p->v[j + 1]);
    const __m512 down = _mm512_castsi512_ps(_mm512_alignr_epi32(cur, before, 15));  // lq[k - 1]
    const __m512 up = _mm512_castsi512_ps(_mm512_alignr_epi32(after, cur, 1));      // lq[k + 1]
    __m512 best = _mm512_min_ps(p->v[j], _mm512_add_ps(_mm512_min_ps(down, up), p1));
    best = _mm512_min_ps(best, jump);
    const __m512 c = last ? _mm512_maskz_loadu_ps(tail, cp + 16 * j) : _mm512_loadu_ps(cp + 16 * j);
    if constexpr (Scan) {
      const __mmask16 ok = _mm512_cmp_ps_mask(_mm512_abs_ps(c), _mm512_set1_ps(FLT_MAX), _CMP_LT_OQ);
      scan->all_ok &= ok;
      scan->max = _mm512_mask_max_ps(scan->max, ok, c, scan->max);
    }
    const __m512 v = _mm512_sub_ps(_mm512_add_ps(c, best), mq);
    next.v[j] = last ? _mm512_mask_mov_ps(inf, tail, v) : v;
  }
  *p = next;
  return BroadcastMin(next);
}

// out = (((lr + rl) + tb) + bt) * 1/4 over one cell x of row r, stored in its nd lanes. Called
// from SweepRow itself, not from a lambda (a lambda has no target attribute, so a portable
// build's GCC could not inline it there: the paths left the registers for every call).
template <int NV>
STEREO_TARGET_AVX512 __attribute__((always_inline)) inline void StoreMean(const RowSweep& r, const Path<NV>& lr,
                                                                          const Path<NV>& rl, int x, __mmask16 tail) {
  const float* tb = r.top_down + static_cast<size_t>(x) * r.path;
  const float* bt = r.bottom_up + static_cast<size_t>(x) * r.path;
  float* out = r.cells + static_cast<size_t>(x) * r.nd;
  const __m512 quarter = _mm512_set1_ps(0.25f);
  #pragma GCC unroll 16
  for (int j = 0; j < NV; ++j) {
    const __mmask16 m = j == NV - 1 ? tail : static_cast<__mmask16>(0xffff);
    __m512 s = _mm512_add_ps(lr.v[j], rl.v[j]);
    s = _mm512_add_ps(s, _mm512_maskz_loadu_ps(m, tb + 16 * j));
    s = _mm512_add_ps(s, _mm512_maskz_loadu_ps(m, bt + 16 * j));
    _mm512_mask_storeu_ps(out + 16 * j, m, _mm512_mul_ps(s, quarter));
  }
}

// How far ahead the row sweeps fetch a cell, in pixels (8 for less CPU than 4 or none in
// alternated runs at KITTI size, D = 128).
constexpr int kRowAhead = 8;

// Both directions at once, as two independent chains (each step waits for its predecessor's
// minimum, so one chain alone leaves the core idle): left -> right at x = i and right -> left at
// x = w - 1 - i. Until they meet each stores its path in `left_right` (the left half holds
// left -> right, the right half right -> left); after that each finds the other's path of its
// pixel there and writes the mean. A cell is overwritten only after both have read its costs.
template <int NV>
STEREO_TARGET_AVX512 void SweepRow(const RowSweep& r) {
  const int nd = r.nd, w = r.w;
  const __mmask16 tail = nd % 16 == 0 ? static_cast<__mmask16>(0xffff)
                                      : static_cast<__mmask16>((1u << (nd % 16)) - 1);
  auto cell = [&](int x) { return r.cells + static_cast<size_t>(x) * nd; };
  auto saved = [&](int x) { return r.left_right + static_cast<size_t>(x) * nd; };
  auto penalties = [&](int hi) {  // the pair (hi - 1, hi)
    const int d1 = r.left_ex[hi];
    return StepPenalties{r.p1[d1], r.p1[d1 + 1], r.p2[d1], r.p2[d1 + 1]};
  };
  Path<NV> lr, rl, other;
  LoadCell(cell(0), tail, &lr);
  LoadCell(cell(w - 1), tail, &rl);
  __m512 lr_min = BroadcastMin(lr), rl_min = BroadcastMin(rl);
  const int cell_bytes = nd * static_cast<int>(sizeof(float));
  auto prefetch = [&](const float* p) {
    for (int b = 0; b < cell_bytes; b += 64) _mm_prefetch(reinterpret_cast<const char*>(p) + b, _MM_HINT_T0);
  };
  for (int i = 0; i < w; ++i) {
    const int xl = i, xr = w - 1 - i;  // left -> right is at xl, right -> left at xr
    // The steps wait for the cells they add (in a profile, at the load of a cell's last line), so
    // both chains fetch theirs kRowAhead pixels ahead.
    if (i + kRowAhead < w) prefetch(cell(xl + kRowAhead)), prefetch(cell(xr - kRowAhead));
    if (i > 0) {
      lr_min = StepRegisters(cell(xl), r.right_ex - xl, tail, penalties(xl), lr_min, &lr);
      rl_min = StepRegisters(cell(xr), r.right_ex - (xr + 1), tail, penalties(xr + 1), rl_min, &rl);
    }
    if (xl < xr) {
      StoreCell(lr, tail, saved(xl));
      StoreCell(rl, tail, saved(xr));
    } else if (xl == xr) {
      StoreMean(r, lr, rl, xl, tail);
    } else {
      LoadCell(saved(xl), tail, &other);
      StoreMean(r, lr, other, xl, tail);
      LoadCell(saved(xr), tail, &other);
      StoreMean(r, other, rl, xr, tail);
    }
  }
}

// One column's run: its path p (minimum m) through rows [0, s.rows), with the scan of its
// cells where Scan (row r's bounds noted at once: a failed test is rare).
template <int NV, bool Scan>
__attribute__((always_inline)) STEREO_TARGET_AVX512 inline __m512 StepColumnRow(const ColumnSteps& s, int r, int x,
                                                                                __mmask16 tail, __m512 m, Path<NV>* p,
                                                                                __m512* scan_max) {
  const int d1 = s.left_ey[r][x];
  const StepPenalties pen{s.p1[d1], s.p1[d1 + 1], s.p2[d1], s.p2[d1 + 1]};
  const float* cells = s.cells[r] + static_cast<size_t>(x) * s.nd;
  if constexpr (Scan) {
    CellScan scan{*scan_max, 0xffff};
    m = StepRegisters<NV, true>(cells, s.right_ey[r] - x, tail, pen, m, p, &scan);
    *scan_max = scan.max;
    if (scan.all_ok != 0xffff) {
      *s.scan_first[r] = std::min(*s.scan_first[r], x);
      *s.scan_last[r] = std::max(*s.scan_last[r], x);
      *s.scan_bad = true;
    }
  } else {
    m = StepRegisters(cells, s.right_ey[r] - x, tail, pen, m, p);
  }
  if (s.dst[r] != nullptr) {
    StoreCell(*p, tail, s.dst[r] + static_cast<size_t>(x) * s.path);
    s.dst_min[r][x] = _mm512_cvtss_f32(m);
  }
  return m;
}

template <int NV>
__attribute__((always_inline)) STEREO_TARGET_AVX512 inline void PrefetchColumn(const ColumnSteps& s, int r, int x) {
  const char* ahead = reinterpret_cast<const char*>(s.cells[r] + static_cast<size_t>(x) * s.nd);
  for (int b = 0; b < s.nd * static_cast<int>(sizeof(float)); b += 64) _mm_prefetch(ahead + b, _MM_HINT_T0);
}

template <int NV, bool Scan>
STEREO_TARGET_AVX512 void StepColumnsOf(const ColumnSteps& s) {
  const int nd = s.nd;
  const __mmask16 tail = nd % 16 == 0 ? static_cast<__mmask16>(0xffff)
                                      : static_cast<__mmask16>((1u << (nd % 16)) - 1);
  // One running maximum per column of a pair (max is exact: how they combine does not matter).
  __m512 max_a = _mm512_set1_ps(Scan ? *s.scan_max : 0.0f), max_b = max_a;
  // A column's path stays in registers through the run's rows, so only the rows that are kept
  // cost a store, and only the first a load. Each row's step waits for the row before, so two
  // columns (independent recursions) are stepped side by side to overlap their chains.
  int x = s.x0;
  for (; x + 1 < s.x1; x += 2) {
    Path<NV> a, b;
    LoadCell(s.src + static_cast<size_t>(x) * s.path, tail, &a);
    LoadCell(s.src + static_cast<size_t>(x + 1) * s.path, tail, &b);
    __m512 ma = _mm512_set1_ps(s.src_min[x]), mb = _mm512_set1_ps(s.src_min[x + 1]);
    for (int r = 0; r < s.rows; ++r) {
      // The run's rows are a volume row apart, one stream each: fetch two columns ahead.
      if (x + 3 < s.x1) PrefetchColumn<NV>(s, r, x + 2), PrefetchColumn<NV>(s, r, x + 3);
      ma = StepColumnRow<NV, Scan>(s, r, x, tail, ma, &a, &max_a);
      mb = StepColumnRow<NV, Scan>(s, r, x + 1, tail, mb, &b, &max_b);
    }
  }
  if (x < s.x1) {
    Path<NV> p;
    LoadCell(s.src + static_cast<size_t>(x) * s.path, tail, &p);
    __m512 m = _mm512_set1_ps(s.src_min[x]);
    for (int r = 0; r < s.rows; ++r) m = StepColumnRow<NV, Scan>(s, r, x, tail, m, &p, &max_a);
  }
  if (Scan) *s.scan_max = _mm512_reduce_max_ps(_mm512_max_ps(max_a, max_b));
}

template <int NV>
STEREO_TARGET_AVX512 void StepColumns(const ColumnSteps& s) {
  if (s.scan_max != nullptr) StepColumnsOf<NV, true>(s);
  else StepColumnsOf<NV, false>(s);
}

// One running maximum per vector of the cell, so that consecutive vectors do not wait for each
// other; max is exact, so how the lanes combine does not change the value. max(v, acc) keeps acc
// unless v is larger.
template <int NV>
STEREO_TARGET_AVX512 bool ScanCells(const float* cells, int nd, int x0, int x1, float* m, int* first, int* last) {
  const __m512 limit = _mm512_set1_ps(FLT_MAX);
  const __mmask16 tail = nd % 16 == 0 ? static_cast<__mmask16>(0xffff)
                                      : static_cast<__mmask16>((1u << (nd % 16)) - 1);
  __m512 acc[NV];
  #pragma GCC unroll 16
  for (int j = 0; j < NV; ++j) acc[j] = _mm512_set1_ps(*m);
  bool bad = false;
  for (int x = x0; x < x1; ++x) {
    const float* p = cells + static_cast<size_t>(x) * nd;
    __mmask16 all_ok = 0xffff;
    #pragma GCC unroll 16
    for (int j = 0; j < NV; ++j) {
      const bool last_block = j == NV - 1;
      const __m512 v = last_block ? _mm512_maskz_loadu_ps(tail, p + 16 * j) : _mm512_loadu_ps(p + 16 * j);
      const __mmask16 ok = _mm512_cmp_ps_mask(_mm512_abs_ps(v), limit, _CMP_LT_OQ);
      all_ok &= last_block ? static_cast<__mmask16>(ok | ~tail) : ok;
      acc[j] = _mm512_mask_max_ps(acc[j], ok, v, acc[j]);
    }
    if (all_ok != 0xffff) {
      *first = std::min(*first, x);
      *last = x;
      bad = true;
    }
  }
  #pragma GCC unroll 16
  for (int j = 1; j < NV; ++j) acc[0] = _mm512_max_ps(acc[0], acc[j]);
  *m = _mm512_reduce_max_ps(acc[0]);
  return bad;
}

constexpr ScanCellsFn kScanByVectors[] = {
    ScanCells<1>,  ScanCells<2>,  ScanCells<3>,  ScanCells<4>,  ScanCells<5>,  ScanCells<6>,
    ScanCells<7>,  ScanCells<8>,  ScanCells<9>,  ScanCells<10>, ScanCells<11>, ScanCells<12>,
    ScanCells<13>, ScanCells<14>, ScanCells<15>, ScanCells<16>};

constexpr ColumnStepsFn kColumnsByVectors[] = {
    StepColumns<1>,  StepColumns<2>,  StepColumns<3>,  StepColumns<4>,  StepColumns<5>,  StepColumns<6>,
    StepColumns<7>,  StepColumns<8>,  StepColumns<9>,  StepColumns<10>, StepColumns<11>, StepColumns<12>,
    StepColumns<13>, StepColumns<14>, StepColumns<15>, StepColumns<16>};

constexpr RowSweepFn kByVectors[] = {SweepRow<1>,  SweepRow<2>,  SweepRow<3>,  SweepRow<4>,
                                     SweepRow<5>,  SweepRow<6>,  SweepRow<7>,  SweepRow<8>,
                                     SweepRow<9>,  SweepRow<10>, SweepRow<11>, SweepRow<12>,
                                     SweepRow<13>, SweepRow<14>, SweepRow<15>, SweepRow<16>};

}  // namespace

StepFn StepAvx512() { return Step; }

ScanCellsFn ScanCellsAvx512(int nd) {
  if (nd < 1 || nd > 16 * 16) return nullptr;
  return kScanByVectors[(nd + 15) / 16 - 1];
}

RowSweepFn RowSweepAvx512(int nd) {
  if (nd < 1 || nd > 16 * 16) return nullptr;
  return kByVectors[(nd + 15) / 16 - 1];
}

ColumnStepsFn ColumnStepsAvx512(int nd) {
  if (nd < 1 || nd > 16 * 16) return nullptr;
  return kColumnsByVectors[(nd + 15) / 16 - 1];
}

}  // namespace stereo::aggregation::scanline_internal

STEREO_IGNORE_GCC105593_END

#else

namespace stereo::aggregation::scanline_internal {
StepFn StepAvx512() { return nullptr; }
RowSweepFn RowSweepAvx512(int) { return nullptr; }
ColumnStepsFn ColumnStepsAvx512(int) { return nullptr; }
ScanCellsFn ScanCellsAvx512(int) { return nullptr; }
}  // namespace stereo::aggregation::scanline_internal

#endif
