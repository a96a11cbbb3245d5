// Private to the fused census > sgm > wta kernel: the same result in memory that does not grow
// with the image height, for inputs whose full first-sweep state (W x H x D sums) would not fit.
//
// Method (checkpointed sweeps, exact): the rows are split at M = H / 2, where the one-pass kernel's
// sweeps meet, and each half into blocks of B rows counted outwards from M.
//   1. As in the one-pass kernel, the forward sweep runs the top half and the backward sweep the
//      bottom half, concurrently; each keeps the sums of only the block next to M, and before
//      every other block of its half saves what it carries into the block's first row
//      (PathRings::SaveState: the previous row's path costs and minima of each non-horizontal
//      direction, about 3 x W x D bytes for 8 paths).
//   2. Each sweep goes on through the other half, adding its sums to the stored ones and running
//      WTA on each row, as the one-pass kernel's second sweep does; before it reaches each block
//      past the first, a second sweep of the other direction, restored from that block's
//      checkpoint, recomputes the block's sums into the same buffer.
// Every path cost and sum is the one-pass kernel's (integer arithmetic, same recursion), so the
// disparities are bit-identical to it and to the staged chain. The price is a second run of the
// blocks past the first on each side (H - 2B rows, paths and sums, with their Hamming rows);
// memory is about (H / B - 2) checkpoints, four sweeps' rings and 2 B W D bytes of block sums.
// (The previous form ran both sweeps over the whole image once more, ~2 H rows: at 1500x1000,
// D = 256, --max-memory 200M, 2 threads, it took ~288 against ~240 ms CPU, loaded machine.)
#pragma once

#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <memory>
#include <vector>

#include "sgm_internal.h"
#include "stereo/aggregation/wta.h"
#include "stereo/census/census_costs.h"
#include "stereo/core/disparity_map.h"

namespace stereo::aggregation::fused_internal {

// 64-byte aligned bytes that only grow; contents are neither kept nor initialised. From 2 MiB on
// the storage is 2 MiB-aligned and advised for transparent huge pages (fused_bounded.cc).
class GrowingBuffer {
 public:
  uint8_t* Get(size_t bytes);

 private:
  struct Free {
    void operator()(uint8_t* p) const { std::free(p); }
  };
  std::unique_ptr<uint8_t, Free> data_;
  size_t size_ = 0;
};

// What bounded runs reuse from frame to frame (no allocation, no page faults once grown).
struct BoundedBuffers {
  GrowingBuffer forward_checkpoints, backward_checkpoints;
  std::vector<GrowingBuffer> block_state;  // the top and the bottom blocks' sums
};

// Blocks and bytes of one bounded run.
struct BoundedPlan {
  int block_rows = 1, blocks = 1;  // blocks on both sides of the middle
  size_t checkpoint_bytes = 0;  // one sweep's carried state
  bool packed = false;          // block sums in 10 bits (sgm_packed_state.h), else uint16
  size_t row_state_bytes = 0;   // one row of block sums
  size_t bytes = 0;             // everything the run allocates: checkpoints, sweeps, block buffers
};

// A plan for problem p with `stride` elements per pixel (D rounded up to 32): budget 0 = the one
// with the fewest bytes; else the tallest blocks whose plan fits the budget (fewer checkpoints),
// or the fewest bytes when none fits.
// `packed`: the sums fit 10 bits (4 and 8 paths, as in the one-pass kernel).
BoundedPlan PlanBounded(const sgm_internal::Problem& p, int stride, bool packed, size_t budget);

// What a bounded run reads and writes.
struct BoundedRun {
  const sgm_internal::Problem* p;
  const census::CensusDescriptors* left;
  const census::CensusDescriptors* right;
  int dmin;
  int stride;
  const WtaOptions* wta;
  DisparityMap* disparity;
  DisparityMap* disparity_right;  // null unless wta(right=true)
};

// Rows the run sweeps in all (for the progress counter): both sweeps over every row, and the
// blocks past the first on each side once more.
long long BoundedRowsSwept(const sgm_internal::Problem& p, const BoundedPlan& plan);

// Runs the method above; p.progress counts the rows.
void RunBounded(const BoundedRun& run, const BoundedPlan& plan, BoundedBuffers* buffers);

}  // namespace stereo::aggregation::fused_internal
