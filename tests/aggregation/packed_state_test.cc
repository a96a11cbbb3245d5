// The fused kernel's 10-bit state (modules/aggregation/src/sgm_packed_state.h): its per-pixel
// layout (low bytes at D rounded up to 8, high words per pixel and group): every value that can
// occur, in every lane position, comes back unchanged at odd D and decodes by the layout's
// definition; the AVX2 and AVX-512 forms write the same bytes (one layout, whichever path packed
// it); and the 32- and 64-lane sweeps' packed rows (written forward and backward, read back as
// the add row) give exactly the sums of their uint16 rows.
#include <algorithm>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <memory>
#include <random>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "sgm_internal.h"
#include "sgm_packed_state.h"
#include "sgm_sweep8.h"
#include "sgm_sweep8_avx512.h"
#include "stereo/core/simd.h"

namespace stereo::aggregation::sgm_internal {
namespace {

#ifdef STEREO_SIMD_X86
struct AlignedBytes {
  explicit AlignedBytes(size_t n, uint8_t fill = 0xAB)
      : size((n + 63) / 64 * 64), data(static_cast<uint8_t*>(std::aligned_alloc(64, size))) {
    std::memset(data, fill, size);
  }
  ~AlignedBytes() { std::free(data); }
  AlignedBytes(const AlignedBytes&) = delete;
  AlignedBytes& operator=(const AlignedBytes&) = delete;
  std::vector<uint8_t> Bytes() const { return std::vector<uint8_t>(data, data + size); }
  size_t size;
  uint8_t* data;
};

// Last chunks of 8, 16 and 24 low bytes (the tail stores), a pixel of less than one group.
constexpr int kOddDisparities[] = {13, 23, 37, 45, 70, 100, 129};
constexpr size_t kPixels = 41;

bool HasAvx2() { return static_cast<int>(ActiveSimd()) >= static_cast<int>(SimdLevel::kAvx2); }
bool HasAvx512() { return ActiveSimd() == SimdLevel::kAvx512; }

// kPixels pixels at `stride` values each: 0..1023 in order over the pixels' lanes < nd (so every
// value lands in some lane position), then random values; lanes past nd random too (the sweeps'
// guard lanes are packed as well).
std::vector<uint16_t> Values(int nd, size_t stride) {
  std::vector<uint16_t> v(kPixels * stride);
  std::mt19937 rng(15 + nd);
  size_t counter = 0;
  for (size_t x = 0; x < kPixels; ++x) {
    for (size_t k = 0; k < stride; ++k) {
      const bool valid = k < static_cast<size_t>(nd);
      v[x * stride + k] = static_cast<uint16_t>(valid && counter < 1024 ? counter : rng() % 1024);
      counter += valid;
    }
  }
  return v;
}

// Lanes < nd of two rows of kPixels pixels at `stride`; the first difference, or "" when equal.
std::string FirstDifference(const uint16_t* a, const uint16_t* b, int nd, size_t stride) {
  for (size_t x = 0; x < kPixels; ++x) {
    for (int k = 0; k < nd; ++k) {
      if (a[x * stride + k] != b[x * stride + k]) {
        return "pixel " + std::to_string(x) + " lane " + std::to_string(k) + ": " +
               std::to_string(a[x * stride + k]) + " vs " + std::to_string(b[x * stride + k]);
      }
    }
  }
  return "";
}

// Value k of pixel x read from a packed row by the layout's definition (sgm_packed_state.h).
int NaiveValue(const uint8_t* row, const PackedStateLayout& layout, size_t x, int k) {
  uint64_t high;
  std::memcpy(&high, row + layout.HighOffset() + 8 * (x * layout.groups + k / 32), 8);
  return row[x * layout.low_stride + k] | static_cast<int>((high >> (k % 32)) & 1) << 8 |
         static_cast<int>((high >> (32 + k % 32)) & 1) << 9;
}

TEST(PackedState, FitsOnlyBelow1024) {
  EXPECT_TRUE(PackedStateFits(4, 255));   // 8 paths, Cmax + P2 <= 255: 1020
  EXPECT_TRUE(PackedStateFits(2, 255));   // 4 paths
  EXPECT_FALSE(PackedStateFits(8, 255));  // 16 paths keep uint16
  EXPECT_FALSE(PackedStateFits(4, 256));
}

TEST(PackedState, LayoutPadsEachPixelToEightValues) {
  const PackedStateLayout mid(741, 70);  // Middlebury-Q Motorcycle
  EXPECT_EQ(mid.low_stride, 72u);
  EXPECT_EQ(mid.groups, 3u);
  EXPECT_EQ(mid.HighOffset(), 741u * 72);
  // 96 bytes a pixel (72 + 3 x 8) against 120 at the 32-lane stride; the row padded to 64.
  EXPECT_EQ(PackedStateBytes(741, 70), 71168u);
  EXPECT_EQ(PackedStateBytes(1, 32), 64u);  // 32 low bytes + 8 high, padded to 64
  EXPECT_EQ(PackedStateBytes(1242, 128), 198720u);  // KITTI: as with the 32-lane stride
  EXPECT_EQ(PackedStateLayout(5, 129).low_stride, 136u);
  EXPECT_EQ(PackedStateLayout(5, 129).groups, 5u);
  EXPECT_EQ(PackedStateLayout(5, 1).low_stride, 8u);
}

TEST(PackedState, Avx2FormRoundTripsEveryValue) {
  if (!HasAvx2()) GTEST_SKIP() << "no AVX2 (STEREO_SIMD or the CPU)";
  for (int nd : kOddDisparities) {
    SCOPED_TRACE("D = " + std::to_string(nd));
    const PackedStateLayout layout(kPixels, nd);
    const size_t stride = layout.groups * 32;
    const std::vector<uint16_t> values = Values(nd, stride);
    AlignedBytes packed(layout.Bytes());
    PackStateAvx2(values.data(), stride, layout, packed.data);
    std::vector<uint16_t> back(values.size(), 0xFFFF);
    UnpackStateAvx2(packed.data, layout, back.data(), stride);
    EXPECT_EQ(FirstDifference(back.data(), values.data(), nd, stride), "");
    // The layout as documented, decoded naively: every value < nd of every pixel.
    int wrong = 0;
    for (size_t x = 0; x < kPixels; ++x) {
      for (int k = 0; k < nd; ++k) wrong += NaiveValue(packed.data, layout, x, k) != values[x * stride + k];
    }
    EXPECT_EQ(wrong, 0);
    // Nothing written past the row's values (the masked tails stay inside their pixels).
    const size_t used = kPixels * (layout.low_stride + 8 * layout.groups);
    EXPECT_TRUE(std::all_of(packed.data + used, packed.data + packed.size, [](uint8_t b) { return b == 0xAB; }));
  }
}

TEST(PackedState, Avx512FormWritesTheSameBytes) {
  if (!HasAvx512()) GTEST_SKIP() << "active path " << SimdLevelName(ActiveSimd()) << ", not avx512";
  for (int nd : kOddDisparities) {
    SCOPED_TRACE("D = " + std::to_string(nd));
    const PackedStateLayout layout(kPixels, nd);
    const size_t stride = layout.groups * 32;
    const std::vector<uint16_t> values = Values(nd, stride);
    AlignedBytes by_avx2(layout.Bytes()), by_avx512(layout.Bytes());
    PackStateAvx2(values.data(), stride, layout, by_avx2.data);
    PackStateAvx512(values.data(), stride, layout, by_avx512.data);
    EXPECT_EQ(by_avx512.Bytes(), by_avx2.Bytes());
    std::vector<uint16_t> back(values.size(), 0xFFFF);
    UnpackStateAvx2(by_avx512.data, layout, back.data(), stride);
    EXPECT_EQ(FirstDifference(back.data(), values.data(), nd, stride), "");
  }
}

// A sweep writing packed rows (SweepT's packed-out branch) against the same sweep writing uint16
// rows, then a sweep in the other direction adding them (its packed-in branch) against the one
// adding the uint16 rows: the same sums in every lane < nd. The first sweep runs forward or
// backward (pixels left to right or right to left: a store past a pixel's bytes would clobber its
// neighbour in one of the two orders).
template <typename SweepT>
void ExpectPackedSweepsMatchUint16(int nd, bool first_backward) {
  SCOPED_TRACE("D = " + std::to_string(nd) + (first_backward ? ", backward first" : ", forward first"));
  const int height = 6;
  SgmOptions options;
  options.num_paths = 8;  // 4 directions a sweep, as SweepT<4, ...>
  options.p1 = 7;
  options.p2 = 150;
  options.adaptive_p2 = false;
  Problem p;
  BuildProblem(options, static_cast<int>(kPixels), height, nd, 1.0f, Image{}, &p);
  p.cmax = 63;  // census 9x7: 63 + 150 <= 255, so 4 x 255 < 1024
  const size_t stride = (nd + 31) / 32 * 32, row_elems = kPixels * stride;
  std::mt19937 rng(nd * 7 + first_backward);
  std::vector<std::vector<uint8_t>> costs(height, std::vector<uint8_t>(row_elems + 64));
  for (auto& row : costs) {
    for (uint8_t& c : row) c = static_cast<uint8_t>(rng() % 72);  // some above Cmax
  }
  const PackedStateLayout layout(kPixels, nd);
  std::vector<std::unique_ptr<AlignedBytes>> packed;
  std::vector<std::vector<uint16_t>> plain(height, std::vector<uint16_t>(row_elems + 64, 0));
  for (int y = 0; y < height; ++y) packed.push_back(std::make_unique<AlignedBytes>(layout.Bytes()));
  std::vector<uint16_t> unused(row_elems + 64), unpacked(row_elems + 64);
  SweepT first_packed(p, first_backward), first_plain(p, first_backward);
  for (int i = 0; i < height; ++i) {
    const int y = first_backward ? height - 1 - i : i;
    first_packed.Row(i, costs[y].data(), nullptr, unused.data(), false, stride, {packed[y]->data, nullptr});
    first_plain.Row(i, costs[y].data(), nullptr, plain[y].data(), false, stride);
  }
  _mm_sfence();
  for (int y = 0; y < height; ++y) {
    UnpackStateAvx2(packed[y]->data, layout, unpacked.data(), stride);
    EXPECT_EQ(FirstDifference(unpacked.data(), plain[y].data(), nd, stride), "") << "first sweep, row " << y;
  }
  SweepT second_packed(p, !first_backward), second_plain(p, !first_backward);
  std::vector<uint16_t> from_packed(row_elems + 64), from_plain(row_elems + 64);
  for (int i = 0; i < height; ++i) {
    const int y = first_backward ? i : height - 1 - i;
    second_packed.Row(i, costs[y].data(), nullptr, from_packed.data(), false, stride, {nullptr, packed[y]->data});
    second_plain.Row(i, costs[y].data(), plain[y].data(), from_plain.data(), false, stride);
    EXPECT_EQ(FirstDifference(from_packed.data(), from_plain.data(), nd, stride), "") << "second sweep, row " << y;
    // The test has teeth: sums of both sweeps' 8 directions reach well past 255.
    EXPECT_GT(*std::max_element(from_plain.begin(), from_plain.begin() + nd), 300);
  }
}

TEST(PackedState, Sweep8PackedRowsGiveTheUint16Sums) {
  if (!HasAvx2()) GTEST_SKIP() << "no AVX2 (STEREO_SIMD or the CPU)";
  for (int nd : kOddDisparities) {
    for (bool backward : {false, true}) ExpectPackedSweepsMatchUint16<Sweep8<4, false>>(nd, backward);
  }
  ExpectPackedSweepsMatchUint16<Sweep8<4, false>>(128, false);  // aligned pixels: streamed stores
}

// The 64-lane sweep at every D here, not only where UseSweep8x64 picks it (a last chunk of one
// group, e.g. D = 70 or 129, takes the single-word branch).
TEST(PackedState, Sweep8x64PackedRowsGiveTheUint16Sums) {
  if (!HasAvx512()) GTEST_SKIP() << "active path " << SimdLevelName(ActiveSimd()) << ", not avx512";
  for (int nd : kOddDisparities) {
    for (bool backward : {false, true}) ExpectPackedSweepsMatchUint16<Sweep8x64<4, false>>(nd, backward);
  }
  // The constant chunk counts (D = 128, 256, 512): whole chunks, high words stored per pixel.
  for (int nd : {128, 256, 512}) {
    for (bool backward : {false, true}) ExpectPackedSweepsMatchUint16<Sweep8x64<4, false>>(nd, backward);
  }
}

// STEREO_NO_VBMI=1 (the simd_novbmi. suites) must really select the AVX-512BW body, so that the
// sweep cases above cover it on a VBMI machine; without it a VBMI CPU takes the VBMI body.
TEST(PackedState, Sweep8x64TakesVbmiUnlessSwitchedOff) {
  const char* off = std::getenv("STEREO_NO_VBMI");
  if (off != nullptr && std::string(off) == "1") {
    EXPECT_FALSE(UseAvx512Vbmi());
  } else if (off == nullptr) {
    EXPECT_EQ(UseAvx512Vbmi(), __builtin_cpu_supports("avx512vbmi") != 0 && ActiveSimd() == SimdLevel::kAvx512);
  }
}
#endif

}  // namespace
}  // namespace stereo::aggregation::sgm_internal
