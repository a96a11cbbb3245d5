// The buffer pool's footprint rule: cached (dead) buffers never push the pool above the high-water
// mark of live bytes, so a NoGrad pass holds no more than its largest live set.
#include <gtest/gtest.h>

#include <vector>

#include "buffer_pool.h"
#include "stereo/nn/autograd.h"
#include "stereo/nn/ops.h"
#include "stereo/nn/tensor.h"

namespace stereo::nn {
namespace {

// A chain whose every step has a new size: nothing dead can be reused within one pass.
void GrowingChain() {
  Tensor x = Tensor::Ones({1, 1, 8, 16, 16});
  for (int i = 0; i < 6; ++i) {
    Tensor y = InterpolateTrilinear(x, x.size(2) + 4, x.size(3) + 4, x.size(4) + 4, false);
    x = y;
  }
  EXPECT_GT(x.Get(0), 0.0);
}

TEST(BufferPool, NoGradFootprintStaysAtTheLivePeak) {
  NoGradGuard no_grad;
  ClearBufferPool();
  SetPoolFootprintBound(false);
  ResetPoolPeaks();
  GrowingChain();
  const PoolUsage unbounded = GetPoolUsage();
  ClearBufferPool();
  SetPoolFootprintBound(true);
  ResetPoolPeaks();
  GrowingChain();
  const PoolUsage bounded = GetPoolUsage();
  // Both runs have the same live peak (two consecutive activations).
  EXPECT_EQ(bounded.peak_live_bytes, unbounded.peak_live_bytes);
  // Without the bound every dead activation stays cached: well above the live peak.
  EXPECT_GT(unbounded.peak_total_bytes, unbounded.peak_live_bytes * 3 / 2);
  // With it the pool never holds more than the live peak.
  EXPECT_LE(bounded.peak_total_bytes, bounded.peak_live_bytes);
  EXPECT_EQ(bounded.live_bytes, 0);
}

TEST(BufferPool, RepeatedTrainingPassesReuseEveryBuffer) {
  ClearBufferPool();
  ResetPoolPeaks();
  GrowingChain();  // first pass: every buffer is new
  const BufferPoolStats before = GetBufferPoolStats();
  for (int i = 0; i < 3; ++i) GrowingChain();
  const BufferPoolStats after = GetBufferPoolStats();
  // Grad mode (no tape here, but GradEnabled): same sizes again are all served from the cache.
  EXPECT_EQ(after.allocations, before.allocations);
  EXPECT_GE(after.reuses - before.reuses, 3 * 7);
}

TEST(BufferPool, ClearReturnsEverything) {
  { Tensor t = Tensor::Empty({1000, 33}); }
  EXPECT_GT(GetPoolUsage().cached_bytes, 0);
  ClearBufferPool();
  EXPECT_EQ(GetPoolUsage().cached_bytes, 0);
  EXPECT_EQ(GetBufferPoolStats().cached_bytes, 0);
}

}  // namespace
}  // namespace stereo::nn
