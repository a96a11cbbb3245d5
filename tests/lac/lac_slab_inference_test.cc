// LaC-GwcNet inference without kept volumes (set_keep_volumes(false)) runs the head's upsampling,
// softmax and regression, and CSR's re-assembly, a slab of rows at a time. The disparity and the
// confidence must equal the whole-volume path bit for bit, for any slab height, and the peak of
// live buffers must fall.
#include <gtest/gtest.h>

#include <cstring>

#include "stereo/base/buffer_allocator.h"
#include "stereo/base/error.h"
#include "stereo/nn/autograd.h"
#include "stereo/nn/models/lac_gwcnet.h"
#include "stereo/nn/ops.h"

namespace stereo::nn::models {
namespace {

constexpr int64_t kH = 48, kW = 80, kD = 48;

struct Inference {
  Tensor disparity, confidence;
  int64_t peak_live_bytes = 0;
};

Inference Infer(RefineMode refine, bool keep_volumes, int64_t slab_rows, int64_t d = kD, int64_t h = kH,
                int64_t w = kW) {
  LacGwcNetOptions options;
  options.max_disparity = static_cast<int>(d);
  options.refine = refine;
  Rng rng(5);
  LacGwcNet net(options, &rng);
  net.Eval();
  net.set_keep_volumes(keep_volumes);
  net.set_slab_rows(slab_rows);
  Rng data(9);
  const Tensor left = Tensor::Randn({1, 3, h, w}, &data), right = Tensor::Randn({1, 3, h, w}, &data);
  NoGradGuard no_grad;
  ResetBufferPeaks();
  const int64_t base = GetBufferUsage().live_bytes;
  LacGwcNetOutput out = net.Run(left, right);
  Inference result;
  result.peak_live_bytes = GetBufferUsage().peak_live_bytes - base;
  result.disparity = out.disparity;
  if (keep_volumes) {
    const Tensor& prob = out.refined_probability.defined() ? out.refined_probability : out.probabilities.back();
    if (prob.defined()) result.confidence = WindowMass(prob, options.window());
  } else {
    result.confidence = out.confidence;
  }
  return result;
}

void ExpectSameBits(const Tensor& a, const Tensor& b, const std::string& what) {
  ASSERT_EQ(a.defined(), b.defined()) << what;
  if (!a.defined()) return;
  ASSERT_EQ(a.shape(), b.shape()) << what;
  EXPECT_EQ(std::memcmp(a.raw(), b.raw(), a.nbytes()), 0) << what << " differs between the slab and whole paths";
}

class LacSlabInference : public ::testing::TestWithParam<RefineMode> {};

TEST_P(LacSlabInference, EqualsTheWholeVolumePathBitForBit) {
  const RefineMode refine = GetParam();
  const Inference whole = Infer(refine, true, 0);
  ASSERT_TRUE(whole.disparity.defined());
  for (int64_t rows : {int64_t{0}, int64_t{1}, int64_t{5}, int64_t{7}, kH}) {  // 0: automatic; 5 and 7 leave a short last slab
    const Inference slab = Infer(refine, false, rows);
    const std::string what = std::string(RefineModeName(refine)) + ", slab rows " + std::to_string(rows);
    ExpectSameBits(whole.disparity, slab.disparity, what + ": disparity");
    ExpectSameBits(whole.confidence, slab.confidence, what + ": confidence");
  }
}

// D = 192 at 64x32: the full-resolution volumes (1.5 MiB each) are as large relative to the
// 1/4-resolution stack as at real sizes. The whole path holds two at once (logits and softmax, or
// CSR's logits and re-assembly); the lean one at most CSR's logits, so its peak moves to the
// 1/4-resolution stack (the 64-channel volume and dres0's output: 1.5 volumes): measured 2.1 vs
// 2.5 volumes for none / dsr, 2.1 vs 2.9 for convnet, and CSR falls by more than one volume.
TEST_P(LacSlabInference, PeakFallsByAFullResolutionVolumeForCsrAndAQuarterOtherwise) {
  const RefineMode refine = GetParam();
  constexpr int64_t kBigD = 192, kSmallH = 32, kSmallW = 64;
  const int64_t volume = kBigD * kSmallH * kSmallW * int64_t{sizeof(float)};
  const Inference whole = Infer(refine, true, 0, kBigD, kSmallH, kSmallW);
  const Inference slab = Infer(refine, false, 4, kBigD, kSmallH, kSmallW);
  const int64_t saved_at_least = refine == RefineMode::kCsr ? volume : volume / 4;
  EXPECT_LE(slab.peak_live_bytes, whole.peak_live_bytes - saved_at_least)
      << RefineModeName(refine) << ": whole " << whole.peak_live_bytes << " B, slabs " << slab.peak_live_bytes << " B";
}

INSTANTIATE_TEST_SUITE_P(Refinements, LacSlabInference,
                         ::testing::Values(RefineMode::kNone, RefineMode::kCsr, RefineMode::kDsr, RefineMode::kConvNet),
                         [](const auto& info) { return std::string(RefineModeName(info.param)); });

TEST(LacSlabOps, RowsEqualThoseOfTheWholeOutputAndRefuseGradients) {
  Rng rng(3);
  const Tensor low = Tensor::Randn({1, 1, 7, 9, 11}, &rng);
  const Tensor whole = InterpolateTrilinear(low, 26, 35, 42, true);  // 1 x 1 x 26 x 35 x 42
  const Tensor rows = InterpolateTrilinearRows(low, 26, 35, 42, true, 9, 22);
  ASSERT_EQ(rows.shape(), (Shape{1, 1, 26, 13, 42}));
  for (int64_t d = 0; d < 26; ++d)
    for (int64_t y = 0; y < 13; ++y)
      for (int64_t x = 0; x < 42; ++x)
        ASSERT_EQ(rows.data<float>()[(d * 13 + y) * 42 + x], whole.data<float>()[(d * 35 + y + 9) * 42 + x]);
  const Tensor value = Tensor::Randn({1, 5, 13, 17}, &rng);
  const Tensor offset = Tensor::Randn({1, 4, 13, 17}, &rng), modulation = Tensor::Rand({1, 2, 13, 17}, 0, 1, &rng);
  const Tensor all = CostReassemble(value, offset, modulation);
  const Tensor part = CostReassembleRows(value, offset, modulation, 4, 11);
  ASSERT_EQ(part.shape(), (Shape{1, 5, 7, 17}));
  for (int64_t c = 0; c < 5; ++c)
    for (int64_t y = 0; y < 7; ++y)
      for (int64_t x = 0; x < 17; ++x)
        ASSERT_EQ(part.data<float>()[(c * 7 + y) * 17 + x], all.data<float>()[(c * 13 + y + 4) * 17 + x]);
  EXPECT_THROW(InterpolateTrilinearRows(low, 26, 35, 42, true, 30, 36), InvalidArgument);
  Tensor needs_grad = low.Detach();
  needs_grad.set_requires_grad(true);
  EXPECT_THROW(InterpolateTrilinearRows(needs_grad, 26, 35, 42, true, 0, 5), InvalidArgument);
  NoGradGuard no_grad;
  EXPECT_NO_THROW(InterpolateTrilinearRows(needs_grad, 26, 35, 42, true, 0, 5));
}

TEST(LacSlabOps, WindowMassIsTheClippedWindowAroundTheFirstMaximum) {
  // One pixel, D = 6: p = [0.1, 0.3, 0.3, 0.05, 0.05, 0.2]; first maximum at 1.
  const Tensor p = Tensor::FromVector(std::vector<float>{0.1f, 0.3f, 0.3f, 0.05f, 0.05f, 0.2f}, {1, 6, 1, 1});
  EXPECT_FLOAT_EQ(WindowMass(p, 1).data<float>()[0], 0.7f);   // bins 0..2
  EXPECT_FLOAT_EQ(WindowMass(p, 2).data<float>()[0], 0.75f);  // bins 0..3
  EXPECT_FLOAT_EQ(WindowMass(p, 0).data<float>()[0], 1.0f);   // the whole mass
  EXPECT_THROW(WindowMass(p, -1), InvalidArgument);
}

}  // namespace
}  // namespace stereo::nn::models
