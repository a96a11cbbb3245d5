// Cross-based aggregation in place, line by line on the pixel-major volume (disparity innermost).
//
// One pass = two stages, each along lines of one direction (rows for horizontal segments, columns
// for vertical ones):
//   stage 1 sums every cell's own segment of values (weight 1 when computable) into a float sum,
//           written back into the cell, plus the summed weight in a small count volume;
//   stage 2 sums those sums and counts over the other direction's segment and writes the mean.
// A line is handled by one worker: first the prefix sums of all its cells for all D disparities
// at once (D innermost, so the adds vectorise), then every cell's segment sum as the difference
// of two prefix entries. Each line is read completely before it is written, so the stages run in
// place and the only volume-sized temporary is the count volume (1 or 2 bytes per cell).
// Prefix entries pair (sum, count) in doubles, so one 16-byte load gives both. The sums are
// accumulated in double in a fixed order (x along rows, y down columns) exactly as the earlier
// slice-wise implementation did, so the results are bit-identical to it and independent of the
// thread count (each line is independent; the split is by fixed grains). Where ActiveSimd() is
// avx512 the per-cell steps run in their AVX-512 forms (cbca_line.h): the same double operations
// per disparity, so the same bits.
#include "stereo/aggregation/cbca.h"

#if defined(__AVX2__)
#include <immintrin.h>
#endif

#include <algorithm>
#include <cfloat>
#include <cstdint>
#include <cstring>
#include <memory>
#include <vector>

#include "stereo/base/error.h"
#include "stereo/base/parallel.h"
#include "cbca_line.h"
#include "cbca_planes.h"
#include "stereo/core/simd.h"
#include "volume_access.h"

namespace stereo::aggregation {

bool CbcaOptions::IsValid(std::string* error) const {
  return Schema().Check(*this, error) && arms().IsValid(error);
}

CrossArmOptions CbcaOptions::arms() const {
  CrossArmOptions a;
  a.l1 = l1;
  a.l2 = l2;
  a.tau1 = tau1;
  a.tau2 = tau2;
  return a;
}

namespace {

constexpr int kRowGrain = 4;     // rows per ParallelFor chunk
constexpr int kColumnGrain = 8;  // columns per ParallelFor chunk
constexpr int16_t kNoArm = INT16_MAX;  // right-image arm where x - d leaves the image

// Arms of both images for one direction pair (left/right or up/down), as seen from a left pixel:
//   near(y, x): the left image's arms at (x, y);
//   far(y, j): the right image's arms at (y, x - d) for j = W - 1 - x + d + offset (reversed, so
//   consecutive disparities of one pixel are consecutive in memory), kNoArm outside the image or
//   when the right image is not used.
struct ArmPair {
  int w = 0, stride = 0, offset = 0;
  std::vector<int16_t> near_lo, near_hi;  // H x W
  std::vector<int16_t> far_lo, far_hi;    // H x stride

