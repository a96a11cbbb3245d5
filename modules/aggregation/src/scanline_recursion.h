// Private to scanline.cc: the general (any D, any SIMD level) form of scanline's recursion over
// one pixel's path costs, its path rows and its per-frame context.
#pragma once

#if defined(__AVX2__)
#include <immintrin.h>
#endif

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
  scanline_internal::ScanCellsFn scan_simd = nullptr;  // and the scan for non-computable cells
};

// Minimum of n floats (min is exact, so the order does not matter).
inline float MinOf(const float* v, int n) {
  int k = 0;
  float m = v[0];
#if defined(__AVX2__)
  if (n >= 8) {
    __m256 lanes = _mm256_loadu_ps(v);
    for (k = 8; k + 8 <= n; k += 8) lanes = _mm256_min_ps(lanes, _mm256_loadu_ps(v + k));
    const __m128 h = _mm_min_ps(_mm256_castps256_ps128(lanes), _mm256_extractf128_ps(lanes, 1));
    const __m128 q = _mm_min_ps(h, _mm_movehl_ps(h, h));
    m = _mm_cvtss_f32(_mm_min_ss(q, _mm_shuffle_ps(q, q, 1)));
  }
#endif
  for (; k < n; ++k) m = std::min(m, v[k]);
  return m;
}

// One step of the recursion at p = (y, x) coming from q = p - r = (qy, qx): writes l (D values)
// from the path costs lq of q and the costs cp of p; returns min_k l[k] for the next step.
// lq and l point at element 0 of buffers padded with +inf at [-1] and [nd], so the +-1 neighbours
// need no bounds tests (min with +inf is a no-op). Arithmetic as in the reference order:
// l = (cp + min(lq, lq-+1 + P1, minq + P2)) - minq.
inline float Step(const Context2& c, int y, int x, int qy, int qx, const float* __restrict cp,
           const float* __restrict lq, float minq, float* __restrict l) {
  const uint8_t* er;
  int d1;
  if (qy == y) {
    const int hi = std::max(x, qx);
    d1 = c.left->ex[static_cast<size_t>(y) * c.w + hi];
    er = c.right_x->Row(y, hi, c.dmin);
  } else {
    const int ye = std::max(y, qy);
    d1 = c.left->ey[static_cast<size_t>(ye) * c.w + x];
    er = c.right_y->Row(ye, x, c.dmin);
  }
  const int nd = c.nd;
  const float p1_off = c.p1[d1], p1_on = c.p1[d1 + 1];
  const float p2_off = c.p2[d1], p2_on = c.p2[d1 + 1];
  if (c.step_simd != nullptr) return c.step_simd(cp, lq, minq, er, nd, {p1_off, p1_on, p2_off, p2_on}, l);
  float out_min = std::numeric_limits<float>::infinity();
  int k = 0;
#if defined(__AVX2__)
  const __m256 p1a = _mm256_set1_ps(p1_off), p1b = _mm256_set1_ps(p1_on);
  const __m256 p2a = _mm256_set1_ps(p2_off), p2b = _mm256_set1_ps(p2_on);
  const __m256 mq = _mm256_set1_ps(minq);
  __m256 lmin = _mm256_set1_ps(std::numeric_limits<float>::infinity());
  for (; k + 8 <= nd; k += 8) {
    int64_t bytes;
    std::memcpy(&bytes, er + k, 8);
    const __m256 edge = _mm256_castsi256_ps(_mm256_cmpgt_epi32(
        _mm256_cvtepu8_epi32(_mm_cvtsi64_si128(bytes)), _mm256_setzero_si256()));
    const __m256 p1 = _mm256_blendv_ps(p1a, p1b, edge), p2 = _mm256_blendv_ps(p2a, p2b, edge);
    __m256 m = _mm256_loadu_ps(lq + k);
    m = _mm256_min_ps(m, _mm256_add_ps(_mm256_loadu_ps(lq + k - 1), p1));
    m = _mm256_min_ps(m, _mm256_add_ps(_mm256_loadu_ps(lq + k + 1), p1));
    m = _mm256_min_ps(m, _mm256_add_ps(mq, p2));
    const __m256 v = _mm256_sub_ps(_mm256_add_ps(_mm256_loadu_ps(cp + k), m), mq);
    _mm256_storeu_ps(l + k, v);
    lmin = _mm256_min_ps(lmin, v);
  }
  if (k > 0) {
    const __m128 h = _mm_min_ps(_mm256_castps256_ps128(lmin), _mm256_extractf128_ps(lmin, 1));
    const __m128 q = _mm_min_ps(h, _mm_movehl_ps(h, h));
    out_min = _mm_cvtss_f32(_mm_min_ss(q, _mm_shuffle_ps(q, q, 1)));
  }
#endif
  for (; k < nd; ++k) {
    const bool on = er[k] != 0;
    const float p1 = on ? p1_on : p1_off, p2 = on ? p2_on : p2_off;
    float m = lq[k];
    m = std::min(m, lq[k - 1] + p1);
    m = std::min(m, lq[k + 1] + p1);
    m = std::min(m, minq + p2);
    l[k] = cp[k] + m - minq;
    out_min = std::min(out_min, l[k]);
  }
  return out_min;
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

}  // namespace stereo::aggregation::scanline_internal
