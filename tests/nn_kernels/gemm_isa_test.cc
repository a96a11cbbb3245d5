// The float convolutions give the same bits whether their GEMMs run the AVX-512 kernels (8x48
// forward / backward-data, 12x32 backward-weight) or only the AVX2 ones (4x24, 6x16;
// STEREO_SIMD=avx2): the test runs itself again as a child process with the AVX2 cap and compares
// the hashes of the outputs of a few conv shapes (odd sizes, strides, a transposed conv, edges
// narrower than a 48-column block, the fused epilogue, all three passes and the bias gradient).
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <random>
#include <string>
#include <vector>

#include <unistd.h>

#include <gtest/gtest.h>

#include "stereo/nn/kernels.h"

namespace stereo::nn::kernels {
namespace {

std::vector<float> Random(size_t size, uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> uniform(-1.0f, 1.0f);
  std::vector<float> v(size);
  for (float& e : v) e = uniform(rng);
  return v;
}

uint64_t Fnv1a(const std::vector<float>& v, uint64_t h) {
  const auto* bytes = reinterpret_cast<const unsigned char*>(v.data());
  for (size_t i = 0; i < v.size() * sizeof(float); ++i) h = (h ^ bytes[i]) * 1099511628211ull;
  return h;
}

// Hash of the forward outputs of a few conv shapes.
uint64_t ConvOutputsHash() {
  uint64_t h = 1469598103934665603ull;
  struct Case { int c, k, d, hh, w, stride; };
  // The next two: 3-channel stride-2 convs whose output rows (96 and 128 wide) the AVX-512 path
  // writes straight into y, with and without a multiple of 48 columns; the last one's 58-wide rows
  // end in a 49-64 column block (4 vectors per row, rows in passes of at most 4). Then two with
  // K = 207 (two k blocks): 112-wide rows straight into y (48 + 64, the unmasked kernels), 80-wide
  // ones through the C tile. Then 4-row items of 95-wide rows, computed over a ring of slab rows
  // (SlabItem::BeginRing) on AVX-512. The last: 100 outputs (backward-weight's 64 + 32 + 16 column
  // blocks).
  for (const Case& cs : {Case{3, 32, 1, 37, 101, 2}, Case{16, 12, 5, 9, 61, 1}, Case{32, 20, 7, 11, 53, 2},
                         Case{3, 32, 1, 21, 191, 2}, Case{3, 17, 1, 9, 255, 2}, Case{3, 13, 1, 9, 115, 2},
                         Case{23, 11, 1, 5, 112, 1}, Case{23, 11, 1, 5, 80, 1}, Case{3, 13, 1, 97, 189, 2},
                         Case{7, 100, 1, 9, 13, 1}}) {
    Conv3dShape s;
    s.c = cs.c;
    s.k = cs.k;
    s.d = cs.d;
    s.h = cs.hh;
    s.w = cs.w;
    s.t = cs.d > 1 ? 3 : 1;
    s.r = s.s = 3;
    s.stride_d = cs.d > 1 ? cs.stride : 1;
    s.stride_h = s.stride_w = cs.stride;
    s.pad_d = cs.d > 1 ? 1 : 0;
    s.pad_h = s.pad_w = 1;
    const std::vector<float> x = Random(s.InputSize(), 1), w = Random(s.WeightSize(), 2), b = Random(s.k, 3);
    std::vector<float> y(s.OutputSize());
    Conv3dForward(s, x.data(), w.data(), b.data(), y.data());
    h = Fnv1a(y, h);
    // The folded batch norm + ReLU epilogue, applied where the output rows are stored.
    Conv3dForwardFused(s, x.data(), w.data(), Random(s.k, 5).data(), b.data(), true, y.data());
    h = Fnv1a(y, h);
    std::vector<float> dx(s.InputSize());
    const std::vector<float> dy = Random(s.OutputSize(), 4);
    Conv3dBackwardData(s, dy.data(), w.data(), dx.data());
    h = Fnv1a(dx, h);
    // Backward-weight: 16, 32 and 64 output channels per AVX-512 call (k = 12 pads to 16, k = 100
    // to 64 + 32 + 16), row remainders of the 12-row and 6-row kernels.
    std::vector<float> dw(s.WeightSize()), db(size_t(s.k));
    Conv3dBackwardWeight(s, dy.data(), x.data(), dw.data(), db.data());
    h = Fnv1a(dw, h);
    h = Fnv1a(db, h);  // the bias gradient: 16 channels per AVX-512 vector pair or 8 scalar chains
  }
  return h;
}

TEST(GemmIsa, Avx512AndAvx2KernelsGiveTheSameBits) {
  if (std::getenv("STEREO_GEMM_ISA_CHILD") != nullptr) {  // the child: print the hash and stop
    std::printf("HASH %llu\n", static_cast<unsigned long long>(ConvOutputsHash()));
    return;
  }
  if (GemmFmaLanes() != 16) GTEST_SKIP() << "this CPU (or STEREO_SIMD) runs no AVX-512 GEMM: nothing to compare";
  const uint64_t here = ConvOutputsHash();
  char self[4096] = {};
  ASSERT_GT(readlink("/proc/self/exe", self, sizeof self - 1), 0);  // (in popen it would be the shell)
  const std::string command = std::string("STEREO_GEMM_ISA_CHILD=1 STEREO_SIMD=avx2 '") + self +
                              "' --gtest_filter=GemmIsa.Avx512AndAvx2KernelsGiveTheSameBits";
  FILE* child = popen(command.c_str(), "r");
  ASSERT_NE(child, nullptr);
  unsigned long long there = 0;
  char line[512];
  bool found = false;
  while (std::fgets(line, sizeof line, child) != nullptr) {
    if (std::sscanf(line, "HASH %llu", &there) == 1) found = true;
  }
  ASSERT_EQ(pclose(child), 0);
  ASSERT_TRUE(found) << "the AVX2 child printed no hash";
  EXPECT_EQ(here, there) << "AVX-512 and AVX2 GEMMs differ";
}

}  // namespace
}  // namespace stereo::nn::kernels
