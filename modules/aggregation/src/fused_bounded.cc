// The bounded-memory form of the fused census > sgm > wta kernel (fused_bounded.h).
#include "fused_bounded.h"

#include <algorithm>
#include <cstdint>
#include <new>
#include <optional>
#include <vector>

#if defined(__linux__)
#include <sys/mman.h>
#endif

#include "fused_row_parts.h"
#include "fused_sweep_type.h"  // includes <immintrin.h> on x86
#include "sgm_packed_state.h"
#include "stereo/base/parallel.h"
#include "wta_row.h"

namespace stereo::aggregation::fused_internal {

uint8_t* GrowingBuffer::Get(size_t bytes) {
  if (bytes > size_) {
    data_.reset();
    // From 2 MiB on: 2 MiB-aligned and advised for transparent huge pages before the first touch.
    // The one-pass state streams W x H x D x 1.25 bytes through 4 KiB pages otherwise, a TLB miss
    // every 4 KiB on both sweeps (2964x2000, D = 512, 2 threads, alternated: ~-11 % CPU).
    constexpr size_t kHugePage = size_t{2} << 20;
    const size_t align = bytes >= kHugePage ? kHugePage : 64;
    const size_t rounded = (bytes + align - 1) / align * align;
    data_.reset(static_cast<uint8_t*>(std::aligned_alloc(align, rounded)));
    if (!data_) throw std::bad_alloc();
#if defined(__linux__) && defined(MADV_HUGEPAGE)
    if (align == kHugePage) madvise(data_.get(), rounded, MADV_HUGEPAGE);  // advice only
#endif
    size_ = bytes;
  }
  return data_.get();
}

#ifdef STEREO_SIMD_X86
using namespace sgm_internal;

namespace {

struct SweepSizes {
  size_t sweep_bytes = 0, checkpoint_bytes = 0;
};

SweepSizes SizesOf(const Problem& p) {
  SweepSizes sizes;
  WithSweepType(p, [&](auto tag) {
    using SweepT = typename decltype(tag)::type;
    SweepT sweep(p, false);
    sizes.sweep_bytes = sweep.rings().Bytes();
    sizes.checkpoint_bytes = sweep.rings().StateBytes();
  });
  return sizes;
}

// The rows split at M = H / 2 (where the one-pass kernel's sweeps meet) into blocks of B rows
// counted outwards from M: top block t covers [max(0, M - (t + 1) B), M - t B), bottom block u
// covers [M + u B, min(H, M + (u + 1) B)).
struct Blocks {
  Blocks(const Problem& p, int block_rows)
      : height(p.height), middle(p.height / 2), rows(block_rows), top((middle + rows - 1) / rows),
        bottom((height - middle + rows - 1) / rows) {}
  int TopBegin(int t) const { return std::max(0, middle - (t + 1) * rows); }
  int TopEnd(int t) const { return middle - t * rows; }
  int BottomBegin(int u) const { return middle + u * rows; }
  int BottomEnd(int u) const { return std::min(height, middle + (u + 1) * rows); }
  // The same for the top (bottom = false) or the bottom half.
  int Count(bool bottom_half) const { return bottom_half ? bottom : top; }
  int Begin(bool bottom_half, int n) const { return bottom_half ? BottomBegin(n) : TopBegin(n); }
  int End(bool bottom_half, int n) const { return bottom_half ? BottomEnd(n) : TopEnd(n); }
  // Rows the blocks past the first on each side hold (swept again in pass 2).
  long long RecomputedRows() const {
    return static_cast<long long>(top > 0 ? TopBegin(0) : 0) + (bottom > 0 ? height - BottomEnd(0) : 0);
  }
  // Checkpoint slot of top block t >= 1 (or bottom block u >= 1), and the slots of each side.
  static size_t Slot(int block) { return static_cast<size_t>(block - 1); }
  int TopSlots() const { return std::max(0, top - 1); }
  int BottomSlots() const { return std::max(0, bottom - 1); }
  int height, middle, rows, top, bottom;
};

// The row buffers of one sweep: a Hamming row, sums, and the Hamming scratch.
struct RowBuffers {
  explicit RowBuffers(size_t row_elems) : costs(row_elems + 64), sums(row_elems + 32) {}
  std::vector<uint8_t> costs;
  std::vector<uint16_t> sums;
  std::vector<uint64_t> scratch;
};

// One sweep's rows with what the plan keeps of them: sums into a block buffer (packed or
// uint16), sums added from one and the WTA run on the total, or path costs only.
template <typename SweepT>
class BlockRows {
 public:
  BlockRows(const BoundedRun& run, const BoundedPlan& plan)
      : run_(run), plan_(plan), rows_(static_cast<size_t>(run.p->width) * run.stride),
        by_parts_(RowsGoByParts(static_cast<size_t>(run.p->width) * run.stride, *run.wta, run.p->nd)) {}

