// Scanline optimisation in place: the four directions' path costs are combined row by row and
// written over the costs, with the bottom -> top paths recomputed per band of rows from sparse
// checkpoints (see AggregateScanlineInPlace), so no second volume is needed. Work is split by
// fixed column blocks and row chunks; additions into the output happen in a fixed order
// (left->right + right->left, + top->bottom, + bottom->top, * 1/4) for any thread count.
#include "stereo/aggregation/scanline.h"

#if defined(__AVX2__)
#include <immintrin.h>
#endif

#include <algorithm>
#include <cfloat>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <type_traits>
#include <limits>
#include <vector>

#include "stereo/base/error.h"
#include "stereo/base/parallel.h"
#include "scanline_recursion.h"
#include "scanline_register_runs.h"
#include "scanline_step.h"
#include "stereo/core/simd.h"
#include "volume_access.h"

namespace stereo::aggregation {

bool ScanlineOptions::IsValid(std::string* error) const {
  if (!Schema().Check(*this, error)) return false;
  if (!(pi2 >= pi1)) {
    *error = "pi2 must be >= pi1 (" + std::to_string(pi1) + "), got " + std::to_string(pi2);
    return false;
  }
  return true;
}

namespace {

constexpr int kRowGrain = 4;
// Columns that the vertical sweeps advance together row by row: 32 (16 KB of a row's cells per
// step at D = 128) measured ~8 % faster than 16 in five alternated runs. Values do not depend on it.
constexpr int kColumnBlock = 32;

using scanline_internal::EdgeFlags;
using scanline_internal::ReversedFlags;

using scanline_internal::Context2;
using scanline_internal::MinOf;
using scanline_internal::PathBuffer;
using scanline_internal::PathRows;
using scanline_internal::Step;

using scanline_internal::ChunkScan;
using scanline_internal::kBand;
using scanline_internal::kRegisterChunk;
using scanline_internal::RegisterBand;
using scanline_internal::RegisterCheckpoints;
using scanline_internal::ScanCells;

// Float costs of one cell: non-computable cells (and non-finite values) become `cmax`.
template <typename T>
inline const float* LoadCell(const T* src, int nd, T worst, float cmax, float* buf) {
  if constexpr (std::is_same_v<T, float>) {
    int k = 0;
#if defined(__AVX2__)
    const __m256 hi = _mm256_set1_ps(FLT_MAX), lo = _mm256_set1_ps(-FLT_MAX);
    const __m256 w = _mm256_set1_ps(worst), m = _mm256_set1_ps(cmax);
    for (; k + 8 <= nd; k += 8) {
      const __m256 v = _mm256_loadu_ps(src + k);
      const __m256 ok = _mm256_and_ps(_mm256_and_ps(_mm256_cmp_ps(v, hi, _CMP_LT_OQ),
                                                    _mm256_cmp_ps(v, lo, _CMP_GT_OQ)),
                                      _mm256_cmp_ps(v, w, _CMP_NEQ_OQ));
      _mm256_storeu_ps(buf + k, _mm256_blendv_ps(m, v, ok));
    }
#endif
    for (; k < nd; ++k) buf[k] = internal::Computable(src[k], worst) ? src[k] : cmax;
  } else {
    for (int k = 0; k < nd; ++k) {
      buf[k] = internal::Computable(src[k], worst) ? static_cast<float>(src[k]) : cmax;
    }
  }
  return buf;
}

// The vertical sweeps step a column block row by row: the block's next cells lie a volume row
// away, beyond the hardware prefetchers, and each step would wait for its cell. Fetch the run of
// cells `kPrefetchRows` rows ahead.
constexpr int kPrefetchRows = 2;
inline void PrefetchCells(const float* first, int cells, int nd) {
  const char* p = reinterpret_cast<const char*>(first);
  const size_t bytes = static_cast<size_t>(cells) * nd * sizeof(float);
  for (size_t b = 0; b < bytes; b += 64) __builtin_prefetch(p + b);
}

void CheckScanlineInputs(const CostVolume& volume, const Image& left, const Image& right,
                         const ScanlineOptions& options) {
  ThrowIfInvalid(options, "scanline");
  if (volume.empty()) throw InvalidArgument("scanline: the input cost volume is empty");
  if (volume.polarity() != Polarity::kCost) {
    throw InvalidArgument("scanline: needs a cost volume (lower is better), got a similarity volume");
  }
  const int w = volume.width(), h = volume.height();
  if (left.width() != w || left.height() != h || right.width() != w || right.height() != h ||
      left.channels() != right.channels()) {
    throw InvalidArgument("scanline: the images must have the volume's size " + std::to_string(w) +
                          "x" + std::to_string(h) + " and the same channel count");
  }
}

}  // namespace

// Everything AggregateScanlineInPlace allocates, kept by a stage between frames: fresh pages cost
// a zeroing fault on first touch, which on the shared build machine made up about a fifth of the
// stage's time (~35 MB per KITTI frame).
struct ScanlineBuffers {
  EdgeFlags left_edges, right_edges;
  ReversedFlags right_x, right_y;
  std::vector<float> row_max;
  std::vector<int> bad_first, bad_last;
  ChunkScan chunk_scan;
  PathRows checkpoints, bottom_up, top_down;
};

namespace {

void ScanlineInPlace(const Context& context, const Image& left, const Image& right,
                     const ScanlineOptions& options, CostVolume* volume, ScanlineBuffers* buffers);

}  // namespace

// Schedule (every value as the four-volume definition computes it, additions in its order
// ((L_lr + L_rl) + L_tb) + L_bt, then * 1/4):
//   0. the scan for non-computable cells and their replacement by the largest computable cost
//      (with the AVX-512 steps, the scan rides on pass 1, whose chunks that met such cells are
//      then stepped again);
//   1. bottom -> top over all rows, parallel over column blocks, keeping the path costs of rows
//      kBand, 2 kBand, ... as checkpoints;
//   2. bands of kBand rows from the top: per column block, the band's bottom -> top costs again
//      from the checkpoint below it and its top -> bottom costs (carried from the band above);
//      then per row both horizontal directions and the sum, written over the row's costs, which
//      no later step reads.
void AggregateScanlineInPlace(const Context& context, const Image& left, const Image& right,
                              const ScanlineOptions& options, CostVolume* volume) {
  ScanlineBuffers buffers;
  ScanlineInPlace(context, left, right, options, volume, &buffers);
}

namespace {

void ScanlineInPlace(const Context& context, const Image& left, const Image& right,
                     const ScanlineOptions& options, CostVolume* volume, ScanlineBuffers* buffers) {
  CheckScanlineInputs(*volume, left, right, options);
  if (volume->type() != CostType::kF32) {
    throw InvalidArgument(std::string("scanline: in-place optimisation needs a float32 volume, got ") +
                          CostTypeName(volume->type()));
  }
  const int w = volume->width(), h = volume->height(), nd = volume->num_disparities();
  const int num_bands = (h + kBand - 1) / kBand;
  const size_t path = static_cast<size_t>(nd) + 2;  // padded path costs of one pixel
  const size_t image_paths = path * w;
  // + one row per thread: the register checkpoint pass's path row (RegisterCheckpoints).
  const int path_rows = 2 * kBand + num_bands + NumThreads();
  CheckMemoryBudget(context, path_rows * image_paths * sizeof(float),
                    "scanline path costs of " + std::to_string(path_rows) + " rows of " +
                        std::to_string(w) + "x" + std::to_string(nd));
  Context2 c;
  buffers->left_edges.Build(left.pixels, options.tau);
  buffers->right_edges.Build(right.pixels, options.tau);
  buffers->right_x.Build(buffers->right_edges.ex, w, h, volume->min_disparity(), nd);
  buffers->right_y.Build(buffers->right_edges.ey, w, h, volume->min_disparity(), nd);
  c.left = &buffers->left_edges;
  c.right_x = &buffers->right_x;
  c.right_y = &buffers->right_y;
  c.w = w;
  c.h = h;
  c.nd = nd;
  c.dmin = volume->min_disparity();
  if (ActiveSimd() == SimdLevel::kAvx512) {
    c.step_simd = scanline_internal::StepAvx512();
    c.row_simd = scanline_internal::RowSweepAvx512(nd);
    c.columns_simd = scanline_internal::ColumnStepsAvx512(nd);
    c.scan_simd = scanline_internal::ScanCellsAvx512(nd);
  }
  const float divisors[3] = {1.0f, 4.0f, 10.0f};  // Mei et al.: no edge, one edge, both edges
  for (int i = 0; i < 3; ++i) {
    c.p1[i] = options.pi1 / divisors[i];
    c.p2[i] = options.pi2 / divisors[i];
  }
  float* vol = volume->data<float>();
  const float worst = FLT_MAX;
  auto at = [&](int y, int x) { return vol + (static_cast<size_t>(y) * w + x) * nd; };

  // Non-computable cells cost the largest computable cost of the volume (max is exact, so the
  // per-row and per-chunk maxima combine in any order).
  // The same scan notes, per row, the first and last pixel holding a non-computable cell: the
  // replacement below visits only those spans (for a matching cost, the few columns where x - d
  // leaves the right image), not the whole volume again.
  std::vector<float>& row_max = buffers->row_max;
  std::vector<int>& bad_first = buffers->bad_first;
  std::vector<int>& bad_last = buffers->bad_last;
  row_max.assign(h, 0.0f);
  bad_first.assign(h, w);
  bad_last.assign(h, -1);
  auto scan_rows = [&](int y_begin, int y_end) {
    ParallelFor(y_begin, y_end, kRowGrain, [&](int y0, int y1) {
      for (int y = y0; y < y1; ++y) ScanCells(c, at, nd, y, 0, w, &row_max[y], &bad_first[y], &bad_last[y]);
    });
  };
  PathRows& checkpoints = buffers->checkpoints;  // slot b: row (b + 1) * kBand
  PathRows& bottom_up = buffers->bottom_up;      // slot y % kBand
  PathRows& top_down = buffers->top_down;
  checkpoints.Reset(std::max(1, num_bands - 1), w, path);
  bottom_up.Reset(kBand, w, path);
  top_down.Reset(kBand, w, path);
  const int num_blocks = (w + kColumnBlock - 1) / kColumnBlock;
  // With the register steps, the checkpoint pass scans the rows it steps over (1. below); the
  // rows above the first checkpoint are scanned on their own.
  ChunkScan& chunk_scan = buffers->chunk_scan;
  const int register_chunks = (w + kRegisterChunk - 1) / kRegisterChunk;
  chunk_scan.Reset(c.columns_simd != nullptr ? register_chunks : 0, h, w);
  if (c.columns_simd != nullptr) {
    scan_rows(0, std::min(h, kBand));
    RegisterCheckpoints(c, at, &checkpoints, &chunk_scan, nullptr);
    for (int chunk = 0; chunk < register_chunks; ++chunk) {
      for (int y = kBand; y < h; ++y) {
        const size_t i = static_cast<size_t>(chunk) * h + y;
        bad_first[y] = std::min(bad_first[y], chunk_scan.first[i]);
        bad_last[y] = std::max(bad_last[y], chunk_scan.last[i]);
      }
    }
  } else {
    scan_rows(0, h);
  }
  float cmax = *std::max_element(row_max.begin(), row_max.end());
  for (float m : chunk_scan.max) cmax = std::max(cmax, m);  // empty without the register steps
  // The replacement once, in place (the volume is overwritten anyway), so that the path sweeps
  // below read the costs straight from the volume; computable cells are left as they are.
  ParallelFor(0, h, kRowGrain, [&](int y0, int y1) {
    for (int y = y0; y < y1; ++y) {
      for (int x = bad_first[y]; x <= bad_last[y]; ++x) LoadCell(at(y, x), nd, worst, cmax, at(y, x));
    }
  });

  // 1. Checkpoints of the bottom -> top paths (each column is its own recursion, so any
  // grouping of columns gives the same values).
  if (c.columns_simd != nullptr) {
    // Chunks that stepped over non-computable cells again, now with their replacements.
    if (std::find(chunk_scan.bad.begin(), chunk_scan.bad.end(), 1) != chunk_scan.bad.end()) {
      RegisterCheckpoints(c, at, &checkpoints, nullptr, &chunk_scan.bad);
    }
  } else {
  // The columns of a block advance together row by row, so each step reads one contiguous run
  // of the block's cells instead of one cell a row apart per column.
  ParallelFor(0, num_blocks, 1, [&](int b0, int b1) {
    std::vector<PathBuffer> buffers_a(kColumnBlock, PathBuffer(nd)), buffers_b(kColumnBlock, PathBuffer(nd));
    PathBuffer* a[kColumnBlock];
    PathBuffer* b[kColumnBlock];
    for (int block = b0; block < b1; ++block) {
      const int x0 = block * kColumnBlock, x1 = std::min(w, x0 + kColumnBlock);
      for (int j = 0; j < kColumnBlock; ++j) {
        a[j] = &buffers_a[j];
        b[j] = &buffers_b[j];
      }
      for (int y = h - 1; y >= kBand; --y) {
        if (y - kPrefetchRows >= kBand) PrefetchCells(at(y - kPrefetchRows, x0), x1 - x0, nd);
        for (int x = x0; x < x1; ++x) {
          const int j = x - x0;
          const float* cp = at(y, x);
          if (y == h - 1) {
            a[j]->Start(cp, nd);
          } else {
            b[j]->min = Step(c, y, x, y + 1, x, cp, a[j]->Data(), a[j]->min, b[j]->Data());
            std::swap(a[j], b[j]);
          }
          if (y % kBand == 0) {
            float* dst = checkpoints.Costs(y / kBand - 1, w, x);
            const float* src = a[j]->Data();
            for (int k = 0; k < nd; ++k) dst[k] = src[k];
            checkpoints.Min(y / kBand - 1, w, x) = a[j]->min;
          }
        }
      }
    }
  });
  }

  // Progress (from this thread, between parallel passes): the checkpoint pass sweeps one of the
  // four directions over the whole image, so it counts as 1/4 and the bands share the rest.
  if (context.progress) context.progress(0.25);

  // 2. Bands from the top.
  for (int band = 0; band < num_bands; ++band) {
    if (band > 0 && context.progress) context.progress(0.25 + 0.75 * band / num_bands);
    const int y_begin = band * kBand, y_end = std::min(h, y_begin + kBand);
    if (c.columns_simd != nullptr) RegisterBand(c, at, band, checkpoints, &bottom_up, &top_down);
    else ParallelFor(0, num_blocks, 1, [&](int b0, int b1) {
      for (int block = b0; block < b1; ++block) {
        const int x0 = block * kColumnBlock, x1 = std::min(w, x0 + kColumnBlock);
        // Row by row across the block's columns, as in the checkpoint pass.
        // Bottom -> top through the band, from the checkpoint row y_end (or the image bottom).
        for (int y = y_end - 1; y >= y_begin; --y) {
          if (y - kPrefetchRows >= y_begin) PrefetchCells(at(y - kPrefetchRows, x0), x1 - x0, nd);
          for (int x = x0; x < x1; ++x) {
            const float* cp = at(y, x);
            const int slot = y % kBand;
            float* l = bottom_up.Costs(slot, w, x);
            if (y == h - 1) {
              for (int k = 0; k < nd; ++k) l[k] = cp[k];
              bottom_up.Min(slot, w, x) = MinOf(l, nd);
              continue;
            }
            const bool from_checkpoint = y == y_end - 1;
            const float* lq = from_checkpoint ? checkpoints.Costs(band, w, x)
                                              : bottom_up.Costs((y + 1) % kBand, w, x);
            const float minq = from_checkpoint ? checkpoints.Min(band, w, x)
                                               : bottom_up.Min((y + 1) % kBand, w, x);
            bottom_up.Min(slot, w, x) = Step(c, y, x, y + 1, x, cp, lq, minq, l);
          }
        }
        // Top -> bottom, carried from the band above (slot (y - 1) % kBand).
        for (int y = y_begin; y < y_end; ++y) {
          for (int x = x0; x < x1; ++x) {
            const float* cp = at(y, x);
            const int slot = y % kBand;
            float* l = top_down.Costs(slot, w, x);
            if (y == 0) {
              for (int k = 0; k < nd; ++k) l[k] = cp[k];
              top_down.Min(slot, w, x) = MinOf(l, nd);
              continue;
            }
            const int q = (y - 1) % kBand;
            top_down.Min(slot, w, x) =
                Step(c, y, x, y - 1, x, cp, top_down.Costs(q, w, x), top_down.Min(q, w, x), l);
          }
        }
      }
    });
    // One row per chunk: a band has only kBand rows, and rows are independent, so a thread
    // that is held up leaves the others more than one chunk to take.
    ParallelFor(y_begin, y_end, 1, [&](int y0, int y1) {
      PathBuffer pa(nd), pb(nd);
      // One row of left -> right costs per thread, kept between calls (no fresh pages).
      static thread_local std::vector<float> left_right;
      left_right.resize(static_cast<size_t>(w) * nd);
      for (int y = y0; y < y1; ++y) {
        const int slot = y % kBand;
        if (c.row_simd != nullptr) {
          const scanline_internal::RowSweep row{
              at(y, 0), w, nd, &c.left->ex[static_cast<size_t>(y) * w], c.right_x->Row(y, 0, c.dmin),
              c.p1, c.p2, top_down.Costs(slot, w, 0), bottom_up.Costs(slot, w, 0), path,
              left_right.data()};
          c.row_simd(row);
          continue;
        }
        PathBuffer* a = &pa;
        PathBuffer* b = &pb;
        for (int x = 0; x < w; ++x) {  // left -> right, kept for the row
          const float* cp = at(y, x);
          if (x == 0) {
            a->Start(cp, nd);
          } else {
            b->min = Step(c, y, x, y, x - 1, cp, a->Data(), a->min, b->Data());
            std::swap(a, b);
          }
          float* dst = &left_right[static_cast<size_t>(x) * nd];
          const float* la = a->Data();
          for (int k = 0; k < nd; ++k) dst[k] = la[k];
        }
        for (int x = w - 1; x >= 0; --x) {  // right -> left, then the four-way mean
          float* cell = at(y, x);
          const float* cp = cell;
          if (x == w - 1) {
            a->Start(cp, nd);
          } else {
            b->min = Step(c, y, x, y, x + 1, cp, a->Data(), a->min, b->Data());
            std::swap(a, b);
          }
          const float* lr = &left_right[static_cast<size_t>(x) * nd];
          const float* rl = a->Data();
          const float* tb = top_down.Costs(slot, w, x);
          const float* bt = bottom_up.Costs(slot, w, x);
          for (int k = 0; k < nd; ++k) cell[k] = (((lr[k] + rl[k]) + tb[k]) + bt[k]) * 0.25f;
        }
      }
    });
  }
  if (context.progress) context.progress(1.0);
}

}  // namespace

void AggregateScanline(const Context& context, const CostVolume& in, const Image& left,
                       const Image& right, const ScanlineOptions& options, CostVolume* out) {
  if (out == &in) throw InvalidArgument("scanline: the output volume must not be the input volume");
  CheckScanlineInputs(in, left, right, options);
  const int w = in.width(), h = in.height(), nd = in.num_disparities();
  CheckMemoryBudget(context, in.num_elements() * sizeof(float),
                    "scanline float volume " + std::to_string(w) + "x" + std::to_string(h) + "x" +
                        std::to_string(nd));
  out->Reset(w, h, in.min_disparity(), nd, CostType::kF32, Polarity::kCost);
  float* dst = out->data<float>();
  internal::DispatchType(in, [&](auto tag) {
    using T = decltype(tag);
    const T* src = in.data<T>();
    const T worst = static_cast<T>(in.WorstValue());
    // Non-computable cells become FLT_MAX, which the in-place pass treats as non-computable too.
    ParallelFor(0, h, kRowGrain, [&](int y0, int y1) {
      const size_t b = static_cast<size_t>(y0) * w * nd, e = static_cast<size_t>(y1) * w * nd;
      for (size_t i = b; i < e; ++i) {
        dst[i] = internal::Computable(src[i], worst) ? static_cast<float>(src[i]) : FLT_MAX;
      }
    });
  });
  AggregateScanlineInPlace(context, left, right, options, out);
}

ScanlineStage::ScanlineStage(const ScanlineOptions& options) : options_(options) {}
ScanlineStage::~ScanlineStage() = default;

void ScanlineStage::Run(const Context& context, StereoFrame* frame) const {
  std::lock_guard<std::mutex> lock(mutex_);
  if (!buffers_) buffers_ = std::make_unique<ScanlineBuffers>();
  if (frame->cost.type() == CostType::kF32) {
    ScanlineInPlace(context, frame->left, frame->right, options_, &frame->cost, buffers_.get());
    return;
  }
  AggregateScanline(context, frame->cost, frame->left, frame->right, options_, &scratch_);
  std::swap(frame->cost, scratch_);
}

}  // namespace stereo::aggregation
