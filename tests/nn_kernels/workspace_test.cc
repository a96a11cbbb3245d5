// Conv*WorkspaceBytes against the heap the kernels really take: this binary replaces the global
// operator new / delete with a counting one, and each call runs on a fresh thread (fresh per-thread
// buffers) with one worker, so the growth of the live heap during the call is exactly what the
// kernels allocate for it.
#include <atomic>
#include <cstdint>
#include <cstdlib>
#include <functional>
#include <new>
#include <string>
#include <thread>
#include <vector>

#include <gtest/gtest.h>

#include "reference.h"
#include "stereo/base/error.h"
#include "stereo/base/parallel.h"
#include "stereo/nn/kernels.h"

namespace {

std::atomic<int64_t> g_live{0}, g_peak{0};
constexpr size_t kHeader = 16;  // keeps the default new alignment

void* CountedNew(size_t size) {
  void* raw = std::malloc(size + kHeader);
  if (raw == nullptr) throw std::bad_alloc();
  *static_cast<size_t*>(raw) = size;
  const int64_t live = g_live.fetch_add(int64_t(size)) + int64_t(size);
  int64_t peak = g_peak.load();
  while (live > peak && !g_peak.compare_exchange_weak(peak, live)) {
  }
  return static_cast<char*>(raw) + kHeader;
}

void CountedDelete(void* p) {
  if (p == nullptr) return;
  void* raw = static_cast<char*>(p) - kHeader;
  g_live.fetch_sub(int64_t(*static_cast<size_t*>(raw)));
  std::free(raw);
}

}  // namespace

void* operator new(size_t size) { return CountedNew(size); }
void* operator new[](size_t size) { return CountedNew(size); }
void* operator new(size_t size, const std::nothrow_t&) noexcept {
  try {
    return CountedNew(size);
  } catch (...) {
    return nullptr;
  }
}
void* operator new[](size_t size, const std::nothrow_t& tag) noexcept { return operator new(size, tag); }
void operator delete(void* p) noexcept { CountedDelete(p); }
void operator delete[](void* p) noexcept { CountedDelete(p); }
void operator delete(void* p, size_t) noexcept { CountedDelete(p); }
void operator delete[](void* p, size_t) noexcept { CountedDelete(p); }
void operator delete(void* p, const std::nothrow_t&) noexcept { CountedDelete(p); }
void operator delete[](void* p, const std::nothrow_t&) noexcept { CountedDelete(p); }