  // Image row y as sweep row i, path costs only.
  void PathsOnly(SweepT* sweep, int i, int y) {
    Hamming(y);
    sweep->Row(i, rows_.costs.data(), nullptr, nullptr, false, run_.stride);
    RowSwept(*run_.p);
  }
  // Image row y as sweep row i, its sums to `state` (one row of the block buffer).
  void Store(SweepT* sweep, int i, int y, uint8_t* state) {
    Hamming(y);
    if (plan_.packed) {
      sweep->Row(i, rows_.costs.data(), nullptr, rows_.sums.data(), false, run_.stride, {state, nullptr});
    } else {
      sweep->Row(i, rows_.costs.data(), nullptr, reinterpret_cast<uint16_t*>(state), false, run_.stride);
    }
    RowSwept(*run_.p);
  }
  // Image row y as sweep row i, its sums added to `state`'s, then the row's WTA (part by part for
  // rows too large to stay in L2: fused_row_parts.h).
  void Finish(SweepT* sweep, int i, int y, const uint8_t* state) {
    Hamming(y);
    float* left_row = run_.disparity->values.ptr<float>(y);
    float* right_row = run_.disparity_right ? run_.disparity_right->values.ptr<float>(y) : nullptr;
    if constexpr (SweepT::kRowParts) {
      if (by_parts_) {
        const uint16_t* state16 = plan_.packed ? nullptr : reinterpret_cast<const uint16_t*>(state);
        SecondSweepByParts(sweep, *run_.p, i, run_.stride, run_.dmin, rows_.costs.data(), state16,
                           plan_.packed ? state : nullptr, rows_.sums.data(), &winners_, left_row, right_row);
        RowSwept(*run_.p);
        return;
      }
    }
    if (plan_.packed) {
      sweep->Row(i, rows_.costs.data(), nullptr, rows_.sums.data(), false, run_.stride, {nullptr, state});
    } else {
      sweep->Row(i, rows_.costs.data(), reinterpret_cast<const uint16_t*>(state), rows_.sums.data(), false,
                 run_.stride);
    }
    RowSwept(*run_.p);
    wta_internal::WtaRowU16(rows_.sums.data(), run_.p->width, run_.p->nd, run_.stride, run_.dmin, *run_.wta,
                            left_row, right_row, &wta_scratch_);
  }

