#include <cmath>

#include <gtest/gtest.h>

#include "stereo/base/error.h"
#include "stereo/nn/autograd.h"
#include "stereo/nn/grad_check.h"
#include "stereo/nn/ops.h"

namespace stereo::nn {
namespace {

// y = x^3 with a backward rule that is either right (3x^2) or deliberately wrong (2x^2).
Tensor Cube(const Tensor& x, bool correct) {
  Tensor y = Tensor::Empty(x.shape(), DType::kF64);
  for (int64_t i = 0; i < x.numel(); ++i) y.data<double>()[i] = std::pow(x.Get(i), 3);
  const Tensor xs = x.Detach();
  RecordOp("Cube", {x}, &y, [xs, correct](const Tensor& g) {
    Tensor gx = Tensor::Empty(g.shape(), DType::kF64);
    for (int64_t i = 0; i < g.numel(); ++i) {
      gx.data<double>()[i] = g.Get(i) * (correct ? 3.0 : 2.0) * xs.Get(i) * xs.Get(i);
    }
    return std::vector<Tensor>{gx};
  });
  return y;
}

TEST(GradCheck, PassesOnCorrectBackward) {
  Rng rng(1);
  Tensor x = Tensor::Randn({3, 5}, &rng, DType::kF64).set_requires_grad(true);
  const GradCheckResult r = CheckGradients([](const std::vector<Tensor>& in) { return Cube(in[0], true); }, {x});
  EXPECT_TRUE(r.ok) << r.message;
  EXPECT_EQ(r.checked, 15);
}

TEST(GradCheck, FailsOnDeliberatelyWrongBackward) {
  Rng rng(1);
  Tensor x = Tensor::Randn({3, 5}, &rng, DType::kF64).set_requires_grad(true);
  const GradCheckResult r = CheckGradients([](const std::vector<Tensor>& in) { return Cube(in[0], false); }, {x});
  EXPECT_FALSE(r.ok);
  EXPECT_GT(r.max_abs_error, 1e-3);
  EXPECT_NE(r.message.find("analytic"), std::string::npos);
}

TEST(GradCheck, SkipsReluKinks) {
  // Elements exactly at 0 are kinks: skipped, not failures.
  Tensor x = Tensor::FromVector(std::vector<double>{0.0, 1.5, -0.7, 0.0, 2.0, 0.3, -1.1, 0.9}, {8})
                 .set_requires_grad(true);
  const GradCheckResult r = CheckGradients([](const std::vector<Tensor>& in) { return Relu(in[0]); }, {x});
  EXPECT_TRUE(r.ok) << r.message;
  EXPECT_EQ(r.skipped, 2);
  EXPECT_EQ(r.checked, 6);
}

TEST(GradCheck, RejectsFloat32Inputs) {
  Tensor x = Tensor::Ones({2}).set_requires_grad(true);
  EXPECT_THROW(CheckGradients([](const std::vector<Tensor>& in) { return in[0]; }, {x}), InvalidArgument);
}

}  // namespace
}  // namespace stereo::nn
