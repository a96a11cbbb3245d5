// Scanline optimisation in place: the four directions' path costs are combined row by row and
// written over the costs, with one vertical direction recomputed per band of rows from sparse
// checkpoints (see AggregateScanlineInPlace), so no second volume is needed. The rows are split
// into two halves, each worked by one task; additions into the output happen in a fixed order
// (left->right + right->left, + top->bottom, + bottom->top, * 1/4) for any thread count.
#include "stereo/aggregation/scanline.h"

#include <algorithm>
#include <atomic>
#include <cfloat>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <functional>
#include <limits>
#include <thread>
#include <vector>

#include "stereo/base/error.h"
#include "stereo/base/parallel.h"
#include "scanline_recursion.h"
#include "scanline_step.h"
#include "scanline_vertical_runs.h"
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

using scanline_internal::EdgeFlags;
using scanline_internal::ReversedFlags;

using scanline_internal::Context2;
using scanline_internal::PathRows;

using scanline_internal::BandPaths;
using scanline_internal::ChunkScan;
using scanline_internal::Halves;
using scanline_internal::kBand;
using scanline_internal::kColumnBlock;
using scanline_internal::kRegisterBandChunk;
using scanline_internal::kRegisterChunk;
using scanline_internal::SweepDown;
using scanline_internal::SweepScan;
using scanline_internal::SweepUp;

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
  std::vector<int> bad_first, bad_last;
  ChunkScan chunk_scan;
  PathRows down_checkpoints, up_checkpoints;
  PathRows bottom_up[2], top_down[2];  // per half: one band's vertical paths, slot y % kBand
  std::thread::id owner[2];            // the thread that ran each half's last phase
};

namespace {

void ScanlineInPlace(const Context& context, const Image& left, const Image& right,
                     const ScanlineOptions& options, CostVolume* volume, ScanlineBuffers* buffers);

}  // namespace

// Schedule (every value as the four-volume definition computes it, additions in its order
// ((L_lr + L_rl) + L_tb) + L_bt, then * 1/4). The rows are split into a top and a bottom half
// (Halves); each phase runs the two halves as two tasks, and a task takes the half its thread ran
// before, so a half's cells and paths stay in one core's caches (a probe on the 2-vCPU machines
// here read what one core wrote at ~1/3 of that core's speed from the other). Only two path rows
// cross between the halves. One thread works on one half (m = 0: the bands from the top).
//   1. Each half sweeps its rows once, keeping checkpoints every kBand rows: the top half top ->
//      bottom down to row m - 1, the bottom half bottom -> top up to row m. The sweeps scan the
//      cells they step over for non-computable ones and the largest computable cost.
//   1b. If there were non-computable cells: each half replaces its own by the largest cost (of
//      both halves) and steps the chunks of columns that met them again.
//   2. Each half works through its bands of kBand rows, the bottom half from its top down, the
//      top half from its bottom up: per chunk of columns, the band's direction against the
//      half's sweep again from its checkpoint, and the other direction carried from the band
//      before (for the first band, from the other half's boundary row); then per row both
//      horizontal directions and the sum, written over the row's costs, which no later step
//      reads.
// Each path is the same recursion per column or row whatever the split, so the halves, chunks
// and thread count never change a value.
void AggregateScanlineInPlace(const Context& context, const Image& left, const Image& right,
                              const ScanlineOptions& options, CostVolume* volume) {
  ScanlineBuffers buffers;
  ScanlineInPlace(context, left, right, options, volume, &buffers);
}