 private:
  void Hamming(int y) {
    census::HammingCostRow(*run_.left, *run_.right, y, run_.dmin, run_.p->nd, rows_.costs.data(), &rows_.scratch,
                           run_.stride);
  }
  const BoundedRun& run_;
  const BoundedPlan& plan_;
  RowBuffers rows_;
  wta_internal::RowScratch wta_scratch_;
  bool by_parts_;  // only read where SweepT::kRowParts
  wta_internal::RowWinnersByParts winners_;
};

// Rows [begin, end) in the order a sweep runs them (top-down forward, bottom-up backward):
// f(sweep row, image row).
template <typename F>
void InSweepOrder(bool backward, int height, int begin, int end, const F& f) {
  for (int n = 0; n < end - begin; ++n) {
    const int y = backward ? end - 1 - n : begin + n;
    f(backward ? height - 1 - y : y, y);
  }
}

// The sweep row where a sweep enters image rows [begin, end) (0: it starts there, no state).
int EntryRow(bool backward, int height, int begin, int end) { return backward ? height - end : begin; }

// Pass 1 of one sweep: its own half (the forward sweep the top, the backward one the bottom), from
// the far block to the middle, saving its state before each block n >= 1 it does not start in
// (checkpoint slot n) and keeping the sums of block 0 (the first that pass 2 needs) in `state`.
template <typename SweepT>
void Pass1(const Blocks& blocks, bool backward, SweepT* sweep, BlockRows<SweepT>* rows, uint8_t* checkpoints,
           uint8_t* state, const BoundedPlan& plan) {
  const int h = blocks.height;
  for (int n = blocks.Count(backward) - 1; n >= 0; --n) {
    const int begin = blocks.Begin(backward, n), end = blocks.End(backward, n);
    const int entry = EntryRow(backward, h, begin, end);
    if (n > 0 && entry > 0) sweep->rings().SaveState(entry, checkpoints + Blocks::Slot(n) * plan.checkpoint_bytes);
    InSweepOrder(backward, h, begin, end, [&](int i, int y) {
      if (n == 0) {
        rows->Store(sweep, i, y, state + static_cast<size_t>(y - begin) * plan.row_state_bytes);
      } else {
        rows->PathsOnly(sweep, i, y);
      }
    });
  }
}

// Pass 2 of one sweep: on through the other half from the middle; before each block n >= 1 a
// second sweep of the other direction, restored from the block's checkpoint, puts the block's
// sums in `state` (block 0's are there from pass 1), which this sweep's rows then add and finish.
template <typename SweepT>
void Pass2(const Problem& p, const Blocks& blocks, bool backward, SweepT* sweep, BlockRows<SweepT>* rows,
           const uint8_t* checkpoints, uint8_t* state, const BoundedPlan& plan) {
  const int h = blocks.height;
  const bool side = !backward;  // the other half: the backward sweep's is the bottom one
  std::optional<SweepT> other;
  for (int n = 0; n < blocks.Count(side); ++n) {
    const int begin = blocks.Begin(side, n), end = blocks.End(side, n);
    const auto state_row = [&](int y) { return state + static_cast<size_t>(y - begin) * plan.row_state_bytes; };
    if (n > 0) {
      if (!other) other.emplace(p, !backward);
      // A sweep at its row 0 reads no carried state: the block it starts in needs no restore.
      const int entry = EntryRow(!backward, h, begin, end);
      if (entry > 0) other->rings().RestoreState(entry, checkpoints + Blocks::Slot(n) * plan.checkpoint_bytes);
      InSweepOrder(!backward, h, begin, end, [&](int i, int y) { rows->Store(&*other, i, y, state_row(y)); });
      _mm_sfence();  // the packed rows are streamed
    }
    InSweepOrder(backward, h, begin, end, [&](int i, int y) { rows->Finish(sweep, i, y, state_row(y)); });
  }
}

}  // namespace

BoundedPlan PlanBounded(const Problem& p, int stride, bool packed, size_t budget) {
  const SweepSizes sizes = SizesOf(p);
  const size_t row_elems = static_cast<size_t>(p.width) * stride;
  const size_t row_state_bytes = packed ? PackedStateBytes(p.width, p.nd) : (row_elems * 2 + 63) / 64 * 64;
  const size_t row_buffers = row_elems * 3 + 96 + static_cast<size_t>(p.width) * 16;  // costs, sums, scratch
  const auto plan_for = [&](int b) {
    const Blocks blocks(p, b);
    BoundedPlan plan;
    plan.block_rows = b;
    plan.blocks = blocks.top + blocks.bottom;
    plan.checkpoint_bytes = sizes.checkpoint_bytes;
    plan.packed = packed;
    plan.row_state_bytes = row_state_bytes;
    // Checkpoint slots for blocks 1.. on each side; at most four sweeps (two in pass 1, a second
    // one beside each in pass 2), each with its row buffers; two blocks of sums.
    const size_t checkpoints = static_cast<size_t>(blocks.TopSlots() + blocks.BottomSlots()) * sizes.checkpoint_bytes;
    plan.bytes = checkpoints + 4 * (sizes.sweep_bytes + row_buffers) + 2 * static_cast<size_t>(b) * row_state_bytes;
    return plan;
  };
  BoundedPlan smallest = plan_for(p.height);
  for (int b = 1; b < p.height; ++b) {
    const BoundedPlan plan = plan_for(b);
    if (plan.bytes < smallest.bytes) smallest = plan;
  }
  if (budget == 0) return smallest;
  for (int b = p.height; b > smallest.block_rows; --b) {
    const BoundedPlan plan = plan_for(b);
    if (plan.bytes <= budget) return plan;
  }
  return smallest;
}

long long BoundedRowsSwept(const Problem& p, const BoundedPlan& plan) {
  // Both sweeps over their halves in pass 1 and over the other halves in pass 2; the blocks past
  // the first on each side once more.
  return 2LL * p.height + Blocks(p, plan.block_rows).RecomputedRows();
}

// Method (fused_bounded.h): pass 1 is the one-pass kernel's first half, each sweep over its half
// of the rows, keeping only the sums of the block next to the middle plus checkpoints; pass 2 is
// its second half, each sweep finishing the other half's rows, with the sums of each block after
// the first recomputed from a checkpoint just before the sweep reaches it.
void RunBounded(const BoundedRun& run, const BoundedPlan& plan, BoundedBuffers* buffers) {
  const Problem& p = *run.p;
  WithSweepType(p, [&](auto tag) {
    using SweepT = typename decltype(tag)::type;
    const Blocks blocks(p, plan.block_rows);
    uint8_t* forward_checkpoints = buffers->forward_checkpoints.Get(blocks.TopSlots() * plan.checkpoint_bytes);
    uint8_t* backward_checkpoints = buffers->backward_checkpoints.Get(blocks.BottomSlots() * plan.checkpoint_bytes);
    if (buffers->block_state.size() < 2) buffers->block_state.resize(2);
    // Top blocks' sums (the forward sweep's, finished by the backward one) and bottom blocks'.
    uint8_t* top_state = buffers->block_state[0].Get(static_cast<size_t>(plan.block_rows) * plan.row_state_bytes);
    uint8_t* bottom_state = buffers->block_state[1].Get(static_cast<size_t>(plan.block_rows) * plan.row_state_bytes);
    SweepT forward(p, false, CostRows::kJustComputed), backward(p, true, CostRows::kJustComputed);
    BlockRows<SweepT> forward_rows(run, plan), backward_rows(run, plan);
    ParallelFor(0, 2, 1, [&](int b, int e) {
      for (int s = b; s < e; ++s) {
        if (s == 0) {
          Pass1(blocks, false, &forward, &forward_rows, forward_checkpoints, top_state, plan);
        } else {
          Pass1(blocks, true, &backward, &backward_rows, backward_checkpoints, bottom_state, plan);
        }
        _mm_sfence();  // the packed rows are streamed
      }
    });
    ParallelFor(0, 2, 1, [&](int b, int e) {
      for (int s = b; s < e; ++s) {
        if (s == 0) {
          Pass2(p, blocks, false, &forward, &forward_rows, backward_checkpoints, bottom_state, plan);
        } else {
          Pass2(p, blocks, true, &backward, &backward_rows, forward_checkpoints, top_state, plan);
        }
      }
    });
  });
}

#endif
}  // namespace stereo::aggregation::fused_internal
