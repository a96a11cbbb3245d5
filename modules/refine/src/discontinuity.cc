#include "stereo/refine/discontinuity.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <vector>

#include "refine_util.h"
#include "stereo/core/disparity_map.h"
#include "stereo/base/error.h"
#include "stereo/base/parallel.h"
#include "stereo/base/simd_kernel.h"
#include "stereo/core/simd.h"

#ifdef STEREO_SIMD_X86
#include <immintrin.h>

#include "round_half_away_avx512.h"
#endif

namespace stereo::refine {
namespace {

// Rows per ParallelFor chunk of the two passes (fixed, so results never depend on threads): each
// chunk also runs the horizontal pass of the row above and below it, so larger chunks repeat less.
constexpr int kPassRows = 32;

#ifdef STEREO_SIMD_X86
STEREO_IGNORE_GCC105593_BEGIN

// Lanes holding a finite value (DisparityMap::IsValid).
STEREO_TARGET_AVX512 inline __mmask16 Finite(__m512 v) {
  return _mm512_cmp_ps_mask(_mm512_abs_ps(v), _mm512_set1_ps(std::numeric_limits<float>::infinity()), _CMP_LT_OQ);
}

// Lanes where neighbour e is a candidate for d (AdjustRow's is_candidate).
STEREO_TARGET_AVX512 inline __mmask16 Candidate(__m512 d, __m512 e, __m512 limit) {
  return Finite(e) & _mm512_cmp_ps_mask(_mm512_abs_ps(_mm512_sub_ps(e, d)), limit, _CMP_GT_OQ);
}

// AdjustRow's edge pixels, 16 per step, into out (ascending x; returns their count): a finite
// d with a neighbour e that is finite and |e - d| > threshold, the float difference of the
// scalar test (ordered compares, so NaN fails them as it fails the scalar ones). Along x
// (horizontal) the neighbours are row[x -+ 1], else before[x] and after[x] (null: none).
STEREO_TARGET_AVX512 int EdgePixelsAvx512(float threshold, bool horizontal, int width, const float* row,
                                          const float* before, const float* after, int* out) {
  const __m512 none = _mm512_set1_ps(DisparityMap::kInvalid);
  const __m512 limit = _mm512_set1_ps(threshold);
  const __m512i lane = _mm512_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15);
  int count = 0;
  __m512 previous = none;  // the block before (column -1: none)
  for (int x = 0; x < width; x += 16) {
    const __mmask16 lanes = simd::FirstLanes16(width - x);
    const __m512 d = _mm512_mask_loadu_ps(none, lanes, row + x);
    __m512 e0, e1;
    if (horizontal) {
      e0 = _mm512_castsi512_ps(_mm512_alignr_epi32(_mm512_castps_si512(d), _mm512_castps_si512(previous), 15));
      e1 = _mm512_mask_loadu_ps(none, simd::FirstLanes16(width - 1 - x), row + x + 1);
      previous = d;
    } else {
      e0 = before != nullptr ? _mm512_mask_loadu_ps(none, lanes, before + x) : none;
      e1 = after != nullptr ? _mm512_mask_loadu_ps(none, lanes, after + x) : none;
    }
    const __mmask16 edges = lanes & Finite(d) & (Candidate(d, e0, limit) | Candidate(d, e1, limit));
    _mm512_mask_compressstoreu_epi32(out + count, edges, _mm512_add_epi32(_mm512_set1_epi32(x), lane));
    count += __builtin_popcount(edges);
  }
  return count;
}

// Lanes whose value v rounds (half away from zero) into the volume's range [lowest, beyond):
// the scalar lookup's test on round(v) - min_disparity, with the range's ends exact in float
// (VectorEdgesFit). *cell gets the lane's cell offset x * num + k (valid lanes only).
STEREO_TARGET_AVX512 inline __mmask16 InRange(__m512 v, __m512i cells_x, __m512 lowest, __m512 beyond,
                                              __m512i vmin, __m512i* cell) {
  const __m512 rounded = internal::RoundHalfAwayAvx512(v);
  const __mmask16 inside = _mm512_cmp_ps_mask(rounded, lowest, _CMP_GE_OQ) & _mm512_cmp_ps_mask(rounded, beyond, _CMP_LT_OQ);
  *cell = _mm512_add_epi32(cells_x, _mm512_sub_epi32(_mm512_cvttps_epi32(rounded), vmin));
  return inside;
}

// AdjustRow's moves for its edge pixels edges[0, num_edges) of a float volume (row_costs: the
// row's cells), 16 edges per step: the neighbours and the costs by gathers, the same choice as
// the scalar loop (the own cost, or the worst value when it lies outside the range, then side
// -1, then side +1, each taken only when strictly better; costs compared in float, which orders
// them as the scalar double compare does: every value, the worst included, is a float), the
// moved values scattered into out (the edges are distinct columns).
STEREO_TARGET_AVX512 void AdjustEdgesAvx512(float threshold, const float* row_costs, int num, int min_disparity,
                                            bool lower_is_better, float worst, bool horizontal, int width,
                                            const float* row, const float* before, const float* after,
                                            const int* edges, int num_edges, float* out) {
  const __m512 none = _mm512_set1_ps(DisparityMap::kInvalid);
  const __m512 limit = _mm512_set1_ps(threshold);
  const __m512 lowest = _mm512_set1_ps(static_cast<float>(min_disparity));
  const __m512 beyond = _mm512_set1_ps(static_cast<float>(min_disparity + num));
  const __m512i vmin = _mm512_set1_epi32(min_disparity);
  const __m512i vnum = _mm512_set1_epi32(num);
  const __m512i ones = _mm512_set1_epi32(1);
  const __m512 vworst = _mm512_set1_ps(worst);
  for (int i = 0; i < num_edges; i += 16) {
    const __mmask16 lanes = simd::FirstLanes16(num_edges - i);
    const __m512i xs = _mm512_maskz_loadu_epi32(lanes, edges + i);
    const __m512 d = _mm512_mask_i32gather_ps(none, lanes, xs, row, 4);
    __m512 e0 = none, e1 = none;
    if (horizontal) {
      const __mmask16 left = _mm512_mask_cmpgt_epi32_mask(lanes, xs, _mm512_setzero_si512());
      const __mmask16 right = _mm512_mask_cmplt_epi32_mask(lanes, xs, _mm512_set1_epi32(width - 1));
      e0 = _mm512_mask_i32gather_ps(none, left, _mm512_sub_epi32(xs, ones), row, 4);
      e1 = _mm512_mask_i32gather_ps(none, right, _mm512_add_epi32(xs, ones), row, 4);
    } else {
      if (before != nullptr) e0 = _mm512_mask_i32gather_ps(none, lanes, xs, before, 4);
      if (after != nullptr) e1 = _mm512_mask_i32gather_ps(none, lanes, xs, after, 4);
    }
    const __m512i cells_x = _mm512_mullo_epi32(xs, vnum);
    __m512i cell_d, cell0, cell1;
    const __mmask16 in0 = lanes & Candidate(d, e0, limit) & InRange(e0, cells_x, lowest, beyond, vmin, &cell0);
    const __mmask16 in1 = lanes & Candidate(d, e1, limit) & InRange(e1, cells_x, lowest, beyond, vmin, &cell1);
    if ((in0 | in1) == 0) continue;
    const __mmask16 own = (in0 | in1) & InRange(d, cells_x, lowest, beyond, vmin, &cell_d);
    const __m512 c_own = _mm512_mask_i32gather_ps(vworst, own, cell_d, row_costs, 4);
    const __m512 c0 = _mm512_mask_i32gather_ps(vworst, in0, cell0, row_costs, 4);
    const __m512 c1 = _mm512_mask_i32gather_ps(vworst, in1, cell1, row_costs, 4);
    const __mmask16 better0 = in0 & (lower_is_better ? _mm512_cmp_ps_mask(c0, c_own, _CMP_LT_OQ)
                                                     : _mm512_cmp_ps_mask(c0, c_own, _CMP_GT_OQ));
    const __m512 best = _mm512_mask_blend_ps(better0, c_own, c0);
    const __mmask16 better1 = in1 & (lower_is_better ? _mm512_cmp_ps_mask(c1, best, _CMP_LT_OQ)
                                                     : _mm512_cmp_ps_mask(c1, best, _CMP_GT_OQ));
    const __m512 moved = _mm512_mask_blend_ps(better1, _mm512_mask_blend_ps(better0, d, e0), e1);
    _mm512_mask_i32scatter_ps(out, better0 | better1, xs, moved, 4);
  }
}

STEREO_IGNORE_GCC105593_END
#endif

// Whether AdjustEdgesAvx512 takes this float volume: the range's ends exact in float, a row's
// cell offsets in int32.
bool VectorEdgesFit(const CostVolume& cost) {
  const long long lo = cost.min_disparity(), hi = lo + cost.num_disparities();
  return lo >= -(1LL << 24) && hi <= (1LL << 24) &&
         static_cast<long long>(cost.width()) * cost.num_disparities() < (1LL << 31);
}

// One row of one pass: out = row with its edge pixels moved (see discontinuity.h). Along x
// (dx != 0) the neighbours are row[x -+ 1]; along y `before` / `after` hold the rows above and
// below (null outside the image). `edges` is scratch.
void AdjustRow(float threshold, const CostVolume& cost, int dx, int y, const float* row, const float* before,
               const float* after, float* out, std::vector<int>* edges_buffer) {
  const int width = cost.width();
  const bool lower_is_better = cost.polarity() == Polarity::kCost;
  const double worst = cost.WorstValue();
  auto better = [&](double a, double b) { return lower_is_better ? a < b : a > b; };
  const float* f32 = cost.type() == CostType::kF32 ? cost.data<float>() : nullptr;
  // Cost of pixel (x, y) at float disparity d; nullopt-like `false` when outside the volume.
  auto lookup = [&](int x, float d, double* value) {
    const double k = static_cast<double>(internal::RoundHalfAway(d)) - cost.min_disparity();
    if (!(k >= 0.0 && k < cost.num_disparities())) return false;
    *value = f32 != nullptr  // the usual float volume: a direct read (Get converts per type)
                 ? f32[(static_cast<size_t>(y) * width + x) * cost.num_disparities() + static_cast<size_t>(k)]
                 : cost.Get(y, x, static_cast<int>(k));
    return true;
  };
  // Whether neighbour value e makes p (value d) an edge pixel with e as a candidate.
  auto is_candidate = [&](float d, float e) {
    return DisparityMap::IsValid(e) && std::fabs(e - d) > threshold;
  };
  // Neighbour values along the pass, NaN (never a candidate) outside the image.
  auto neighbour = [&](int x, int side) {
    if (dx != 0) {
      const int nx = x + side;
      return nx >= 0 && nx < width ? row[nx] : DisparityMap::kInvalid;
    }
    const float* r = side < 0 ? before : after;
    return r != nullptr ? r[x] : DisparityMap::kInvalid;
  };
  std::copy(row, row + width, out);
  // Edge pixels of the row (a valid pixel with a candidate neighbour): only they read the cost
  // volume, so they are listed first and their cells prefetched a few list entries ahead
  // (most pixels are no edge, and a prefetch per pixel would fetch their cells for nothing).
  std::vector<int>& edges = *edges_buffer;
#ifdef STEREO_SIMD_X86
  if (ActiveSimd() == SimdLevel::kAvx512) {
    edges.resize(width);
    edges.resize(EdgePixelsAvx512(threshold, dx != 0, width, row, before, after, edges.data()));
  } else
#endif
  {
    edges.clear();
    for (int x = 0; x < width; ++x) {
      const float d = row[x];
      if (!DisparityMap::IsValid(d)) continue;
      if (is_candidate(d, neighbour(x, -1)) || is_candidate(d, neighbour(x, 1))) edges.push_back(x);
    }
  }
  auto prefetch = [&](int x) {
    const float d = row[x];
    internal::PrefetchCost(f32, cost, y, x, d);
    for (int side : {-1, 1}) {
      const float e = neighbour(x, side);
      if (is_candidate(d, e)) internal::PrefetchCost(f32, cost, y, x, e);
    }
  };
  const int num_edges = static_cast<int>(edges.size());
  if (f32 != nullptr) {
    for (int i = 0; i < std::min(num_edges, internal::kPrefetchAhead); ++i) prefetch(edges[i]);
  }
#ifdef STEREO_SIMD_X86
  if (f32 != nullptr && ActiveSimd() == SimdLevel::kAvx512 && VectorEdgesFit(cost)) {
    // 16 edges per step, the cells of the edges kPrefetchAhead on prefetched 16 at a time.
    const float* row_costs = f32 + static_cast<size_t>(y) * width * cost.num_disparities();
    for (int i = 0; i < num_edges; i += 16) {
      for (int j = i + internal::kPrefetchAhead; j < std::min(num_edges, i + 16 + internal::kPrefetchAhead); ++j) {
        prefetch(edges[j]);
      }
      AdjustEdgesAvx512(threshold, row_costs, cost.num_disparities(), cost.min_disparity(), lower_is_better,
                        static_cast<float>(worst), dx != 0, width, row, before, after, edges.data() + i,
                        std::min(16, num_edges - i), out);
    }
    return;
  }
#endif
  for (int i = 0; i < num_edges; ++i) {
    if (f32 != nullptr && i + internal::kPrefetchAhead < num_edges) prefetch(edges[i + internal::kPrefetchAhead]);
    const int x = edges[i];
    const float d = row[x];
    // p's own cost is needed only against a candidate inside the range: read then.
    bool have_own = false;
    bool found = false;
    double best = 0.0;
    float best_d = d;
    for (int side : {-1, 1}) {
      const float e = neighbour(x, side);
      if (!is_candidate(d, e)) continue;
      double c;
      if (!lookup(x, e, &c)) continue;
      if (!have_own) {
        if (!lookup(x, d, &best)) best = worst;
        have_own = true;
      }
      if (better(c, best)) {
        best = c;
        best_d = e;
        found = true;
      }
    }
    if (found) out[x] = best_d;
  }
}

}  // namespace

