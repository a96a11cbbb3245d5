// cbca's long-arm form (cbca_long_arms.h): cross-based aggregation in place, line by line on the
// pixel-major volume (disparity innermost).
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
// avx512 or avx2 the per-cell steps run in their AVX-512 or AVX2 forms (cbca_line.h): the same
// double operations per disparity, so the same bits.
#include "cbca_long_arms.h"

#include <algorithm>
#include <cfloat>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "cbca_line.h"
#include "cbca_line_steps.h"
#include "stereo/base/error.h"
#include "stereo/base/parallel.h"
#include "stereo/core/simd.h"

namespace stereo::aggregation::cbca_internal {
namespace {

constexpr int kRowGrain = 4;     // rows per ParallelFor chunk
constexpr int kColumnGrain = 8;  // columns per ParallelFor chunk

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
  const LineKernels* simd = nullptr;  // SIMD cell steps, null: the scalar ones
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
  const SimdLevel level = ActiveSimd();
  const LineKernels* simd = level == SimdLevel::kAvx512 ? Avx512LineKernels()
                            : level == SimdLevel::kAvx2 ? Avx2LineKernels()
                                                        : nullptr;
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

}  // namespace

void AggregateLongArms(const Context& context, const CrossArms& la, const CrossArms* ra,
                       const CbcaOptions& options, CostVolume* volume, LongArmBuffers* buffers) {
  std::vector<uint8_t>* count_buffer = &buffers->counts;
  const int w = volume->width(), h = volume->height(), nd = volume->num_disparities();
  const int dmin = volume->min_disparity();
  const bool small_counts = 2 * options.l1 + 1 <= 255;  // stage-1 counts fit in a byte
  const size_t cells = volume->num_elements();
  const size_t count_bytes = cells * (small_counts ? 1 : 2);
  const size_t line_bytes = static_cast<size_t>(4 * options.l1 + 4) * nd * 2 * sizeof(double);
  CheckMemoryBudget(context, count_bytes + static_cast<size_t>(NumThreads()) * line_bytes,
                    "cbca count volume " + std::to_string(w) + "x" + std::to_string(h) + "x" +
                        std::to_string(nd) + " plus per-thread line prefix sums");
  const bool use_right = ra != nullptr;
  ArmPair& horizontal = buffers->horizontal;
  ArmPair& vertical = buffers->vertical;
  horizontal.Build(la.left, la.right, use_right ? &ra->left : nullptr, use_right ? &ra->right : nullptr,
                   dmin, nd);
  vertical.Build(la.up, la.down, use_right ? &ra->up : nullptr, use_right ? &ra->down : nullptr, dmin,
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

}  // namespace stereo::aggregation::cbca_internal
