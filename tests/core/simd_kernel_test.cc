// The tail masks of stereo/base/simd_kernel.h: every kernel that loads or stores a vector's last,
// partial block relies on them to touch exactly the first n lanes.
#include <algorithm>
#include <cstdint>

#include <gtest/gtest.h>

#include "stereo/base/simd_kernel.h"

#if (defined(__x86_64__) || defined(__i386__)) && (defined(__GNUC__) || defined(__clang__))

namespace stereo::simd {
namespace {

// first_lanes(n) for n from below 0 to past the vector: popcount and value of the first n bits.
template <typename Mask>
void ExpectFirstLanes(Mask (*first_lanes)(int), int lanes) {
  const uint64_t all = (uint64_t{1} << lanes) - 1;
  for (int n = -3; n <= lanes + 8; ++n) {
    const uint64_t mask = first_lanes(n);
    const int expected = std::clamp(n, 0, lanes);
    EXPECT_EQ(__builtin_popcountll(mask), expected) << lanes << " lanes, n = " << n;
    EXPECT_EQ(mask, expected == 0 ? 0u : (all >> (lanes - expected))) << lanes << " lanes, n = " << n;
  }
}

TEST(SimdKernel, FirstLanes16HoldsExactlyTheFirstNLanes) {
  ExpectFirstLanes(&FirstLanes16, 16);
  EXPECT_EQ(FirstLanes16(15), 0x7FFFu);
}

TEST(SimdKernel, FirstLanes32HoldsExactlyTheFirstNLanes) {
  ExpectFirstLanes(&FirstLanes32, 32);
  EXPECT_EQ(FirstLanes32(31), 0x7FFFFFFFu);
}

}  // namespace
}  // namespace stereo::simd

#else
TEST(SimdKernel, NotAnX86Build) { GTEST_SKIP() << "the tail masks exist only on x86"; }
#endif