namespace {

// Runs body(half) for the top (0) and bottom (1) halves as two tasks. A task takes the half its
// thread ran last (`owner`) where it can; with one thread both run in turn.
void ForEachHalf(std::thread::id* owner, const std::function<void(int)>& body) {
  const std::thread::id last[2] = {owner[0], owner[1]};
  std::atomic<bool> taken[2] = {false, false};
  ParallelFor(0, 2, 1, [&](int, int) {
    int half = last[1] == std::this_thread::get_id() ? 1 : 0;
    if (taken[half].exchange(true)) half = 1 - half;  // the other task has it; this one is free
    owner[half] = std::this_thread::get_id();
    body(half);
  });
}

// body(i) for i in [0, n), the items of one half's phase as tasks of their own. A thread waiting
// inside a ParallelFor takes only that call's tasks, so while both halves run, each thread works
// through its own half's items; a thread whose half is done (or a third one) takes items of the
// other half, which keeps both busy when the machine holds one of them up.
void ForEachInHalf(int n, const std::function<void(int)>& body) {
  ParallelFor(0, n, 1, [&](int b, int e) {
    for (int i = b; i < e; ++i) body(i);
  });
}

void ScanlineInPlace(const Context& context, const Image& left, const Image& right,
                     const ScanlineOptions& options, CostVolume* volume, ScanlineBuffers* buffers) {
  CheckScanlineInputs(*volume, left, right, options);
  if (volume->type() != CostType::kF32) {
    throw InvalidArgument(std::string("scanline: in-place optimisation needs a float32 volume, got ") +
                          CostTypeName(volume->type()));
  }
  const int w = volume->width(), h = volume->height(), nd = volume->num_disparities();
  // One thread works without the split (one half: the order of the schedule before the halves),
  // which keeps the other half's band rings unallocated.
  const Halves g(h, NumThreads() > 1);
  const int num_halves = g.m > 0 ? 2 : 1;
  const size_t path = static_cast<size_t>(nd) + 2;  // padded path costs of one pixel
  const size_t image_paths = path * w;
  // The checkpoints, each half's two band rings, + one row per thread: the sweeps' path row
  // between checkpoints.
  const int path_rows = std::max(1, g.NumDown()) + std::max(1, g.NumUp()) + num_halves * 2 * kBand + NumThreads();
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
  } else if (ActiveSimd() == SimdLevel::kAvx2) {
    c.row_simd = scanline_internal::RowSweepAvx2();
    c.columns_simd = scanline_internal::ColumnStepsAvx2();
    c.scan_simd = scanline_internal::ScanCellsAvx2();
  }
  if (ActiveSimd() >= SimdLevel::kAvx2 && scanline_internal::ReplaceNonComputableAvx2() != nullptr) {
    c.replace = scanline_internal::ReplaceNonComputableAvx2();
  }
  const float divisors[3] = {1.0f, 4.0f, 10.0f};  // Mei et al.: no edge, one edge, both edges
  for (int i = 0; i < 3; ++i) {
    c.p1[i] = options.pi1 / divisors[i];
    c.p2[i] = options.pi2 / divisors[i];
  }
  float* vol = volume->data<float>();
  auto at = [&](int y, int x) { return vol + (static_cast<size_t>(y) * w + x) * nd; };

  PathRows& down = buffers->down_checkpoints;
  PathRows& up = buffers->up_checkpoints;
  down.Reset(std::max(1, g.NumDown()), w, path);
  up.Reset(std::max(1, g.NumUp()), w, path);
  for (int half = 2 - num_halves; half < 2; ++half) {
    buffers->bottom_up[half].Reset(kBand, w, path);
    buffers->top_down[half].Reset(kBand, w, path);
  }
  const int sweep_width = c.columns_simd != nullptr ? kRegisterChunk : kColumnBlock;
  const int band_width = c.columns_simd != nullptr ? kRegisterBandChunk : kColumnBlock;
  const int sweep_chunks = (w + sweep_width - 1) / sweep_width;
  const int band_chunks = (w + band_width - 1) / band_width;
  ChunkScan& scan = buffers->chunk_scan;
  scan.Reset(sweep_chunks, h, w);

