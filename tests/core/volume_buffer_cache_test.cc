// CostVolume buffers in the toolkit's one recycling allocator (stereo/base/buffer_allocator.h).
#include <cstdint>
#include <cstring>
#include <string>

#include <gtest/gtest.h>

#include "stereo/base/buffer_allocator.h"
#include "stereo/base/error.h"
#include "stereo/core/cost_volume.h"

namespace stereo {
namespace {

size_t CachedVolumeBytes() { return static_cast<size_t>(GetBufferUsage().cached_bytes); }

class VolumeCacheTest : public ::testing::Test {
 protected:
  void SetUp() override {
    ReleaseCachedBuffers();
    SetBufferCacheLimit(kDefaultBufferCacheLimit);
  }
  void TearDown() override { SetUp(); }
};

TEST_F(VolumeCacheTest, FreedBigBuffersAreReusedBestFit) {
  const void* small_buffer;
  const void* big_buffer;
  {
    CostVolume small(256, 64, 0, 64, CostType::kU8, Polarity::kCost);   // 1 MiB
    CostVolume big(256, 64, 0, 64, CostType::kU16, Polarity::kCost);    // 2 MiB
    small_buffer = small.raw();
    big_buffer = big.raw();
  }
  EXPECT_EQ(CachedVolumeBytes(), 3u << 20);
  // A 1.75 MiB volume fits only the big buffer (0.25 MiB to spare: under a quarter of the
  // request); then a 1 MiB one gets the small buffer.
  CostVolume a(256, 112, 0, 64, CostType::kU8, Polarity::kCost);
  EXPECT_EQ(a.raw(), big_buffer);
  EXPECT_EQ(CachedVolumeBytes(), 1u << 20);
  CostVolume b(256, 64, 0, 16, CostType::kF32, Polarity::kCost);
  EXPECT_EQ(b.raw(), small_buffer);
  EXPECT_EQ(CachedVolumeBytes(), 0u);
  EXPECT_EQ(reinterpret_cast<uintptr_t>(b.raw()) % 64, 0u);
}

TEST_F(VolumeCacheTest, AMuchSmallerRequestDoesNotPinABigCachedBuffer) {
  const void* big_buffer;
  {
    CostVolume big(1024, 1024, 0, 4, CostType::kU8, Polarity::kCost);  // 4 MiB
    big_buffer = big.raw();
  }
  ASSERT_EQ(CachedVolumeBytes(), 4u << 20);
  // 1.5 MiB would leave 2.5 MiB of the cached buffer unused (and counted live): a new buffer.
  CostVolume small(1024, 1024, 0, 3, CostType::kU8, Polarity::kCost);
  small.Reset(1024, 512, 0, 3, CostType::kU8, Polarity::kCost);  // 1.5 MiB
  EXPECT_NE(small.raw(), big_buffer);
  // 3.5 MiB leaves 0.5 MiB (under a quarter): the cached buffer is reused.
  CostVolume large(1024, 512, 0, 7, CostType::kU8, Polarity::kCost);
  EXPECT_EQ(large.raw(), big_buffer);
}

TEST_F(VolumeCacheTest, LimitEvictsOldestAndZeroDisablesReuse) {
  SetBufferCacheLimit(3u << 20);
  { CostVolume v1(1024, 1024, 0, 1, CostType::kU8, Polarity::kCost); }  // 1 MiB
  { CostVolume v2(1024, 1024, 0, 2, CostType::kU8, Polarity::kCost); }  // 2 MiB
  EXPECT_EQ(CachedVolumeBytes(), 3u << 20);
  { CostVolume v3(1024, 1024, 0, 2, CostType::kU16, Polarity::kCost); }  // 4 MiB: over the limit
  EXPECT_EQ(CachedVolumeBytes(), 3u << 20) << "a buffer larger than the limit is freed at once";
  CostVolume keep(1024, 1024, 0, 1, CostType::kU16, Polarity::kCost);    // takes the 2 MiB one
  EXPECT_EQ(CachedVolumeBytes(), 1u << 20);
  SetBufferCacheLimit(0);
  EXPECT_EQ(CachedVolumeBytes(), 0u);
  { CostVolume v4(1024, 1024, 0, 1, CostType::kU8, Polarity::kCost); }
  EXPECT_EQ(CachedVolumeBytes(), 0u);
}

TEST_F(VolumeCacheTest, SmallBuffersKeepTheirSizeClassAndReusedVolumesStayUsable) {
  { CostVolume tiny(31, 7, -3, 5, CostType::kF32, Polarity::kCost); }  // 4340 bytes
  EXPECT_EQ(CachedVolumeBytes(), 5120u) << "below 1 MiB: size class 4096 + 1024";
  ReleaseCachedBuffers();
  CostVolume v(512, 512, 0, 8, CostType::kU8, Polarity::kCost);
  v.Fill(7);
  const void* buffer = v.raw();
  v = CostVolume();  // releases the buffer
  CostVolume w(512, 512, 0, 8, CostType::kU8, Polarity::kCost);
  ASSERT_EQ(w.raw(), buffer);
  w.Fill(3);
  EXPECT_EQ(w.at<uint8_t>(511, 511, 7), 3);
  CostVolume copy(w);
  EXPECT_NE(copy.raw(), w.raw());
  EXPECT_EQ(std::memcmp(copy.raw(), w.raw(), w.size_bytes()), 0);
}

TEST_F(VolumeCacheTest, AVolumeBeyondAnOpenBudgetIsRefusedNamingTheBytes) {
  MemoryBudgetOptions options;
  options.max_bytes = 3u << 20;
  options.what = "test volumes";
  ScopedMemoryBudget budget(options);
  CostVolume a(1024, 1024, 0, 2, CostType::kU8, Polarity::kCost);  // 2 MiB: fits
  try {
    CostVolume b(1024, 1024, 0, 2, CostType::kU8, Polarity::kCost);  // 4 MiB in all
    FAIL() << "expected a ResourceError";
  } catch (const ResourceError& e) {
    EXPECT_EQ(std::string(e.what()).rfind("test volumes needs at least 4194304 bytes but the memory budget is 3145728 bytes", 0),
              0u) << e.what();
  }
  a = CostVolume();
  CostVolume c(1024, 1024, 0, 3, CostType::kU8, Polarity::kCost);  // 3 MiB once a is freed
  EXPECT_EQ(c.size_bytes(), 3u << 20);
}

}  // namespace
}  // namespace stereo
