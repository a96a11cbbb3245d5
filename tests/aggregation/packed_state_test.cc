// The fused kernel's 10-bit state (modules/aggregation/src/sgm_packed_state.h): every value that
// can occur, in every lane position, comes back unchanged from the AVX2 and AVX-512 forms, and
// both forms write the same bytes (one layout, whichever path packed it).
#include <cstdint>
#include <cstdlib>
#include <random>
#include <vector>

#include <gtest/gtest.h>

#include "sgm_packed_state.h"
#include "stereo/core/simd.h"

namespace stereo::aggregation::sgm_internal {
namespace {

#ifdef STEREO_SIMD_X86
struct AlignedBytes {
  explicit AlignedBytes(size_t n) : data(static_cast<uint8_t*>(std::aligned_alloc(64, (n + 63) / 64 * 64))) {}
  ~AlignedBytes() { std::free(data); }
  uint8_t* data;
};

// 0..1023 in order (each value in a different lane of its 32-value group), then random values.
std::vector<uint16_t> Values(size_t n) {
  std::vector<uint16_t> v(n);
  std::mt19937 rng(15);
  for (size_t i = 0; i < n; ++i) v[i] = static_cast<uint16_t>(i < 1024 ? i : rng() % 1024);
  return v;
}

TEST(PackedState, FitsOnlyBelow1024) {
  EXPECT_TRUE(PackedStateFits(4, 255));   // 8 paths, Cmax + P2 <= 255: 1020
  EXPECT_TRUE(PackedStateFits(2, 255));   // 4 paths
  EXPECT_FALSE(PackedStateFits(8, 255));  // 16 paths keep uint16
  EXPECT_FALSE(PackedStateFits(4, 256));
  EXPECT_EQ(PackedStateBytes(32), 64u);   // 32 low bytes + 8 high, padded to 64
  EXPECT_EQ(PackedStateBytes(1242 * 128), 198720u);
}

constexpr size_t kN = 32 * 97;  // 3104 values: an odd number of groups

TEST(PackedState, Avx2FormRoundTripsEveryValue) {
  if (static_cast<int>(ActiveSimd()) < static_cast<int>(SimdLevel::kAvx2)) GTEST_SKIP() << "no AVX2 (STEREO_SIMD or the CPU)";
  const std::vector<uint16_t> values = Values(kN);
  AlignedBytes packed(PackedStateBytes(kN));
  PackStateAvx2(values.data(), kN, packed.data);
  std::vector<uint16_t> back(kN, 0xFFFF);
  UnpackStateAvx2(packed.data, kN, back.data());
  EXPECT_EQ(back, values);
  // Value 256 + 5 (lane 5 of group 8): low byte 5, bit 8 is bit 5 of group 8's high word, bit 9 clear.
  const uint64_t* high = reinterpret_cast<const uint64_t*>(packed.data + kN);
  EXPECT_EQ(packed.data[256 + 5], 5);
  EXPECT_EQ((high[8] >> 5) & 1, 1u);
  EXPECT_EQ((high[8] >> (32 + 5)) & 1, 0u);
}

TEST(PackedState, Avx512FormWritesTheSameBytesAndRoundTrips) {
  if (ActiveSimd() != SimdLevel::kAvx512) GTEST_SKIP() << "active path " << SimdLevelName(ActiveSimd()) << ", not avx512";
  const std::vector<uint16_t> values = Values(kN);
  AlignedBytes by_avx2(PackedStateBytes(kN)), by_avx512(PackedStateBytes(kN));
  PackStateAvx2(values.data(), kN, by_avx2.data);
  PackStateAvx512(values.data(), kN, by_avx512.data);
  EXPECT_EQ(std::vector<uint8_t>(by_avx512.data, by_avx512.data + kN + kN / 4),
            std::vector<uint8_t>(by_avx2.data, by_avx2.data + kN + kN / 4));
  std::vector<uint16_t> back(kN, 0xFFFF);
  UnpackStateAvx512(by_avx512.data, kN, back.data());
  EXPECT_EQ(back, values);
}
#endif

}  // namespace
}  // namespace stereo::aggregation::sgm_internal