namespace stereo::nn::kernels {
namespace {

using testing::RandomVector;
using testing::ToFloat;

// Bookkeeping the figure leaves out: the tile / phase descriptions, a few small vectors (measured
// 0.4-0.9 KB here); well below the smallest buffer that counts on the first shape (its 7 KB tap
// offset table).
constexpr int64_t kSlack = 2 << 10;

// The slab kernels run where the GEMMs have FMA lanes (ActiveSimd() avx2 or wider).
bool HasAvx2Fma() { return GemmFmaLanes() > 0; }

// Peak growth of the live heap while fn runs on a fresh thread with one worker.
int64_t HeapGrowth(const std::function<void()>& fn) {
  int64_t growth = 0;
  const int previous = NumThreads();
  SetNumThreads(1);
  std::thread worker([&] {
    const int64_t start = g_live.load();
    g_peak.store(start);
    fn();
    growth = g_peak.load() - start;
  });
  worker.join();
  SetNumThreads(previous);
  return growth;
}

void ExpectMatches(int64_t measured, size_t predicted, const std::string& what) {
  EXPECT_GE(measured, int64_t(predicted)) << what << ": the kernels allocated less than stated";
  EXPECT_LE(measured, int64_t(predicted) + kSlack) << what << ": the kernels allocated more than stated";
}

TEST(Workspace, CountingAllocatorSeesAnAllocation) {
  const int64_t growth = HeapGrowth([] { std::vector<float> v(1000); v[3] = 1.0f; });
  EXPECT_EQ(growth, int64_t(1000 * sizeof(float)));
}

// Forward, backward-data, backward-weight of conv3d shapes: several row blocks with a short last
// one, stride 2, dilation with groups, pointwise; the 2-D and transposed entry points.
TEST(Workspace, Conv3dPassesMatchTheHeap) {
  if (!HasAvx2Fma()) GTEST_SKIP() << "the figures are exact for the AVX2 slab kernels only";
  std::vector<std::pair<std::string, Conv3dShape>> cases;
  Conv3dShape s;
  s.n = 1, s.c = 32, s.d = 3, s.h = 40, s.w = 160, s.k = 8, s.t = s.r = s.s = 3;
  s.pad_d = s.pad_h = s.pad_w = 1;
  cases.push_back({"32ch 40x160 (row blocks)", s});
  s = Conv3dShape();
  s.n = 2, s.c = 6, s.d = 7, s.h = 9, s.w = 13, s.k = 10, s.t = s.r = s.s = 3;
  s.stride_d = s.stride_h = s.stride_w = 2;
  s.pad_d = s.pad_h = s.pad_w = 1;
  cases.push_back({"stride 2", s});
  s.stride_d = s.stride_h = s.stride_w = 1;
  s.dilation_d = s.dilation_h = s.dilation_w = 2;
  s.pad_d = s.pad_h = s.pad_w = 2;
  s.groups = 2;
  cases.push_back({"dilation 2 groups 2", s});
  s = Conv3dShape();
  s.n = 1, s.c = 5, s.d = 4, s.h = 6, s.w = 7, s.k = 3;
  cases.push_back({"pointwise", s});
  for (const auto& [name, shape] : cases) {
    const auto x = ToFloat(RandomVector(shape.InputSize(), 1)), w = ToFloat(RandomVector(shape.WeightSize(), 2));
    const auto dy = ToFloat(RandomVector(shape.OutputSize(), 3));
    std::vector<float> y(shape.OutputSize()), dx(shape.InputSize()), dw(shape.WeightSize());
    ExpectMatches(HeapGrowth([&] { Conv3dForward(shape, x.data(), w.data(), static_cast<const float*>(nullptr), y.data()); }),
                  Conv3dWorkspaceBytes(shape, 1), name + " forward");
    ExpectMatches(HeapGrowth([&] { Conv3dBackwardData(shape, dy.data(), w.data(), dx.data()); }),
                  Conv3dWorkspaceBytes(shape, 1, ConvPass::kBackwardData), name + " backward data");
    ExpectMatches(HeapGrowth([&] { Conv3dBackwardWeight(shape, dy.data(), x.data(), dw.data(), static_cast<float*>(nullptr)); }),
                  Conv3dWorkspaceBytes(shape, 1, ConvPass::kBackwardWeight), name + " backward weight");
  }
}

TEST(Workspace, Conv2dAndTransposedMatchTheHeap) {
  if (!HasAvx2Fma()) GTEST_SKIP() << "the figures are exact for the AVX2 slab kernels only";
  Conv2dShape s2;
  s2.n = 1, s2.c = 16, s2.h = 37, s2.w = 53, s2.k = 12, s2.r = s2.s = 3, s2.pad_h = s2.pad_w = 1;
  const auto x2 = ToFloat(RandomVector(s2.InputSize(), 4)), w2 = ToFloat(RandomVector(s2.WeightSize(), 5));
  std::vector<float> y2(s2.OutputSize());
  ExpectMatches(HeapGrowth([&] { Conv2dForward(s2, x2.data(), w2.data(), static_cast<const float*>(nullptr), y2.data()); }),
                Conv2dWorkspaceBytes(s2, 1), "conv2d forward");

  ConvTranspose3dShape t;
  t.n = 1, t.c = 8, t.d = 4, t.h = 5, t.w = 9, t.k = 6, t.t = t.r = t.s = 3;
  t.stride_d = t.stride_h = t.stride_w = 2;
  t.pad_d = t.pad_h = t.pad_w = 1;
  t.output_padding_d = t.output_padding_h = t.output_padding_w = 1;
  const auto x = ToFloat(RandomVector(t.InputSize(), 6)), w = ToFloat(RandomVector(t.WeightSize(), 7));
  const auto dy = ToFloat(RandomVector(t.OutputSize(), 8));
  std::vector<float> y(t.OutputSize()), dx(t.InputSize()), dw(t.WeightSize());
  ExpectMatches(HeapGrowth([&] { ConvTranspose3dForward(t, x.data(), w.data(), static_cast<const float*>(nullptr), y.data()); }),
                ConvTranspose3dWorkspaceBytes(t, 1), "transposed forward");
  ExpectMatches(HeapGrowth([&] { ConvTranspose3dBackwardData(t, dy.data(), w.data(), dx.data()); }),
                ConvTranspose3dWorkspaceBytes(t, 1, ConvPass::kBackwardData), "transposed backward data");
  ExpectMatches(HeapGrowth([&] { ConvTranspose3dBackwardWeight(t, dy.data(), x.data(), dw.data(), static_cast<float*>(nullptr)); }),
                ConvTranspose3dWorkspaceBytes(t, 1, ConvPass::kBackwardWeight), "transposed backward weight");
}

// More threads add one set of per-thread buffers each (up to the number of work chunks); the
// per-call part is the packed weights: output channels padded to the 4-row panels.
TEST(Workspace, ThreadsAddPerThreadBuffersOnly) {
  if (!HasAvx2Fma()) GTEST_SKIP() << "the figures are exact for the AVX2 slab kernels only";
  Conv3dShape s;
  s.n = 1, s.c = 32, s.d = 12, s.h = 40, s.w = 64, s.k = 30, s.t = s.r = s.s = 3;
  s.pad_d = s.pad_h = s.pad_w = 1;
  const size_t one = Conv3dWorkspaceBytes(s, 1), two = Conv3dWorkspaceBytes(s, 2), three = Conv3dWorkspaceBytes(s, 3);
  // Per call: the packed weights (k = 30 padded to 32 rows) and the epilogue's scale and shift
  // per output channel.
  const size_t packed = size_t(32) * (32 * 27) * sizeof(float) + 2 * 30 * sizeof(float);
  EXPECT_EQ(2 * one - two, packed);
  EXPECT_EQ(three - two, two - one);
  // Never more threads than work chunks: a huge count saturates.
  EXPECT_EQ(Conv3dWorkspaceBytes(s, 100000), Conv3dWorkspaceBytes(s, 200000));
  EXPECT_LT(Conv3dWorkspaceBytes(s, 100000), size_t(1000) * one);
}

TEST(Workspace, InvalidShapeThrows) {
  Conv3dShape s;
  s.c = 3, s.groups = 2;
  EXPECT_THROW(Conv3dWorkspaceBytes(s, 1), InvalidArgument);
}

}  // namespace
}  // namespace stereo::nn::kernels