void AdjustDiscontinuities(const DiscontinuityOptions& options, const CostVolume& cost,
                           cv::Mat* disparity) {
  DiscontinuityBuffers buffers;
  AdjustDiscontinuities(options, cost, disparity, &buffers);
}

void AdjustDiscontinuities(const DiscontinuityOptions& options, const CostVolume& cost,
                           cv::Mat* disparity, DiscontinuityBuffers* buffers) {
  const std::string stage = "discontinuity";
  ThrowIfInvalid(options, stage);
  internal::CheckDisparityMat(*disparity, stage, "disparity");
  if (cost.empty()) throw InvalidArgument(stage + ": the cost volume is empty; a cost stage must run first");
  if (cost.width() != disparity->cols || cost.height() != disparity->rows) {
    throw InvalidArgument(stage + ": cost volume is " + std::to_string(cost.width()) + "x" +
                          std::to_string(cost.height()) + ", disparity is " +
                          std::to_string(disparity->cols) + "x" + std::to_string(disparity->rows));
  }
  // Both passes in one sweep per chunk of rows: the horizontal pass of row y, then the vertical
  // pass of row y - 1 (it needs the horizontal rows y - 2 .. y), so the vertical pass reads the
  // cost cells of pixels whose curves the horizontal pass touched a row earlier (in cache; as a
  // second whole-image pass it fetched them from memory again). A chunk runs the horizontal pass
  // of its neighbour rows itself (row by row the same result as the whole-image pass).
  cv::Mat& vertical = buffers->vertical;
  vertical.create(disparity->rows, disparity->cols, CV_32FC1);
  const int width = disparity->cols, height = disparity->rows;
  const float threshold = options.edge_threshold;
  ParallelFor(0, height, kPassRows, [&](int y_begin, int y_end) {
    const int first = std::max(0, y_begin - 1), last = std::min(height - 1, y_end);  // horizontal rows
    // Kept per thread: a fresh buffer of this size per chunk would be mapped and zeroed anew.
    thread_local std::vector<float> horizontal;
    thread_local std::vector<int> edges;
    horizontal.resize(static_cast<size_t>(last - first + 1) * width);
    auto h = [&](int y) { return horizontal.data() + static_cast<size_t>(y - first) * width; };
    auto vertical_row = [&](int y) {
      AdjustRow(threshold, cost, 0, y, h(y), y > 0 ? h(y - 1) : nullptr, y + 1 < height ? h(y + 1) : nullptr,
                vertical.ptr<float>(y), &edges);
    };
    for (int y = first; y <= last; ++y) {
      AdjustRow(threshold, cost, 1, y, disparity->ptr<float>(y), nullptr, nullptr, h(y), &edges);
      if (y - 1 >= y_begin) vertical_row(y - 1);
    }
    if (last == y_end - 1) vertical_row(last);  // the image's last row: no row below
  });
  vertical.copyTo(*disparity);
}

void DiscontinuityStage::Run(const Context&, StereoFrame* frame) const {
  std::lock_guard<std::mutex> lock(mutex_);
  AdjustDiscontinuities(options_, frame->cost, &frame->disparity.values, &buffers_);
}

}  // namespace stereo::refine
