// The ops built on simd_math.h's exp (softmax, log-softmax, the Laplacian cross-entropy) give the
// same bits on every SIMD path and in every build: the exp runs a 16-lane, an 8-lane or the scalar
// form per element with the same operations, and a row's sum is taken in the 8-lane form's order
// on every path. This suite runs plain and under STEREO_SIMD=scalar and avx2
// (tests/nn/CMakeLists.txt) against recorded hashes, on shapes whose rows reach every body. They
// were recorded from the native AVX-512 build, whose -march=native had fused softmax's backward
// products into FMAs, so the portable build (same paths, no contraction) missed six of the eight;
// since ops_reduce.cc is compiled without contraction (nets/CMakeLists.txt) both builds give
// these, re-recorded 2026-12-25.
#include <cstdint>
#include <vector>

#include <gtest/gtest.h>

#include "stereo/nn/autograd.h"
#include "stereo/nn/ops.h"
#include "stereo/nn/tensor.h"

namespace stereo::nn {
namespace {

uint64_t Fnv1a(const Tensor& t, uint64_t h) {
  const auto* bytes = static_cast<const unsigned char*>(t.raw());
  for (size_t i = 0; i < t.nbytes(); ++i) h = (h ^ bytes[i]) * 1099511628211ull;
  return h;
}

// Hash of the output and of the input gradient (for a fixed random output gradient).
uint64_t ForwardBackwardHash(const Shape& shape, int dim, bool log, uint64_t seed) {
  Rng rng(seed);
  Tensor x = Tensor::Rand(shape, -6.0, 6.0, &rng).set_requires_grad(true);
  Tensor y = log ? LogSoftmax(x, dim) : Softmax(x, dim);
  Tensor probe = Tensor::Rand(shape, -1.0, 1.0, &rng);
  Dot(y, probe).Backward();
  return Fnv1a(x.grad(), Fnv1a(y, 1469598103934665603ull));
}

TEST(SoftmaxBits, EveryPathGivesTheRecordedBits) {
  struct Case {
    Shape shape;
    int dim;
    uint64_t softmax, log_softmax;
  };
  // Rows of 37 and 203 (the last dim: 8-lane sums and a tail), inner sizes of 29 (16 + 8 + 5) and
  // 423 (three blocks of 128 and one of 39).
  const std::vector<Case> cases = {
      {{5, 37}, 1, 1211850545942324531ull, 1903442672812189054ull},
      {{3, 203}, -1, 15832845679555009780ull, 3362156743285581892ull},
      {{2, 19, 1, 29}, 1, 16365840009329126556ull, 17674632365600680370ull},
      {{2, 11, 3, 141}, 1, 13488304485673665759ull, 10754205933465768567ull},
  };
  for (size_t i = 0; i < cases.size(); ++i) {
    const Case& c = cases[i];
    const uint64_t s = ForwardBackwardHash(c.shape, c.dim, false, 7 + i);
    const uint64_t l = ForwardBackwardHash(c.shape, c.dim, true, 7 + i);
    EXPECT_EQ(s, c.softmax) << "softmax, case " << i;
    EXPECT_EQ(l, c.log_softmax) << "log_softmax, case " << i;
  }
}

// Loss value and log_prob gradient of LaplacianCrossEntropy on a 2 x 13 x 5 x 29 volume (blocks
// of pixels with 8-lane bodies and tails), with a mask and ground truth partly outside [0, D).
TEST(LaplacianCeBits, EveryPathGivesTheRecordedBits) {
  Rng rng(31);
  Tensor lp = LogSoftmax(Tensor::Rand({2, 13, 5, 29}, -4.0, 4.0, &rng), 1).Detach().set_requires_grad(true);
  Tensor gt = Tensor::Rand({2, 5, 29}, -1.5, 14.5, &rng);
  Tensor mask = Tensor::Rand({2, 5, 29}, 0.0, 1.0, &rng);
  Tensor loss = LaplacianCrossEntropy(lp, gt, mask, 2.0);
  loss.Backward();
  EXPECT_EQ(Fnv1a(lp.grad(), Fnv1a(loss, 1469598103934665603ull)), 3268709177974893780ull);
}

}  // namespace
}  // namespace stereo::nn
