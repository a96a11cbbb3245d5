// The bounded-memory form of the fused census > sgm > wta kernel (fused_bounded.h).
#include "fused_bounded.h"

#include <algorithm>
#include <cstdint>
#include <new>
#include <vector>

#include "fused_sweep_type.h"  // includes <immintrin.h> on x86
#include "sgm_packed_state.h"
#include "stereo/base/parallel.h"
#include "wta_row.h"

namespace stereo::aggregation::fused_internal {

uint8_t* GrowingBuffer::Get(size_t bytes) {
  if (bytes > size_) {
    data_.reset();
    data_.reset(static_cast<uint8_t*>(std::aligned_alloc(64, (bytes + 63) / 64 * 64)));
    if (!data_) throw std::bad_alloc();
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

// Block k covers rows [k B, min(H, (k + 1) B)). The forward sweep enters it at its row k B, the
// backward sweep (which runs image row H - 1 - i as its row i) at row H - min(H, (k + 1) B).
int BlockBegin(const BoundedPlan& plan, int k) { return k * plan.block_rows; }
int BlockEnd(const Problem& p, const BoundedPlan& plan, int k) {
  return std::min(p.height, (k + 1) * plan.block_rows);
}

// The row buffers of one sweep: a Hamming row, sums, and the Hamming scratch.
struct RowBuffers {
  explicit RowBuffers(size_t row_elems) : costs(row_elems + 64), sums(row_elems + 32) {}
  std::vector<uint8_t> costs;
  std::vector<uint16_t> sums;
  std::vector<uint64_t> scratch;
};

// Pass 1: sweep `backward` over the image, saving the checkpoint of every block it enters but
// the one it starts in; checkpoints[k] belongs to block k + 1 (forward) or block k (backward).
template <typename SweepT>
void CheckpointPass(const BoundedRun& run, const BoundedPlan& plan, bool backward, uint8_t* checkpoints) {
  const Problem& p = *run.p;
  const size_t row_elems = static_cast<size_t>(p.width) * run.stride;
  SweepT sweep(p, backward);
  RowBuffers rows(row_elems);
  for (int k = 1; k < plan.blocks; ++k) {
    // The block this sweep enters k-th, and the sweep row where it does.
    const int block = backward ? plan.blocks - 1 - k : k;
    const int entry = backward ? p.height - BlockEnd(p, plan, block) : BlockBegin(plan, block);
    const int from = backward ? p.height - BlockEnd(p, plan, block + 1) : BlockBegin(plan, block - 1);
    for (int i = from; i < entry; ++i) {
      const int y = backward ? p.height - 1 - i : i;
      census::HammingCostRow(*run.left, *run.right, y, run.dmin, p.nd, rows.costs.data(), &rows.scratch, run.stride);
      sweep.Row(i, rows.costs.data(), nullptr, nullptr, false, run.stride);  // path costs only, no sums
      RowSwept(p);
    }
    sweep.rings().SaveState(entry, checkpoints + static_cast<size_t>(backward ? block : block - 1) * plan.checkpoint_bytes);
  }
}

// Pass 2 for one worker: blocks worker, worker + workers, ... from their checkpoints, with one
// sweep object that runs each block forward, then backward.
template <typename SweepT>
void FinishBlocks(const BoundedRun& run, const BoundedPlan& plan, int worker, const uint8_t* forward_checkpoints,
                  const uint8_t* backward_checkpoints, uint8_t* block_state) {
  const Problem& p = *run.p;
  const size_t row_elems = static_cast<size_t>(p.width) * run.stride;
  SweepT sweep(p, false);
  RowBuffers rows(row_elems);
  wta_internal::RowScratch wta_scratch;
  const auto hamming = [&](int y) {
    census::HammingCostRow(*run.left, *run.right, y, run.dmin, p.nd, rows.costs.data(), &rows.scratch, run.stride);
  };
  for (int k = worker; k < plan.blocks; k += plan.workers) {
    const int begin = BlockBegin(plan, k), end = BlockEnd(p, plan, k);
    const auto state_row = [&](int y) { return block_state + static_cast<size_t>(y - begin) * plan.row_state_bytes; };
    // A sweep at its row 0 reads no carried state: the first block of each needs no restore.
    sweep.set_backward(false);
    if (k > 0) sweep.rings().RestoreState(begin, forward_checkpoints + (k - 1) * plan.checkpoint_bytes);
    for (int y = begin; y < end; ++y) {
      hamming(y);
      if (plan.packed) {
        sweep.Row(y, rows.costs.data(), nullptr, rows.sums.data(), false, run.stride, {state_row(y), nullptr});
      } else {
        sweep.Row(y, rows.costs.data(), nullptr, reinterpret_cast<uint16_t*>(state_row(y)), false, run.stride);
      }
      RowSwept(p);
    }
    _mm_sfence();  // the packed rows are streamed
    const int entry = p.height - end;
    sweep.set_backward(true);
    if (k < plan.blocks - 1) sweep.rings().RestoreState(entry, backward_checkpoints + k * plan.checkpoint_bytes);
    for (int y = end - 1; y >= begin; --y) {
      hamming(y);
      if (plan.packed) {
        sweep.Row(p.height - 1 - y, rows.costs.data(), nullptr, rows.sums.data(), false, run.stride,
                  {nullptr, state_row(y)});
      } else {
        sweep.Row(p.height - 1 - y, rows.costs.data(), reinterpret_cast<const uint16_t*>(state_row(y)),
                  rows.sums.data(), false, run.stride);
      }
      RowSwept(p);
      wta_internal::WtaRowU16(rows.sums.data(), p.width, p.nd, run.stride, run.dmin, *run.wta,
                              run.disparity->values.ptr<float>(y),
                              run.disparity_right ? run.disparity_right->values.ptr<float>(y) : nullptr,
                              &wta_scratch);
    }
  }
}

}  // namespace

BoundedPlan PlanBounded(const Problem& p, int stride, bool packed, int workers, size_t budget) {
  const SweepSizes sizes = SizesOf(p);
  const size_t row_elems = static_cast<size_t>(p.width) * stride;
  const size_t row_state_bytes = packed ? PackedStateBytes(p.width, p.nd) : (row_elems * 2 + 63) / 64 * 64;
  const size_t row_buffers = row_elems * 3 + 96 + static_cast<size_t>(p.width) * 16;  // costs, sums, scratch
  const auto plan_for = [&](int b) {
    BoundedPlan plan;
    plan.block_rows = b;
    plan.blocks = (p.height + b - 1) / b;
    plan.workers = std::max(1, std::min(workers, plan.blocks));
    plan.checkpoint_bytes = sizes.checkpoint_bytes;
    plan.packed = packed;
    plan.row_state_bytes = row_state_bytes;
    const size_t checkpoints = 2 * static_cast<size_t>(plan.blocks - 1) * sizes.checkpoint_bytes;
    const size_t pass1 = 2 * (sizes.sweep_bytes + row_buffers);
    const size_t pass2 = plan.workers * (sizes.sweep_bytes + row_buffers + static_cast<size_t>(b) * row_state_bytes);
    plan.bytes = checkpoints + std::max(pass1, pass2);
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
  // Pass 1: forward up to the last block, backward up to the first; pass 2: every row twice.
  const long long forward = BlockBegin(plan, plan.blocks - 1), backward = p.height - BlockEnd(p, plan, 0);
  return forward + backward + 2LL * p.height;
}

void RunBounded(const BoundedRun& run, const BoundedPlan& plan, BoundedBuffers* buffers) {
  const Problem& p = *run.p;
  WithSweepType(p, [&](auto tag) {
    using SweepT = typename decltype(tag)::type;
    const size_t checkpoint_total = static_cast<size_t>(std::max(0, plan.blocks - 1)) * plan.checkpoint_bytes;
    uint8_t* forward_checkpoints = buffers->forward_checkpoints.Get(checkpoint_total);
    uint8_t* backward_checkpoints = buffers->backward_checkpoints.Get(checkpoint_total);
    if (buffers->block_state.size() < static_cast<size_t>(plan.workers)) buffers->block_state.resize(plan.workers);
    std::vector<uint8_t*> block_state(plan.workers);
    for (int w = 0; w < plan.workers; ++w) {
      block_state[w] = buffers->block_state[w].Get(static_cast<size_t>(plan.block_rows) * plan.row_state_bytes);
    }
    ParallelFor(0, 2, 1, [&](int b, int e) {
      for (int s = b; s < e; ++s) {
        CheckpointPass<SweepT>(run, plan, s == 1, s == 1 ? backward_checkpoints : forward_checkpoints);
      }
    });
    ParallelFor(0, plan.workers, 1, [&](int b, int e) {
      for (int worker = b; worker < e; ++worker) {
        FinishBlocks<SweepT>(run, plan, worker, forward_checkpoints, backward_checkpoints, block_state[worker]);
      }
    });
  });
}

#endif
}  // namespace stereo::aggregation::fused_internal
