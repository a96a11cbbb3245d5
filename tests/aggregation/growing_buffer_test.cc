// fused_internal::GrowingBuffer (fused_bounded.h), the fused kernel's reused state and row
// storage, and sgm_internal::AlignedArray (sgm_rings.h), the sweeps' path rings. Small ones are
// 64-byte aligned; from 2 MiB on the storage is 2 MiB-aligned and advised for transparent huge
// pages (GrowingBuffer itself, AlignedArray through the recycling allocator), checked in
// /proc/self/smaps, where the kernel lists the advice as VmFlags "hg" whatever the THP mode.
#include <cstdint>
#include <cstring>
#include <fstream>
#include <sstream>
#include <string>

#include <gtest/gtest.h>

#include "fused_bounded.h"
#include "sgm_rings.h"

namespace stereo::aggregation::fused_internal {
namespace {

constexpr size_t kHugePage = size_t{2} << 20;

// The VmFlags of the mapping that holds `p`, or "" when /proc/self/smaps has none.
std::string VmFlagsOf(const void* p) {
  std::ifstream smaps("/proc/self/smaps");
  const uintptr_t at = reinterpret_cast<uintptr_t>(p);
  std::string line;
  bool inside = false;
  while (std::getline(smaps, line)) {
    uintptr_t begin = 0, end = 0;
    char dash = 0;
    std::istringstream range(line);
    if (range >> std::hex >> begin >> dash >> end && dash == '-' && line.find(':') > line.find(' ')) {
      inside = at >= begin && at < end;
      continue;
    }
    if (inside && line.rfind("VmFlags:", 0) == 0) return line;
  }
  return "";
}

TEST(GrowingBuffer, SmallRequestsAreAlignedAndWritable) {
  GrowingBuffer buffer;
  uint8_t* p = buffer.Get(1000);
  ASSERT_NE(p, nullptr);
  EXPECT_EQ(reinterpret_cast<uintptr_t>(p) % 64, 0u);
  std::memset(p, 0x5A, 1000);
  EXPECT_EQ(buffer.Get(10), p) << "a smaller request keeps the storage";
}

TEST(GrowingBuffer, LargeRequestsTakeHugePageAdvisedStorage) {
  GrowingBuffer buffer;
  const size_t bytes = 3 * kHugePage + 12345;  // not a multiple of the huge page
  uint8_t* p = buffer.Get(bytes);
  ASSERT_NE(p, nullptr);
  EXPECT_EQ(reinterpret_cast<uintptr_t>(p) % kHugePage, 0u);
  std::memset(p, 0xA5, bytes);  // every byte asked for is there
  EXPECT_EQ(p[bytes - 1], 0xA5);
  EXPECT_EQ(buffer.Get(kHugePage), p) << "a smaller request keeps the storage";
#if defined(__linux__)
  const std::string flags = VmFlagsOf(p);
  if (flags.empty()) GTEST_SKIP() << "no /proc/self/smaps entry for the buffer";
  EXPECT_NE((flags + " ").find(" hg "), std::string::npos) << flags;
#endif
  uint8_t* grown = buffer.Get(5 * kHugePage);
  EXPECT_EQ(reinterpret_cast<uintptr_t>(grown) % kHugePage, 0u);
  std::memset(grown, 1, 5 * kHugePage);
}

TEST(AlignedArray, SmallAndLargeArraysAreAlignedAndFilled) {
  const sgm_internal::AlignedArray<uint8_t> small(1000, 7);
  EXPECT_EQ(reinterpret_cast<uintptr_t>(small.get()) % 64, 0u);
  EXPECT_EQ(small.get()[999], 7);
  const size_t n = kHugePage + 4097;  // a ring of wide, deep rows
  const sgm_internal::AlignedArray<uint16_t> large(n, 0xFFFF);
  EXPECT_EQ(reinterpret_cast<uintptr_t>(large.get()) % kHugePage, 0u);
  for (size_t i = 0; i < n; i += 4093) ASSERT_EQ(large.get()[i], 0xFFFF) << i;
  EXPECT_EQ(large.get()[n - 1], 0xFFFF);
#if defined(__linux__)
  const std::string flags = VmFlagsOf(large.get());
  if (flags.empty()) GTEST_SKIP() << "no /proc/self/smaps entry for the array";
  EXPECT_NE((flags + " ").find(" hg "), std::string::npos) << flags;
#endif
}

}  // namespace
}  // namespace stereo::aggregation::fused_internal
