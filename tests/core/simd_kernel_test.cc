// The tail masks of stereo/base/simd_kernel.h: every kernel that loads or stores a vector's last,
// partial block relies on them to touch exactly the first n lanes.
#include <gtest/gtest.h>

#include "stereo/base/simd_kernel.h"

#if (defined(__x86_64__) || defined(__i386__)) && (defined(__GNUC__) || defined(__clang__))

namespace stereo::simd {
namespace {

TEST(SimdKernel, FirstLanes16HoldsExactlyTheFirstNLanes) {
  for (int n = -3; n <= 20; ++n) {
    const unsigned mask = FirstLanes16(n);
    const int expected = n < 0 ? 0 : (n > 16 ? 16 : n);
    EXPECT_EQ(__builtin_popcount(mask), expected) << "n = " << n;
    EXPECT_EQ(mask, expected == 0 ? 0u : (0xFFFFu >> (16 - expected))) << "n = " << n;
  }
  EXPECT_EQ(FirstLanes16(1), 0x0001u);
  EXPECT_EQ(FirstLanes16(15), 0x7FFFu);
  EXPECT_EQ(FirstLanes16(16), 0xFFFFu);
}

TEST(SimdKernel, FirstLanes32HoldsExactlyTheFirstNLanes) {
  for (int n = -3; n <= 40; ++n) {
    const uint32_t mask = FirstLanes32(n);
    const int expected = n < 0 ? 0 : (n > 32 ? 32 : n);
    EXPECT_EQ(__builtin_popcount(mask), expected) << "n = " << n;
    EXPECT_EQ(mask, expected == 0 ? 0u : (0xFFFFFFFFu >> (32 - expected))) << "n = " << n;
  }
  EXPECT_EQ(FirstLanes32(31), 0x7FFFFFFFu);
  EXPECT_EQ(FirstLanes32(32), 0xFFFFFFFFu);
}

}  // namespace
}  // namespace stereo::simd

#else
TEST(SimdKernel, NotAnX86Build) { GTEST_SKIP() << "the tail masks exist only on x86"; }
#endif
