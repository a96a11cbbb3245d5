// What the autograd tape keeps alive between forward and backward: each op holds only the
// tensors its backward rule reads. A training step's peak is the sum of those, so one extra
// tensor per conv-BN-ReLU layer or per loss head is a large share of it.
#include <gtest/gtest.h>

#include <cstring>

#include "stereo/base/buffer_allocator.h"
#include "stereo/nn/ops.h"
#include "stereo/nn/tensor.h"

namespace stereo::nn {
namespace {

constexpr int64_t kElements = int64_t{1} << 20;  // 4 MiB of float32
constexpr double kTensorBytes = 4.0 * kElements;

// Live pool bytes beyond `base`, in tensors of kElements floats.
double LiveTensors(int64_t base) { return static_cast<double>(GetBufferUsage().live_bytes - base) / kTensorBytes; }

Tensor Leaf() {
  Tensor leaf = Tensor::Full({kElements}, 0.25f);
  leaf.set_requires_grad(true);
  return leaf;
}

TEST(TapeMemory, ReluKeepsItsOutputOnly) {
  Tensor leaf = Leaf();
  const int64_t base = GetBufferUsage().live_bytes;
  Tensor y;
  {
    Tensor pre = MulScalar(leaf, -2.0);  // saves nothing
    y = Relu(AddScalar(pre, 1.0));       // saves y; its input dies with this scope
  }
  EXPECT_NEAR(LiveTensors(base), 1.0, 0.01);  // y only
  Sum(y).Backward();
  EXPECT_FLOAT_EQ(leaf.grad().data<float>()[0], -2.0f);  // 1 - 2 * 0.25 > 0: the ReLU passes
}

TEST(TapeMemory, LogShiftedKeepsOnlyItsInputAndMatchesLogOfAddScalar) {
  Tensor a = Leaf(), b = Leaf();
  const int64_t base = GetBufferUsage().live_bytes;
  Tensor fused = Sum(LogShifted(Sigmoid(a), 1e-8));
  // Sigmoid's output (kept by Sigmoid and LogShifted alike) is all that stays: the log itself
  // is not needed by Sum's backward.
  EXPECT_NEAR(LiveTensors(base), 1.0, 0.01);
  const int64_t between = GetBufferUsage().live_bytes;
  Tensor staged = Sum(Log(AddScalar(Sigmoid(b), 1e-8)));
  EXPECT_NEAR(LiveTensors(between), 2.0, 0.01);  // the sigmoid and its shifted copy
  EXPECT_EQ(fused.item(), staged.item());
  fused.Backward();
  staged.Backward();
  EXPECT_EQ(std::memcmp(a.grad().raw(), b.grad().raw(), a.grad().nbytes()), 0);
}

// The first conv of a network reads the image, which needs no gradient: its backward computes
// (and allocates) dw only, no image-sized dx (a backward-data pass as costly as the forward,
// and for a 3-channel input the slowest of the three). With the image marked, dx is there.
TEST(TapeMemory, ConvOnAnImageComputesNoInputGradient) {
  Conv2dParams p;
  p.stride = {2, 2};
  p.padding = {1, 1};
  for (bool image_needs_grad : {false, true}) {
    Tensor image = Tensor::Full({1, 4, 512, 512}, 0.5f);  // kElements floats
    if (image_needs_grad) image.set_requires_grad(true);
    Tensor w = Tensor::Full({2, 4, 3, 3}, 0.1f);
    w.set_requires_grad(true);
    Tensor loss = Sum(Conv2d(image, w, Tensor(), p));  // 2 x 256 x 256 outputs
    const int64_t before = GetBufferUsage().live_bytes;
    ResetBufferPeaks();
    loss.Backward();
    const double peak = static_cast<double>(GetBufferUsage().peak_live_bytes - before) / kTensorBytes;
    if (image_needs_grad) {
      EXPECT_GE(peak, 1.0);  // dx: one image
      EXPECT_TRUE(image.grad().defined());
    } else {
      EXPECT_LT(peak, 0.5);  // dy (1/8 of an image) and dw
      EXPECT_FALSE(image.grad().defined());
    }
    // The centre tap reads a valid pixel for every one of the 256 x 256 outputs.
    EXPECT_FLOAT_EQ(w.grad().data<float>()[4], 0.5f * 256 * 256);
  }
}

}  // namespace
}  // namespace stereo::nn