  // Fills the vectors, keeping their capacity (a stage reuses one ArmPair from frame to frame).
  void Build(const cv::Mat& left_lo, const cv::Mat& left_hi, const cv::Mat* right_lo,
             const cv::Mat* right_hi, int dmin, int nd) {
    const int h = left_lo.rows;
    w = left_lo.cols;
    // j = W - 1 - x + dmin + k over x in [0, W), k in [0, nd).
    const int j_min = std::min(0, dmin), j_max = std::max(w - 1, w - 2 + dmin + nd);
    offset = -j_min;
    stride = j_max - j_min + 1;
    near_lo.resize(static_cast<size_t>(w) * h);
    near_hi.resize(near_lo.size());
    far_lo.assign(static_cast<size_t>(stride) * h, kNoArm);
    far_hi.assign(far_lo.size(), kNoArm);
    for (int y = 0; y < h; ++y) {
      std::memcpy(&near_lo[static_cast<size_t>(y) * w], left_lo.ptr<int16_t>(y), w * sizeof(int16_t));
      std::memcpy(&near_hi[static_cast<size_t>(y) * w], left_hi.ptr<int16_t>(y), w * sizeof(int16_t));
      if (right_lo == nullptr) continue;
      const int16_t* rl = right_lo->ptr<int16_t>(y);
      const int16_t* rh = right_hi->ptr<int16_t>(y);
      int16_t* fl = &far_lo[static_cast<size_t>(y) * stride + offset + w - 1];
      int16_t* fh = &far_hi[static_cast<size_t>(y) * stride + offset + w - 1];
      for (int xr = 0; xr < w; ++xr) {
        fl[-xr] = rl[xr];
        fh[-xr] = rh[xr];
      }
    }
  }
  // Far arms of left pixel (x, y) at disparity index k are at FarLo(y, x, dmin)[k].
  const int16_t* FarLo(int y, int x, int dmin) const {
    return &far_lo[static_cast<size_t>(y) * stride + offset + w - 1 - x + dmin];
  }
  const int16_t* FarHi(int y, int x, int dmin) const {
    return &far_hi[static_cast<size_t>(y) * stride + offset + w - 1 - x + dmin];
  }
};

// Per-thread buffers of one line. Prefix entry p (the sums of cells [0, p)) lives in ring slot
// p & mask: a cell's segment reaches at most `reach` cells either way, so 2 * reach + 2 entries
// are live at a time and the ring stays in L2 however long the line is.
struct LineScratch {
  std::vector<double> ring;      // [(slot * nd + k) * 2] = sum, [+ 1] = count
  std::vector<double> ring2;     // the second stage's ring of a fused pass
  std::vector<float> mean;       // one cell's stage-2 means in a fused pass
  // Ring offsets (doubles) of a cell's two entries per k, for the last reach + 1 cells (a fused
  // pass reuses a cell's offsets reach cells later), each block off_stride long.
  std::vector<int32_t> off_lo, off_hi;
  int mask = 0, off_stride = 0, off_cells = 0;
  const cbca_internal::LineKernels* simd = nullptr;  // AVX-512 cell steps, null: the inline ones
  void Resize(int reach, int nd) {
    int slots = 1;
    while (slots < 2 * reach + 2) slots *= 2;
    mask = slots - 1;
    ring.resize(static_cast<size_t>(slots) * nd * 2);
    ring2.resize(ring.size());
    mean.resize(nd);
    off_stride = nd + 8;
    off_cells = reach + 1;
    off_lo.resize(static_cast<size_t>(off_stride) * off_cells);
    off_hi.resize(off_lo.size());
  }
  int32_t* OffLo(int i) { return &off_lo[static_cast<size_t>(i % off_cells) * off_stride]; }
  int32_t* OffHi(int i) { return &off_hi[static_cast<size_t>(i % off_cells) * off_stride]; }
};

LineScratch& ThreadScratch() {
  static thread_local LineScratch scratch;
  return scratch;
}

// A column's next cells lie a whole image row apart, beyond the hardware prefetchers, and each
// prefix entry otherwise waits for its cell (and count) from memory: fetch them this many cells
// ahead.
constexpr int kPrefetchCells = 8;
template <typename CountT>
inline void PrefetchCell(const float* cells, const CountT* counts, size_t cell, int nd) {
  const char* c = reinterpret_cast<const char*>(cells + cell);
  for (size_t b = 0; b < nd * sizeof(float); b += 64) __builtin_prefetch(c + b);
  const char* n = reinterpret_cast<const char*>(counts + cell);
  for (size_t b = 0; b < nd * sizeof(CountT); b += 64) __builtin_prefetch(n + b);
}

// Prefix entry `next` = entry `prev` + cell c (nd values; weight 1 when computable).
inline void AddValues(const float* __restrict c, const double* __restrict prev,
                      double* __restrict next, int nd) {
  int k = 0;
#if defined(__AVX2__)
  const __m128 hi = _mm_set1_ps(FLT_MAX), lo = _mm_set1_ps(-FLT_MAX), one = _mm_set1_ps(1.0f);
  for (; k + 2 <= nd; k += 2) {
    // Two floats via movq (an unaligned 64-bit load; _mm_load_sd would read them as a double
    // that need not be 8-byte aligned, which UBSan rightly flags).
    __m128 v = _mm_castsi128_ps(_mm_loadl_epi64(reinterpret_cast<const __m128i*>(c + k)));
    // NaN, +-FLT_MAX and +-inf weigh 0 and add +0.0, as the scalar rule does.
    const __m128 ok = _mm_and_ps(_mm_cmplt_ps(v, hi), _mm_cmpgt_ps(v, lo));
    const __m128d vd = _mm_cvtps_pd(_mm_and_ps(v, ok)), wd = _mm_cvtps_pd(_mm_and_ps(ok, one));
    _mm_storeu_pd(next + 2 * k, _mm_add_pd(_mm_loadu_pd(prev + 2 * k), _mm_unpacklo_pd(vd, wd)));
    _mm_storeu_pd(next + 2 * k + 2,
                  _mm_add_pd(_mm_loadu_pd(prev + 2 * k + 2), _mm_unpackhi_pd(vd, wd)));
  }
#endif
  cbca_internal::AddValuesFrom(k, c, prev, next, nd);
}

// Prefix entry `next` = entry `prev` + stage-1 sums c and counts n. A stage-1 sum of an empty
// segment is +0.0, so adding it unconditionally is exact.
template <typename CountT>
inline void AddSums(const float* __restrict c, const CountT* __restrict n,
                    const double* __restrict prev, double* __restrict next, int nd) {
  int k = 0;
#if defined(__AVX2__)
  for (; k + 4 <= nd; k += 4) {
    __m128i n4;
    if constexpr (sizeof(CountT) == 1) {
      int32_t bytes;
      std::memcpy(&bytes, n + k, 4);
      n4 = _mm_cvtepu8_epi32(_mm_cvtsi32_si128(bytes));
    } else {
      n4 = _mm_cvtepu16_epi32(_mm_loadl_epi64(reinterpret_cast<const __m128i*>(n + k)));
    }
    const __m256d v = _mm256_cvtps_pd(_mm_loadu_ps(c + k)), w = _mm256_cvtepi32_pd(n4);
    // unpack pairs lanes as (k, k+2 | k+1, k+3); the 128-bit halves are stored where they belong.
    const __m256d lo = _mm256_unpacklo_pd(v, w), hi = _mm256_unpackhi_pd(v, w);
    const __m128d p0 = _mm256_castpd256_pd128(lo), p1 = _mm256_castpd256_pd128(hi);
    const __m128d p2 = _mm256_extractf128_pd(lo, 1), p3 = _mm256_extractf128_pd(hi, 1);
    _mm_storeu_pd(next + 2 * k, _mm_add_pd(_mm_loadu_pd(prev + 2 * k), p0));
    _mm_storeu_pd(next + 2 * k + 2, _mm_add_pd(_mm_loadu_pd(prev + 2 * k + 2), p1));
    _mm_storeu_pd(next + 2 * k + 4, _mm_add_pd(_mm_loadu_pd(prev + 2 * k + 4), p2));
    _mm_storeu_pd(next + 2 * k + 6, _mm_add_pd(_mm_loadu_pd(prev + 2 * k + 6), p3));
  }
#endif
  cbca_internal::AddSumsFrom(k, c, n, prev, next, nd);
}

// Ring offsets of entries (i - lo) and (i + hi + 1) for every k, where lo = min(lo0, far_lo[k]),
// hi = min(hi0, far_hi[k]).
inline void SegmentOffsets(int i, int lo0, int hi0, const int16_t* __restrict far_lo,
                           const int16_t* __restrict far_hi, int nd, int ring_mask,
                           int32_t* __restrict off_lo, int32_t* __restrict off_hi) {
  int k = 0;
#if defined(__AVX2__)
  const int row = 2 * nd;
  const __m128i lo0v = _mm_set1_epi16(static_cast<int16_t>(lo0));
  const __m128i hi0v = _mm_set1_epi16(static_cast<int16_t>(hi0));
  const __m128i iv = _mm_set1_epi32(i), i1v = _mm_set1_epi32(i + 1);
  const __m128i maskv = _mm_set1_epi32(ring_mask), rowv = _mm_set1_epi32(row);
  __m128i col = _mm_setr_epi32(0, 2, 4, 6);
  const __m128i col_step = _mm_set1_epi32(8);
  for (; k + 8 <= nd; k += 8) {
    const __m128i lo8 = _mm_min_epi16(_mm_loadu_si128(reinterpret_cast<const __m128i*>(far_lo + k)), lo0v);
    const __m128i hi8 = _mm_min_epi16(_mm_loadu_si128(reinterpret_cast<const __m128i*>(far_hi + k)), hi0v);
    for (int half = 0; half < 2; ++half) {
      const __m128i lo4 = _mm_cvtepi16_epi32(half ? _mm_srli_si128(lo8, 8) : lo8);
      const __m128i hi4 = _mm_cvtepi16_epi32(half ? _mm_srli_si128(hi8, 8) : hi8);
      const __m128i a = _mm_and_si128(_mm_sub_epi32(iv, lo4), maskv);
      const __m128i b = _mm_and_si128(_mm_add_epi32(i1v, hi4), maskv);
      _mm_storeu_si128(reinterpret_cast<__m128i*>(off_lo + k + 4 * half),
                       _mm_add_epi32(_mm_mullo_epi32(a, rowv), col));
      _mm_storeu_si128(reinterpret_cast<__m128i*>(off_hi + k + 4 * half),
                       _mm_add_epi32(_mm_mullo_epi32(b, rowv), col));
      col = _mm_add_epi32(col, col_step);
    }
  }
#endif
  cbca_internal::SegmentOffsetsFrom(k, i, lo0, hi0, far_lo, far_hi, nd, ring_mask, off_lo, off_hi);
}

#if defined(__AVX2__)
// Segment pairs (sum, count) of disparities k..k+3 as ring entry pair at off_hi minus the one at
// off_lo: p0 = (s_k, n_k, s_k+1, n_k+1), p1 = (s_k+2, n_k+2, s_k+3, n_k+3).
inline void Segments4(const double* __restrict ring, const int32_t* __restrict off_lo,
                      const int32_t* __restrict off_hi, int k, __m256d* p0, __m256d* p1) {
  auto pair = [&](int j) {
    return _mm_sub_pd(_mm_loadu_pd(ring + off_hi[j]), _mm_loadu_pd(ring + off_lo[j]));
  };
  *p0 = _mm256_insertf128_pd(_mm256_castpd128_pd256(pair(k)), pair(k + 1), 1);
  *p1 = _mm256_insertf128_pd(_mm256_castpd128_pd256(pair(k + 2)), pair(k + 3), 1);
}
#endif

// Stage-1 output of one cell from its segments: float sums and counts.
template <typename CountT>
void StoreSums(const double* __restrict ring, const int32_t* __restrict off_lo,
               const int32_t* __restrict off_hi, int nd, float* __restrict c,
               CountT* __restrict n) {
  int k = 0;
#if defined(__AVX2__)
  for (; k + 4 <= nd; k += 4) {
    __m256d p0, p1;
    Segments4(ring, off_lo, off_hi, k, &p0, &p1);
    // unpack gives lanes in the order k, k+2, k+1, k+3; the 32-bit shuffles restore it.
    const __m128 sf = _mm256_cvtpd_ps(_mm256_unpacklo_pd(p0, p1));
    _mm_storeu_ps(c + k, _mm_shuffle_ps(sf, sf, _MM_SHUFFLE(3, 1, 2, 0)));
    __m128i ni = _mm256_cvttpd_epi32(_mm256_unpackhi_pd(p0, p1));
    ni = _mm_shuffle_epi32(ni, _MM_SHUFFLE(3, 1, 2, 0));
    if constexpr (sizeof(CountT) == 1) {
      const int32_t packed = _mm_cvtsi128_si32(_mm_packus_epi16(_mm_packs_epi32(ni, ni), ni));
      std::memcpy(n + k, &packed, 4);
    } else {
      _mm_storel_epi64(reinterpret_cast<__m128i*>(n + k), _mm_packus_epi32(ni, ni));
    }
  }
#endif
  cbca_internal::StoreSumsFrom(k, ring, off_lo, off_hi, nd, c, n);
}

// Stage-2 output of one cell: means, `empty` where the count is 0.
void StoreMeans(const double* __restrict ring, const int32_t* __restrict off_lo,
                const int32_t* __restrict off_hi, int nd, float empty, float* __restrict c) {
  int k = 0;
#if defined(__AVX2__)
  const __m128 emptyv = _mm_set1_ps(empty), zero = _mm_setzero_ps();
  for (; k + 4 <= nd; k += 4) {
    __m256d p0, p1;
    Segments4(ring, off_lo, off_hi, k, &p0, &p1);
    const __m256d sum = _mm256_unpacklo_pd(p0, p1), count = _mm256_unpackhi_pd(p0, p1);
    // Double quotient rounded once to float, as static_cast<float>(sum / count); 0 / 0 lanes
    // are replaced by `empty`.
    const __m128 q = _mm256_cvtpd_ps(_mm256_div_pd(sum, count));
    const __m128 nonempty = _mm_cmpgt_ps(_mm256_cvtpd_ps(count), zero);
    const __m128 r = _mm_blendv_ps(emptyv, q, nonempty);
    _mm_storeu_ps(c + k, _mm_shuffle_ps(r, r, _MM_SHUFFLE(3, 1, 2, 0)));
  }
#endif
  cbca_internal::StoreMeansFrom(k, ring, off_lo, off_hi, nd, empty, c);
}

// The per-cell steps through the AVX-512 forms where the line's scratch holds them (same bits).
struct CellSteps {
  const cbca_internal::LineKernels* simd = nullptr;  // null: the inline forms above

