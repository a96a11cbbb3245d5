// Tensor storage in the toolkit's one recycling allocator (stereo/base/buffer_allocator.h): the
// footprint rule (cached, dead buffers never push it above the high-water mark of live bytes, so
// a NoGrad pass holds no more than its largest live set) and the memory budget of a network run.
#include <gtest/gtest.h>

#include <string>
#include <vector>

#include "stereo/base/buffer_allocator.h"
#include "stereo/base/error.h"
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
  ReleaseCachedBuffers();
  BufferUsage unbounded;
  {
    MemoryBudgetOptions keep_everything;
    keep_everything.bound_cache_to_live_peak = false;
    ScopedMemoryBudget scope(keep_everything);
    ResetBufferPeaks();
    GrowingChain();
    unbounded = GetBufferUsage();
  }
  ReleaseCachedBuffers();
  ResetBufferPeaks();
  GrowingChain();
  const BufferUsage bounded = GetBufferUsage();
  // Both runs have the same live peak (two consecutive activations).
  EXPECT_EQ(bounded.peak_live_bytes, unbounded.peak_live_bytes);
  // Without the bound every dead activation stays cached: well above the live peak.
  EXPECT_GT(unbounded.peak_total_bytes, unbounded.peak_live_bytes * 3 / 2);
  // With it the pool never holds more than the live peak.
  EXPECT_LE(bounded.peak_total_bytes, bounded.peak_live_bytes);
  EXPECT_EQ(bounded.live_bytes, 0);
}

TEST(BufferPool, RepeatedTrainingPassesReuseEveryBuffer) {
  ReleaseCachedBuffers();
  ResetBufferPeaks();
  GrowingChain();  // first pass: every buffer is new
  const BufferUsage before = GetBufferUsage();
  for (int i = 0; i < 3; ++i) GrowingChain();
  const BufferUsage after = GetBufferUsage();
  // Grad mode (no tape here, but GradEnabled): same sizes again are all served from the cache.
  EXPECT_EQ(after.allocations, before.allocations);
  EXPECT_GE(after.reuses - before.reuses, 3 * 7);
}

TEST(BufferPool, ClearReturnsEverything) {
  { Tensor t = Tensor::Empty({1000, 33}); }
  EXPECT_GT(GetBufferUsage().cached_bytes, 0);
  ReleaseCachedBuffers();
  EXPECT_EQ(GetBufferUsage().cached_bytes, 0);
  EXPECT_EQ(GetBufferUsage().cached_bytes, 0);
}

// A conv chain's activations: 1x4x12x20x24 input, two 3x3x3 convs to 8 channels.
Tensor ConvChain() {
  Rng rng(5);
  Tensor x = Tensor::Rand({1, 4, 12, 20, 24}, -1, 1, &rng);
  Tensor w1 = Tensor::Rand({8, 4, 3, 3, 3}, -0.1, 0.1, &rng), w2 = Tensor::Rand({8, 8, 3, 3, 3}, -0.1, 0.1, &rng);
  Conv3dParams same;
  same.padding = {1, 1, 1};
  return Relu(Conv3d(Relu(Conv3d(x, w1, Tensor(), same)), w2, Tensor(), same));
}

TEST(MemoryBudget, ANetworkRunFailsAboveTheBudgetNamingNeededAndAllowedBytes) {
  NoGradGuard no_grad;
  const int64_t output_bytes = 8 * 12 * 20 * 24 * 4;  // one activation: 184320 bytes
  {
    MemoryBudgetOptions big;
    big.max_bytes = size_t{1} << 30;
    ScopedMemoryBudget scope(big);
    ResetBufferPeaks();
    const int64_t before = GetBufferUsage().live_bytes;
    Tensor y = ConvChain();
    EXPECT_EQ(y.size(1), 8);
    EXPECT_GE(GetBufferUsage().peak_live_bytes - before, 2 * output_bytes);
  }
  MemoryBudgetOptions small;
  small.max_bytes = static_cast<size_t>(output_bytes);  // not even the input and one activation
  small.what = "conv chain activations";
  ScopedMemoryBudget scope(small);
  const int64_t live_before = GetBufferUsage().live_bytes;
  try {
    ConvChain();
    FAIL() << "expected a ResourceError";
  } catch (const ResourceError& e) {
    const std::string m = e.what();
    EXPECT_EQ(m.find("conv chain activations needs at least "), 0u) << m;
    EXPECT_NE(m.find("the memory budget is " + std::to_string(output_bytes) + " bytes"), std::string::npos) << m;
    const int64_t needed = std::stoll(m.substr(std::string("conv chain activations needs at least ").size()));
    EXPECT_GT(needed, output_bytes);
  }
  EXPECT_EQ(GetBufferUsage().live_bytes, live_before) << "the failed run released what it held";
}

TEST(MemoryBudget, NestedScopesAreAllCheckedAndClosedScopesNoLonger) {
  MemoryBudgetOptions outer;
  outer.max_bytes = 3 * 4096;
  ScopedMemoryBudget a(outer);
  Tensor t1 = Tensor::Empty({1024});  // 4 KiB
  {
    MemoryBudgetOptions inner;
    inner.max_bytes = 2 * 4096;
    ScopedMemoryBudget b(inner);
    Tensor t2 = Tensor::Empty({1024});
    EXPECT_THROW(Tensor::Empty({2048}), ResourceError) << "inner: 4 KiB held + 8 KiB > 8 KiB";
  }
  Tensor t3 = Tensor::Empty({2048});  // outer: 4 + 8 KiB <= 12 KiB
  EXPECT_THROW(Tensor::Empty({1024}), ResourceError) << "outer: 16 KiB > 12 KiB";
  MemoryBudgetOptions bad;
  bad.what = "";
  EXPECT_THROW(ScopedMemoryBudget{bad}, InvalidArgument);
}

}  // namespace
}  // namespace stereo::nn
