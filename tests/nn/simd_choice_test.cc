// The CNN engine chooses its kernels from ActiveSimd() (stereo/base/simd.h), the one reading of
// the CPU and of STEREO_SIMD that the classical stages use. This suite runs plain and again under
// STEREO_SIMD=scalar, avx2 and an invalid value (tests/nn/CMakeLists.txt): scalar must leave every
// nets SIMD kernel off, and an invalid value must make the nets' first kernel choice throw the
// classical stages' InvalidArgument, with the same message.
#include <cstdlib>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "batchnorm_common.h"
#include "stereo/base/error.h"
#include "stereo/base/simd.h"
#include "stereo/nn/kernels.h"
#include "stereo/nn/ops.h"

namespace stereo::nn {
namespace {

std::string Env() {
  const char* env = std::getenv("STEREO_SIMD");
  return env == nullptr ? "" : env;
}

bool EnvIsValid() {
  const std::string v = Env();
  return v.empty() || v == "scalar" || v == "avx2" || v == "avx512";
}

// A small float32 conv: it chooses between the slab (AVX2 / AVX-512) and the im2col kernels.
void RunConv() {
  kernels::Conv2dShape shape;
  shape.n = 1, shape.c = 2, shape.h = 5, shape.w = 7, shape.k = 3, shape.r = 3, shape.s = 3;
  shape.pad_h = shape.pad_w = 1;
  const std::vector<float> x(shape.n * shape.c * shape.h * shape.w, 0.5f), w(shape.k * shape.c * 9, 0.25f);
  std::vector<float> y(shape.OutputSize());
  kernels::Conv2dForward<float>(shape, x.data(), w.data(), nullptr, y.data());
}

// A float32 batch norm: it chooses between its AVX2 and generic channel loops.
Tensor RunBatchNorm() {
  return BatchNorm(Tensor::Ones({1, 2, 3, 17}), Tensor(), Tensor(), Tensor(), Tensor(), true, 0.1, 1e-5);
}

TEST(NnSimdChoice, KernelsFollowActiveSimd) {
  if (!EnvIsValid()) GTEST_SKIP() << "STEREO_SIMD='" << Env() << "' is invalid: the next test's case";
  const SimdLevel level = ActiveSimd();
  // The AVX-512 GEMMs need only AVX-512F (Skylake-X too, whose ActiveSimd() is avx2), unless capped.
  const bool avx512f = __builtin_cpu_supports("avx512f") && SimdCap() == SimdLevel::kAvx512;
  EXPECT_EQ(kernels::GemmFmaLanes(), level < SimdLevel::kAvx2 ? 0 : avx512f ? 16 : 8);
  EXPECT_EQ(detail::UseBatchNormAvx2(), level >= SimdLevel::kAvx2);
  if (Env() == "scalar") {
    EXPECT_EQ(kernels::GemmFmaLanes(), 0) << "STEREO_SIMD=scalar left a GEMM SIMD kernel on";
    EXPECT_FALSE(detail::UseBatchNormAvx2()) << "STEREO_SIMD=scalar left batch norm's AVX2 loops on";
  }
  if (Env() == "avx2") {
    EXPECT_LE(kernels::GemmFmaLanes(), 8) << "STEREO_SIMD=avx2 left the AVX-512 GEMMs on";
  }
  RunConv();  // and the ops run on that choice
  EXPECT_EQ(RunBatchNorm().numel(), 102);
}

// Asks the message ActiveSimd() throws for this environment (empty if it does not throw).
std::string ActiveSimdError() {
  try {
    ActiveSimd();
  } catch (const InvalidArgument& e) {
    return e.what();
  }
  return "";
}

TEST(NnSimdChoice, InvalidStereoSimdFailsLikeTheClassicalStages) {
  if (EnvIsValid()) GTEST_SKIP() << "runs under an invalid STEREO_SIMD (simd_invalid.*)";
  const std::string expected = ActiveSimdError();
  ASSERT_NE(expected.find("STEREO_SIMD='" + Env() + "': expected scalar, avx2 or avx512"), std::string::npos)
      << expected;
  // Each choice fails, every time it is asked (the reading is never cached as some level).
  for (int round = 0; round < 2; ++round) {
    try {
      RunConv();
      ADD_FAILURE() << "a conv ran under STEREO_SIMD='" << Env() << "'";
    } catch (const InvalidArgument& e) {
      EXPECT_EQ(e.what(), expected);
    }
    try {
      RunBatchNorm();
      ADD_FAILURE() << "a batch norm ran under STEREO_SIMD='" << Env() << "'";
    } catch (const InvalidArgument& e) {
      EXPECT_EQ(e.what(), expected);
    }
    EXPECT_THROW(kernels::GemmFmaLanes(), InvalidArgument);
    EXPECT_THROW(detail::UseBatchNormAvx2(), InvalidArgument);
  }
}

}  // namespace
}  // namespace stereo::nn