  void Values(const float* c, const double* prev, double* next, int nd) const {
    if (simd != nullptr) simd->add_values(c, prev, next, nd);
    else AddValues(c, prev, next, nd);
  }
  template <typename CountT>
  void Sums(const float* c, const CountT* n, const double* prev, double* next, int nd) const {
    if (simd == nullptr) AddSums(c, n, prev, next, nd);
    else if constexpr (sizeof(CountT) == 1) simd->add_sums_u8(c, n, prev, next, nd);
    else simd->add_sums_u16(c, n, prev, next, nd);
  }
  void Offsets(int i, int lo0, int hi0, const int16_t* far_lo, const int16_t* far_hi, int nd,
               int ring_mask, int32_t* off_lo, int32_t* off_hi) const {
    if (simd != nullptr) simd->segment_offsets(i, lo0, hi0, far_lo, far_hi, nd, ring_mask, off_lo, off_hi);
    else SegmentOffsets(i, lo0, hi0, far_lo, far_hi, nd, ring_mask, off_lo, off_hi);
  }
  template <typename CountT>
  void StoreSegmentSums(const double* ring, const int32_t* off_lo, const int32_t* off_hi, int nd,
                        float* c, CountT* n) const {
    if (simd == nullptr) StoreSums(ring, off_lo, off_hi, nd, c, n);
    else if constexpr (sizeof(CountT) == 1) simd->store_sums_u8(ring, off_lo, off_hi, nd, c, n);
    else simd->store_sums_u16(ring, off_lo, off_hi, nd, c, n);
  }
  void StoreSegmentMeans(const double* ring, const int32_t* off_lo, const int32_t* off_hi, int nd,
                         float empty, float* c) const {
    if (simd != nullptr) simd->store_means(ring, off_lo, off_hi, nd, empty, c);
    else StoreMeans(ring, off_lo, off_hi, nd, empty, c);
  }
};

// One stage along one line of `len` cells: cell i holds nd floats at cells + i * step, its count
// at counts + i * step. Segment of cell i at disparity index k: [i - lo, i + hi] with
//   lo = min(near_lo[i * arm_step], (far_lo + i * far_step)[k]), hi likewise (far: the right
//   image's arms, reversed along k), all arms <= reach.
// Stage 1 (Final = false): cells hold values (weight = computable); writes float sums and counts.
// Stage 2 (Final = true): cells hold stage-1 sums, counts their counts; writes means, or `empty`
// where the support holds no computable cell.
// In place: cell i is written after the last prefix entry that reads it (entry i + 1) was made.
template <bool Final, typename CountT>
void LineStage(int len, int nd, float* cells, CountT* counts, size_t step, const int16_t* near_lo,
               const int16_t* near_hi, size_t arm_step, const int16_t* far_lo,
               const int16_t* far_hi, std::ptrdiff_t far_step, int reach, float empty,
               LineScratch* s) {
  const CellSteps steps{s->simd};
  double* __restrict ring = s->ring.data();
  int32_t* __restrict off_lo = s->OffLo(0);
  int32_t* __restrict off_hi = s->OffHi(0);
  const size_t row = static_cast<size_t>(nd) * 2;
  const int mask = s->mask;
  std::fill(ring, ring + row, 0.0);
  int made = 1;  // prefix entries [0, made) exist
  for (int i = 0; i < len; ++i) {
    for (const int need = std::min(len, i + reach + 1); made <= need; ++made) {
      const size_t cell = static_cast<size_t>(made - 1) * step;
      if (made + kPrefetchCells <= len) PrefetchCell(cells, counts, cell + kPrefetchCells * step, nd);
      const double* prev = ring + ((made - 1) & mask) * row;
      double* next = ring + (made & mask) * row;
      if (Final) steps.Sums(cells + cell, counts + cell, prev, next, nd);
      else steps.Values(cells + cell, prev, next, nd);
    }
    steps.Offsets(i, near_lo[i * arm_step], near_hi[i * arm_step], far_lo + i * far_step,
                   far_hi + i * far_step, nd, mask, off_lo, off_hi);
    const size_t cell = static_cast<size_t>(i) * step;
    if (Final) steps.StoreSegmentMeans(ring, off_lo, off_hi, nd, empty, cells + cell);
    else steps.StoreSegmentSums(ring, off_lo, off_hi, nd, cells + cell, counts + cell);
  }
}

// Stage 2 of one pass followed by stage 1 of the next along the same line (both use this
// direction's segments): cells hold stage-1 sums with their counts and end up holding the next
// pass's stage-1 sums and counts, as LineStage<true> then LineStage<false> would leave them.
// The means go straight into the second ring; cell j gets its new sums `reach` cells later,
// once the second ring reaches j + reach + 1, reusing the segment offsets computed for it (both
// rings map prefix entries to the same slots). In place: cell j is written after entry j + 1 of
// the first ring (the last to read it) was made.
template <typename CountT>
void FusedLineStage(int len, int nd, float* cells, CountT* counts, size_t step,
                    const int16_t* near_lo, const int16_t* near_hi, size_t arm_step,
                    const int16_t* far_lo, const int16_t* far_hi, std::ptrdiff_t far_step,
                    int reach, LineScratch* s) {
  const CellSteps steps{s->simd};
  double* __restrict ring = s->ring.data();
  double* __restrict ring2 = s->ring2.data();
  float* __restrict mean = s->mean.data();
  const size_t row = static_cast<size_t>(nd) * 2;
  const int mask = s->mask;
  std::fill(ring, ring + row, 0.0);
  std::fill(ring2, ring2 + row, 0.0);
  int made = 1;  // entries [0, made) of the first ring exist
  auto emit = [&](int j) {
    const size_t cell = static_cast<size_t>(j) * step;
    steps.StoreSegmentSums(ring2, s->OffLo(j), s->OffHi(j), nd, cells + cell, counts + cell);
  };
  for (int i = 0; i < len; ++i) {
    for (const int need = std::min(len, i + reach + 1); made <= need; ++made) {
      const size_t cell = static_cast<size_t>(made - 1) * step;
      if (made + kPrefetchCells <= len) PrefetchCell(cells, counts, cell + kPrefetchCells * step, nd);
      steps.Sums(cells + cell, counts + cell, ring + ((made - 1) & mask) * row,
              ring + (made & mask) * row, nd);
    }
    int32_t* off_lo = s->OffLo(i);
    int32_t* off_hi = s->OffHi(i);
    steps.Offsets(i, near_lo[i * arm_step], near_hi[i * arm_step], far_lo + i * far_step,
                   far_hi + i * far_step, nd, mask, off_lo, off_hi);
    steps.StoreSegmentMeans(ring, off_lo, off_hi, nd, FLT_MAX, mean);
    steps.Values(mean, ring2 + (i & mask) * row, ring2 + ((i + 1) & mask) * row, nd);
    if (i >= reach) emit(i - reach);
  }
  for (int j = std::max(0, len - reach); j < len; ++j) emit(j);
}

template <typename CountT>
void RunPasses(const Context& context, const CbcaOptions& options, const ArmPair& horizontal,
               const ArmPair& vertical, int dmin, bool similarity, CostVolume* volume, CountT* counts) {
  const int w = volume->width(), h = volume->height(), nd = volume->num_disparities();
  float* cells = volume->data<float>();
  const size_t cell = static_cast<size_t>(nd);
  const cbca_internal::LineKernels* simd =
      ActiveSimd() == SimdLevel::kAvx512 ? cbca_internal::Avx512LineKernels() : nullptr;
  // kind 0: stage 1, 1: stage 2, 2: stage 2 fused with the next pass's stage 1.
  auto rows = [&](int kind, float empty) {
    ParallelFor(0, h, kRowGrain, [&](int y0, int y1) {
      LineScratch& s = ThreadScratch();
      s.Resize(options.l1, nd);
      s.simd = simd;
      for (int y = y0; y < y1; ++y) {
        const size_t first = static_cast<size_t>(y) * w * cell;
        const size_t arms = static_cast<size_t>(y) * w;
        const int16_t* near_lo = &horizontal.near_lo[arms];
        const int16_t* near_hi = &horizontal.near_hi[arms];
        const int16_t* far_lo = horizontal.FarLo(y, 0, dmin);
        const int16_t* far_hi = horizontal.FarHi(y, 0, dmin);
        if (kind == 2) {
          FusedLineStage(w, nd, cells + first, counts + first, cell, near_lo, near_hi, 1, far_lo,
                         far_hi, -1, options.l1, &s);
        } else if (kind == 1) {
          LineStage<true>(w, nd, cells + first, counts + first, cell, near_lo, near_hi, 1, far_lo,
                          far_hi, -1, options.l1, empty, &s);
        } else {
          LineStage<false>(w, nd, cells + first, counts + first, cell, near_lo, near_hi, 1, far_lo,
                           far_hi, -1, options.l1, empty, &s);
        }
      }
    });
  };
  auto columns = [&](int kind, float empty) {
    ParallelFor(0, w, kColumnGrain, [&](int x0, int x1) {
      LineScratch& s = ThreadScratch();
      s.Resize(options.l1, nd);
      s.simd = simd;
      const size_t step = static_cast<size_t>(w) * cell;
      const std::ptrdiff_t far_step = vertical.stride;
      for (int x = x0; x < x1; ++x) {
        const size_t first = static_cast<size_t>(x) * cell;
        const int16_t* near_lo = &vertical.near_lo[x];
        const int16_t* near_hi = &vertical.near_hi[x];
        const int16_t* far_lo = vertical.FarLo(0, x, dmin);
        const int16_t* far_hi = vertical.FarHi(0, x, dmin);
        const size_t arm_step = static_cast<size_t>(w);
        if (kind == 2) {
          FusedLineStage(h, nd, cells + first, counts + first, step, near_lo, near_hi, arm_step,
                         far_lo, far_hi, far_step, options.l1, &s);
        } else if (kind == 1) {
          LineStage<true>(h, nd, cells + first, counts + first, step, near_lo, near_hi, arm_step,
                          far_lo, far_hi, far_step, options.l1, empty, &s);
        } else {
          LineStage<false>(h, nd, cells + first, counts + first, step, near_lo, near_hi, arm_step,
                           far_lo, far_hi, far_step, options.l1, empty, &s);
        }
      }
    });
  };
  // Pass t runs stage 1 along rows (t even) or columns (t odd) and stage 2 along the other
  // direction, which is the direction of pass t + 1's stage 1: those two are fused.
  // Progress (from this thread, between passes): iterations + 1 passes of equal cost.
  int passes_done = 0;
  auto along = [&](bool use_rows, int kind, float empty) {
    if (use_rows) rows(kind, empty); else columns(kind, empty);
    ++passes_done;
    if (context.progress) context.progress(static_cast<double>(passes_done) / (options.iterations + 1));
  };
  along(true, 0, FLT_MAX);
  for (int it = 0; it + 1 < options.iterations; ++it) along(it % 2 == 1, 2, FLT_MAX);
  // FLT_MAX marks empty supports between passes; the float similarity worst value is lowest().
  const int last = options.iterations - 1;
  along(last % 2 == 1, 1, similarity ? -FLT_MAX : FLT_MAX);
}

void CheckSizes(const CostVolume& volume, const Image& left, const Image& right,
                const CbcaOptions& options) {
  ThrowIfInvalid(options, "cbca");
  if (volume.empty()) throw InvalidArgument("cbca: the input cost volume is empty");
  const int w = volume.width(), h = volume.height();
  if (left.width() != w || left.height() != h ||
      (options.use_right && (right.width() != w || right.height() != h))) {
    throw InvalidArgument("cbca: the images must have the volume's size " + std::to_string(w) +
                          "x" + std::to_string(h));
  }
}

}  // namespace

// Everything CbcaInPlace allocates, kept by a stage between frames: the count volume and the
// cross arms (fresh pages cost a zeroing fault on first touch, ~16 us per 4 KiB page on the
// shared build machine).
struct CbcaBuffers {
  std::vector<uint8_t> counts;  // the count volume, grown as needed
  CrossArms left_arms, right_arms;
  ArmPair horizontal, vertical;
  cbca_planes::PlaneBuffers planes;  // the short-arm form's planes and arm words
};

namespace {

void CbcaInPlace(const Context& context, const Image& left, const Image& right,
                 const CbcaOptions& options, CostVolume* volume, CbcaBuffers* buffers) {
  std::vector<uint8_t>* count_buffer = &buffers->counts;
  CheckSizes(*volume, left, right, options);
  if (volume->type() != CostType::kF32) {
    throw InvalidArgument(std::string("cbca: in-place aggregation needs a float32 volume, got ") +
                          CostTypeName(volume->type()));
  }
  const int w = volume->width(), h = volume->height(), nd = volume->num_disparities();
  const int dmin = volume->min_disparity();
  CrossArms& la = buffers->left_arms;
  CrossArms& ra = buffers->right_arms;
  ComputeCrossArms(left, options.arms(), &la);
  if (options.use_right) ComputeCrossArms(right, options.arms(), &ra);
  if (options.l1 <= cbca_planes::kPlanesMaxArm) {
    cbca_planes::AggregateShortArms(context, la, options.use_right ? &ra : nullptr, options, volume,
                                    &buffers->planes);
    return;
  }
  const bool small_counts = 2 * options.l1 + 1 <= 255;  // stage-1 counts fit in a byte
  const size_t cells = volume->num_elements();
  const size_t count_bytes = cells * (small_counts ? 1 : 2);
  const size_t line_bytes = static_cast<size_t>(4 * options.l1 + 4) * nd * 2 * sizeof(double);
  CheckMemoryBudget(context, count_bytes + static_cast<size_t>(NumThreads()) * line_bytes,
                    "cbca count volume " + std::to_string(w) + "x" + std::to_string(h) + "x" +
                        std::to_string(nd) + " plus per-thread line prefix sums");
  const bool use_right = options.use_right;
  ArmPair& horizontal = buffers->horizontal;
  ArmPair& vertical = buffers->vertical;
  horizontal.Build(la.left, la.right, use_right ? &ra.left : nullptr, use_right ? &ra.right : nullptr,
                   dmin, nd);
  vertical.Build(la.up, la.down, use_right ? &ra.up : nullptr, use_right ? &ra.down : nullptr, dmin,
                 nd);
  const bool similarity = volume->polarity() == Polarity::kSimilarity;
  // Every count is written by a stage 1 before a stage 2 reads it: no initialisation needed.
  if (count_buffer->size() < count_bytes + sizeof(uint16_t)) count_buffer->resize(count_bytes + sizeof(uint16_t));
  void* raw = count_buffer->data();
  size_t space = count_buffer->size();
  void* aligned = std::align(alignof(uint16_t), count_bytes, raw, space);
  if (small_counts) {
    RunPasses(context, options, horizontal, vertical, dmin, similarity, volume, static_cast<uint8_t*>(aligned));
  } else {
    RunPasses(context, options, horizontal, vertical, dmin, similarity, volume, static_cast<uint16_t*>(aligned));
  }
}

}  // namespace

void AggregateCbcaInPlace(const Context& context, const Image& left, const Image& right,
                          const CbcaOptions& options, CostVolume* volume) {
  CbcaBuffers buffers;
  CbcaInPlace(context, left, right, options, volume, &buffers);
}

void AggregateCbca(const Context& context, const CostVolume& in, const Image& left,
                   const Image& right, const CbcaOptions& options, CostVolume* out) {
  if (out == &in) throw InvalidArgument("cbca: the output volume must not be the input volume");
  CheckSizes(in, left, right, options);
  const int w = in.width(), h = in.height(), nd = in.num_disparities();
  CheckMemoryBudget(context, in.num_elements() * sizeof(float),
                    "cbca output " + std::to_string(w) + "x" + std::to_string(h) + "x" +
                        std::to_string(nd) + " float32");
  out->Reset(w, h, in.min_disparity(), nd, CostType::kF32, in.polarity());
  float* dst = out->data<float>();
  internal::DispatchType(in, [&](auto tag) {
    using T = decltype(tag);
    const T* src = in.data<T>();
    const T worst = static_cast<T>(in.WorstValue());
    const size_t n = in.num_elements();
    // Non-computable cells become FLT_MAX, which the passes weigh 0 like every non-finite value.
    ParallelFor(0, h, kRowGrain, [&](int y0, int y1) {
      const size_t b = static_cast<size_t>(y0) * w * nd, e = std::min(n, static_cast<size_t>(y1) * w * nd);
      for (size_t i = b; i < e; ++i) {
        dst[i] = internal::Computable(src[i], worst) ? static_cast<float>(src[i]) : FLT_MAX;
      }
    });
  });
  CbcaBuffers buffers;
  CbcaInPlace(context, left, right, options, out, &buffers);
}

CbcaStage::CbcaStage(const CbcaOptions& options) : options_(options) {}
CbcaStage::~CbcaStage() = default;

void CbcaStage::Run(const Context& context, StereoFrame* frame) const {
  std::lock_guard<std::mutex> lock(mutex_);
  if (!buffers_) buffers_ = std::make_unique<CbcaBuffers>();
  if (frame->cost.type() == CostType::kF32) {
    CbcaInPlace(context, frame->left, frame->right, options_, &frame->cost, buffers_.get());
    return;
  }
  AggregateCbca(context, frame->cost, frame->left, frame->right, options_, &scratch_);
  std::swap(frame->cost, scratch_);
}

}  // namespace stereo::aggregation