  // 1. A half's sweep to its checkpoints, chunk by chunk; with `redo`, only the chunks it marks
  // and without the scan.
  auto sweep = [&](int half, const std::vector<uint8_t>* redo) {
    ForEachInHalf(sweep_chunks, [&](int chunk) {
      const size_t k = scan.Index(half, chunk);
      if (redo != nullptr && !(*redo)[k]) return;
      const int x0 = chunk * sweep_width, x1 = std::min(w, x0 + sweep_width);
      static thread_local PathRows state;
      state.Reset(1, w, path);
      float chunk_max = 0.0f;
      bool chunk_bad = false;
      SweepScan row_scan;
      if (redo == nullptr) {
        row_scan = {&chunk_max, &chunk_bad, &scan.first[static_cast<size_t>(chunk) * h],
                    &scan.last[static_cast<size_t>(chunk) * h]};
      }
      if (half == 0) SweepDown(c, at, g, x0, x1, &state, &down, row_scan);
      else SweepUp(c, at, g, x0, x1, &state, &up, row_scan);
      if (redo == nullptr) {
        scan.max[k] = chunk_max;
        scan.bad[k] = chunk_bad;
      }
    });
  };
  ForEachHalf(buffers->owner, [&](int half) { sweep(half, nullptr); });

  // 1b. Non-computable cells cost the largest computable cost of the volume (max is exact, so the
  // chunks' maxima combine in any order). The replacement is made in place (the volume is
  // overwritten anyway), so that the later steps read the costs straight from the volume, and
  // visits per row only the span from the first to the last pixel holding such a cell (for a
  // matching cost, the few columns where x - d leaves the right image).
  const float cmax = *std::max_element(scan.max.begin(), scan.max.end());
  if (std::find(scan.bad.begin(), scan.bad.end(), 1) != scan.bad.end()) {
    std::vector<int>& bad_first = buffers->bad_first;
    std::vector<int>& bad_last = buffers->bad_last;
    bad_first.assign(h, w);
    bad_last.assign(h, -1);
    ForEachHalf(buffers->owner, [&](int half) {
      const int y_begin = half == 0 ? 0 : g.m, y_end = half == 0 ? g.m : h;
      for (int y = y_begin; y < y_end; ++y) {
        for (int chunk = 0; chunk < sweep_chunks; ++chunk) {
          const size_t i = static_cast<size_t>(chunk) * h + y;
          bad_first[y] = std::min(bad_first[y], scan.first[i]);
          bad_last[y] = std::max(bad_last[y], scan.last[i]);
        }
        for (int x = bad_first[y]; x <= bad_last[y]; ++x) c.replace(at(y, x), nd, cmax);
      }
      sweep(half, &scan.bad);
    });
  }

  // Progress (from this thread only): the sweeps cover one of the four directions over the
  // whole image, so they count as 1/4 and the bands share the rest.
  if (context.progress) context.progress(0.25);
  const std::thread::id caller = std::this_thread::get_id();
  std::atomic<int> bands_done{0};

  // 2. The bands, the bottom half's from its top down, the top half's from its bottom up.
  ForEachHalf(buffers->owner, [&](int half) {
    PathRows* bottom_up = &buffers->bottom_up[half];
    PathRows* top_down = &buffers->top_down[half];
    const int first = half == 0 ? g.split_band - 1 : g.split_band;
    const int stop = half == 0 ? -1 : g.num_bands;
    for (int band = first; band != stop; band += half == 0 ? -1 : 1) {
      const int y_begin = band * kBand, y_end = std::min(h, y_begin + kBand);
      ForEachInHalf(band_chunks, [&](int chunk) {
        const int x0 = chunk * band_width, x1 = std::min(w, x0 + band_width);
        BandPaths(c, at, g, band, x0, x1, &down, &up, bottom_up, top_down);
      });
      ForEachInHalf(y_end - y_begin, [&](int i) {
        const int y = y_begin + i, slot = y % kBand;
        // One row of left -> right costs per thread, kept between calls (no fresh pages).
        static thread_local std::vector<float> left_right;
        left_right.resize(static_cast<size_t>(w) * nd);
        const scanline_internal::RowSweep row{
            at(y, 0), w, nd, &c.left->ex[static_cast<size_t>(y) * w], c.right_x->Row(y, 0, c.dmin),
            c.p1, c.p2, top_down->Costs(slot, w, 0), bottom_up->Costs(slot, w, 0), path,
            left_right.data()};
        scanline_internal::Row(c, row);
      });
      const int done = ++bands_done;
      if (context.progress && std::this_thread::get_id() == caller) {
        context.progress(0.25 + 0.75 * done / g.num_bands);
      }
    }
  });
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
