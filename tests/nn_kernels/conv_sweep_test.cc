// Convolution kernels over sweeps of stride / padding / dilation / groups, the AVX-512 ring and
// fused-epilogue paths, streamed outputs, thread-count independence, the bias gradient and shape
// errors; the reference checks and tolerances are conv_check.h's.
#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "conv_check.h"
#include "reference.h"
#include "stereo/base/error.h"
#include "stereo/base/parallel.h"
#include "stereo/nn/kernels.h"

namespace stereo::nn::kernels {
namespace {

using namespace conv_check;

// ---- sweeps over the float slab paths (conv_slab.cc on AVX2 CPUs) ----

// Every stride x padding x dilation combination, kernels (3,2,3), groups 1 and 2, odd sizes.
TEST(ConvSweep, Conv3dStridePadDilationGroups) {
  int checked = 0;
  for (int stride : {1, 2}) {
    for (int pad : {0, 1, 2}) {
      for (int dil : {1, 2}) {
        Conv3dShape s = Shape3d(2, 4, 5, 6, 9, 6, 3, 2, 3);
        s.stride_d = s.stride_h = s.stride_w = stride;
        s.pad_d = s.pad_h = s.pad_w = pad;
        s.dilation_d = s.dilation_h = s.dilation_w = dil;
        s.groups = (pad + dil) % 2 + 1;
        if (!s.IsValid(nullptr)) continue;
        CheckConv3d<float>(s, "conv3d s" + std::to_string(stride) + " p" + std::to_string(pad) + " d" +
                                  std::to_string(dil) + " g" + std::to_string(s.groups));
        ++checked;
      }
    }
  }
  EXPECT_EQ(checked, 12);
}

TEST(ConvSweep, Conv2dStridePadDilationGroups) {
  int checked = 0;
  for (int stride : {1, 2, 3}) {
    for (int pad : {0, 1, 2}) {
      for (int dil : {1, 2}) {
        Conv2dShape s = Shape2d(2, 6, 13, 11, 9, 3, 2);
        s.stride_h = stride, s.stride_w = stride == 1 ? 2 : 1;  // mixed strides too
        s.pad_h = pad, s.pad_w = 2 - pad;
        s.dilation_h = dil, s.dilation_w = 3 - dil;
        s.groups = pad == 1 ? 3 : 1;
        if (!s.IsValid(nullptr)) continue;
        CheckConv2d<float>(s, "conv2d s" + std::to_string(stride) + " p" + std::to_string(pad) + " d" +
                                  std::to_string(dil) + " g" + std::to_string(s.groups));
        ++checked;
      }
    }
  }
  EXPECT_EQ(checked, 18);
}

// One output row of these exceeds the 2 MiB slab budget, so rows are tiled in width (forward with
// 64 input channels; backward-data with 64 dy channels).
TEST(ConvSweep, WidthTiledWideRows) {
  Conv2dShape s = Shape2d(1, 64, 3, 2801, 4, 3, 3);
  s.pad_h = s.pad_w = 1;
  CheckConv2d<float>(s, "64ch x 2801 wide");
  s = Shape2d(1, 4, 3, 2801, 64, 3, 3);
  s.pad_h = s.pad_w = 1;
  CheckConv2d<float>(s, "4ch -> 64ch x 2801 wide");
  // Stride 2: width tiles of the even/odd column split (forward) and of the two width phases
  // stored interleaved (backward-data, 96 dy channels x 4101).
  s = Shape2d(1, 64, 3, 2801, 4, 3, 3);
  s.stride_h = s.stride_w = 2;
  s.pad_h = s.pad_w = 1;
  CheckConv2d<float>(s, "64ch x 2801 wide, stride 2");
  s = Shape2d(1, 4, 3, 8201, 96, 3, 3);
  s.stride_h = s.stride_w = 2;
  s.pad_h = s.pad_w = 1;
  CheckConv2d<float>(s, "4ch -> 96ch x 8201 wide, stride 2");
}

// Transposed convs: strides 1-3 with every output_padding, paddings 0-2, dilations 1-2, kernels 2
// and 3 (stride 3 with kernel 2 leaves one output phase without any tap: bias only).
TEST(ConvSweep, TransposedStridePadOutputPaddingDilation) {
  int checked = 0;
  for (int stride : {1, 2, 3}) {
    for (int pad : {0, 1, 2}) {
      for (int dil : {1, 2}) {
        for (int op = 0; op < stride; ++op) {
          ConvTranspose3dShape s = ShapeT(2, 4, 3, 4, 5, 6, 3);
          s.s = 2;
          s.stride_d = s.stride_h = s.stride_w = stride;
          s.pad_d = s.pad_h = s.pad_w = pad;
          s.dilation_d = s.dilation_h = s.dilation_w = dil;
          s.output_padding_d = s.output_padding_h = s.output_padding_w = op;
          s.groups = (pad + op) % 2 + 1;
          if (!s.IsValid(nullptr)) continue;
          CheckTransposed<float>(s, "transposed s" + std::to_string(stride) + " p" + std::to_string(pad) + " d" +
                                        std::to_string(dil) + " op" + std::to_string(op) + " g" +
                                        std::to_string(s.groups));
          ++checked;
        }
      }
    }
  }
  EXPECT_GE(checked, 30);
}

// Every float path with several work items, weight chunks and ring reloads: 1 vs 2 threads.
std::vector<float> SweepOutputs() {
  std::vector<float> all;
  auto append = [&](const std::vector<float>& v) { all.insert(all.end(), v.begin(), v.end()); };
  {
    Conv3dShape s = Shape3d(2, 8, 11, 9, 17, 6, 3, 3, 3);
    s.stride_d = s.stride_h = s.stride_w = 2;
    s.pad_d = s.pad_h = s.pad_w = 1;
    s.groups = 2;
    const auto x = ToFloat(RandomVector(s.InputSize(), 51));
    const auto w = ToFloat(RandomVector(s.WeightSize(), 52));
    const auto dy = ToFloat(RandomVector(s.OutputSize(), 53));
    std::vector<float> y(s.OutputSize()), dx(s.InputSize()), dw(s.WeightSize());
    Conv3dForward(s, x.data(), w.data(), static_cast<const float*>(nullptr), y.data());
    Conv3dBackwardData(s, dy.data(), w.data(), dx.data());
    Conv3dBackwardWeight(s, dy.data(), x.data(), dw.data(), static_cast<float*>(nullptr));
    append(y), append(dx), append(dw);
  }
  {
    Conv2dShape s = Shape2d(1, 16, 41, 37, 8, 3, 3);
    s.pad_h = s.pad_w = 2;
    s.dilation_h = s.dilation_w = 2;
    const auto x = ToFloat(RandomVector(s.InputSize(), 54));
    const auto w = ToFloat(RandomVector(s.WeightSize(), 55));
    const auto dy = ToFloat(RandomVector(s.OutputSize(), 56));
    std::vector<float> y(s.OutputSize()), dx(s.InputSize()), dw(s.WeightSize());
    Conv2dForward(s, x.data(), w.data(), static_cast<const float*>(nullptr), y.data());
    Conv2dBackwardData(s, dy.data(), w.data(), dx.data());
    Conv2dBackwardWeight(s, dy.data(), x.data(), dw.data(), static_cast<float*>(nullptr));
    append(y), append(dx), append(dw);
  }
  {
    ConvTranspose3dShape s = ShapeT(1, 8, 6, 7, 9, 6, 3);
    s.stride_d = s.stride_h = s.stride_w = 2;
    s.pad_d = s.pad_h = s.pad_w = 1;
    s.output_padding_d = s.output_padding_h = s.output_padding_w = 1;
    const auto x = ToFloat(RandomVector(s.InputSize(), 57));
    const auto w = ToFloat(RandomVector(s.WeightSize(), 58));
    const auto b = ToFloat(RandomVector(size_t(s.k), 59));
    const auto dy = ToFloat(RandomVector(s.OutputSize(), 60));
    std::vector<float> y(s.OutputSize()), dx(s.InputSize()), dw(s.WeightSize()), db(size_t(s.k));
    ConvTranspose3dForward(s, x.data(), w.data(), b.data(), y.data());
    ConvTranspose3dBackwardData(s, dy.data(), w.data(), dx.data());
    ConvTranspose3dBackwardWeight(s, dy.data(), x.data(), dw.data(), db.data());
    append(y), append(dx), append(dw), append(db);
  }
  return all;
}

TEST(ConvSweep, OneAndTwoThreadsBitIdentical) {
  SetNumThreads(1);
  const std::vector<float> one = SweepOutputs();
  SetNumThreads(2);
  const std::vector<float> two = SweepOutputs();
  SetNumThreads(0);
  ASSERT_EQ(one.size(), two.size());
  EXPECT_EQ(std::memcmp(one.data(), two.data(), one.size() * sizeof(float)), 0);
}

// The ring path's outputs (bias, and the folded batch norm + ReLU) do not depend on the thread
// count, and the fused ones match the plain conv followed by the epilogue.
TEST(ConvRing, FusedAndOneVsTwoThreadsBitIdentical) {
  for (const auto& [name, s] : RingCases()) {
    const auto x = ToFloat(RandomVector(s.InputSize(), 71));
    const auto w = ToFloat(RandomVector(s.WeightSize(), 72));
    const auto b = ToFloat(RandomVector(size_t(s.k), 73));
    const auto scale = ToFloat(RandomVector(size_t(s.k), 74));
    std::vector<float> plain[2], fused[2];
    for (int threads : {1, 2}) {
      SetNumThreads(threads);
      std::vector<float>& p = plain[threads - 1];
      std::vector<float>& f = fused[threads - 1];
      p.assign(s.OutputSize(), std::numeric_limits<float>::quiet_NaN());
      f.assign(s.OutputSize(), std::numeric_limits<float>::quiet_NaN());
      Conv2dForward(s, x.data(), w.data(), b.data(), p.data());
      Conv2dForwardFused(s, x.data(), w.data(), scale.data(), b.data(), true, f.data());
    }
    SetNumThreads(0);
    EXPECT_EQ(std::memcmp(plain[0].data(), plain[1].data(), plain[0].size() * sizeof(float)), 0) << name;
    EXPECT_EQ(std::memcmp(fused[0].data(), fused[1].data(), fused[0].size() * sizeof(float)), 0) << name;
    // fused = max(0, scale * (conv + b - b) + b) up to rounding: check against the plain output.
    const size_t pixels = s.OutputSize() / size_t(s.k);
    int clamped = 0;
    for (size_t i = 0; i < plain[0].size(); ++i) {
      const size_t k = i / pixels;
      const float expected = std::max(0.0f, scale[k] * (plain[0][i] - b[k]) + b[k]);
      ASSERT_NEAR(fused[0][i], expected, 1e-4f * (1.0f + std::abs(expected))) << name << " at " << i;
      clamped += fused[0][i] == 0.0f;
    }
    EXPECT_GT(clamped, 0) << name << ": the ReLU never clamped, the test would not see it";
  }
}

// ---- fused inference ----

TEST(ConvFused, MatchesConvThenScaleShiftRelu) {
  Conv3dShape s = Shape3d(1, 4, 5, 6, 7, 5, 3, 3, 3);
  s.pad_d = s.pad_h = s.pad_w = 1;
  const auto x = ToFloat(RandomVector(s.InputSize(), 31));
  const auto w = ToFloat(RandomVector(s.WeightSize(), 32));
  const auto scale = ToFloat(RandomVector(size_t(s.k), 33));
  const auto shift = ToFloat(RandomVector(size_t(s.k), 34));
  std::vector<float> plain(s.OutputSize()), fused(s.OutputSize()), fused_linear(s.OutputSize());
  Conv3dForward(s, x.data(), w.data(), static_cast<const float*>(nullptr), plain.data());
  Conv3dForwardFused(s, x.data(), w.data(), scale.data(), shift.data(), true, fused.data());
  Conv3dForwardFused(s, x.data(), w.data(), scale.data(), shift.data(), false, fused_linear.data());
  const size_t pixels = s.OutputSize() / s.k;
  int clamped = 0;
  for (size_t i = 0; i < plain.size(); ++i) {
    const float linear = scale[i / pixels] * plain[i] + shift[i / pixels];
    EXPECT_NEAR(fused_linear[i], linear, 1e-5f) << i;
    EXPECT_NEAR(fused[i], std::max(0.0f, linear), 1e-5f) << i;
    clamped += fused[i] == 0.0f;
  }
  EXPECT_GT(clamped, int(plain.size() / 5));  // the ReLU really cut something

  Conv2dShape s2 = Shape2d(2, 3, 9, 11, 4, 3, 3);
  s2.pad_h = s2.pad_w = 1;
  const auto x2 = ToFloat(RandomVector(s2.InputSize(), 35));
  const auto w2 = ToFloat(RandomVector(s2.WeightSize(), 36));
  std::vector<float> plain2(s2.OutputSize()), fused2(s2.OutputSize());
  Conv2dForward(s2, x2.data(), w2.data(), static_cast<const float*>(nullptr), plain2.data());
  Conv2dForwardFused(s2, x2.data(), w2.data(), nullptr, shift.data(), true, fused2.data());
  const size_t pixels2 = size_t(s2.out_h()) * s2.out_w();
  for (size_t i = 0; i < plain2.size(); ++i) {
    EXPECT_NEAR(fused2[i], std::max(0.0f, plain2[i] + shift[(i / pixels2) % s2.k]), 1e-5f) << i;
  }
}

// An output larger than kStreamOutputBytes (16 MiB) is written with non-temporal stores and the
// epilogue fused into the copy-out; y starts one float past an aligned address so that every row
// has an unaligned head.
TEST(ConvFused, LargeStreamedOutputMatchesReference) {
  Conv3dShape s = Shape3d(1, 1, 9, 67, 131, 56, 1, 3, 3);
  s.pad_h = s.pad_w = 1;
  ASSERT_GT(s.OutputSize() * sizeof(float), size_t(16) << 20);
  const auto x = RandomVector(s.InputSize(), 51), w = RandomVector(s.WeightSize(), 52);
  const auto b = RandomVector(size_t(s.k), 53), scale = RandomVector(size_t(s.k), 54);
  const auto xf = ToFloat(x), wf = ToFloat(w), bf = ToFloat(b), scalef = ToFloat(scale);
  const std::vector<double> ref = testing::RefConvForward(s, x, w, &b);
  std::vector<float> buffer(s.OutputSize() + 1, std::numeric_limits<float>::quiet_NaN());
  std::vector<float> y(s.OutputSize());
  Conv3dForward(s, xf.data(), wf.data(), bf.data(), buffer.data() + 1);
  std::copy(buffer.begin() + 1, buffer.end(), y.begin());
  ExpectClose(y, ref, "streamed forward with bias");
  // Fused: relu(scale * conv + shift) with shift = the bias, i.e. relu(scale * (ref - b) + b).
  std::fill(buffer.begin(), buffer.end(), std::numeric_limits<float>::quiet_NaN());
  Conv3dForwardFused(s, xf.data(), wf.data(), scalef.data(), bf.data(), true, buffer.data() + 1);
  std::copy(buffer.begin() + 1, buffer.end(), y.begin());
  const size_t pixels = s.OutputSize() / s.k;
  std::vector<double> fused_ref(ref.size());
  for (size_t i = 0; i < ref.size(); ++i) {
    const size_t k = i / pixels;
    fused_ref[i] = std::max(0.0, double(scalef[k]) * (ref[i] - b[k]) + b[k]);
  }
  ExpectClose(y, fused_ref, "streamed fused scale/shift/relu");
}

// A stride-2 transposed conv whose output exceeds kStreamOutputBytes: on AVX-512 its two width
// phases are computed side by side and stored interleaved with non-temporal stores (StorePair).
// Odd output extents (phase 1 one column short of phase 0), y aligned and one float past aligned.
TEST(ConvTranspose3d, LargeStreamedStride2OutputMatchesReference) {
  ConvTranspose3dShape s = ShapeT(1, 3, 9, 33, 65, 32, 3);
  s.stride_d = s.stride_h = s.stride_w = 2;
  s.pad_d = s.pad_h = s.pad_w = 1;
  ASSERT_EQ(s.out_w(), 129);
  ASSERT_GT(s.OutputSize() * sizeof(float), size_t(16) << 20);
  const auto x = RandomVector(s.InputSize(), 61), w = RandomVector(s.WeightSize(), 62);
  const auto b = RandomVector(size_t(s.k), 63);
  std::vector<double> ref(s.OutputSize(), 0.0);
  testing::ForEachTransposedTerm(s, [&](size_t xi, size_t wi, size_t yi) { ref[yi] += x[xi] * w[wi]; });
  const size_t pixels = s.OutputSize() / s.k;
  for (size_t i = 0; i < ref.size(); ++i) ref[i] += b[i / pixels];
  const auto xf = ToFloat(x), wf = ToFloat(w), bf = ToFloat(b);
  for (int shift : {0, 1}) {
    std::vector<float> buffer(s.OutputSize() + 1, std::numeric_limits<float>::quiet_NaN());
    ConvTranspose3dForward(s, xf.data(), wf.data(), bf.data(), buffer.data() + shift);
    const std::vector<float> y(buffer.begin() + shift, buffer.begin() + shift + long(s.OutputSize()));
    ExpectClose(y, ref, "streamed transposed forward, y shifted by " + std::to_string(shift));
  }
}

// ---- determinism and errors ----

// Runs all passes of a multi-chunk conv3d and a transposed conv, returns every output.
std::vector<float> AllOutputs() {
  Conv3dShape s = Shape3d(2, 12, 9, 17, 33, 6, 3, 3, 3);
  s.pad_d = s.pad_h = s.pad_w = 1;
  const auto x = ToFloat(RandomVector(s.InputSize(), 41));
  const auto w = ToFloat(RandomVector(s.WeightSize(), 42));
  const auto dy = ToFloat(RandomVector(s.OutputSize(), 43));
  std::vector<float> y(s.OutputSize()), dx(s.InputSize()), dw(s.WeightSize()), db(size_t(s.k));
  Conv3dForward(s, x.data(), w.data(), static_cast<const float*>(nullptr), y.data());
  Conv3dBackwardData(s, dy.data(), w.data(), dx.data());
  Conv3dBackwardWeight(s, dy.data(), x.data(), dw.data(), db.data());
  std::vector<float> all = y;
  all.insert(all.end(), dx.begin(), dx.end());
  all.insert(all.end(), dw.begin(), dw.end());
  all.insert(all.end(), db.begin(), db.end());
  return all;
}

TEST(ConvDeterminism, OneAndTwoThreadsBitIdentical) {
  SetNumThreads(1);
  const std::vector<float> one = AllOutputs();
  SetNumThreads(2);
  const std::vector<float> two = AllOutputs();
  SetNumThreads(0);
  ASSERT_EQ(one.size(), two.size());
  EXPECT_EQ(std::memcmp(one.data(), two.data(), one.size() * sizeof(float)), 0);
}

// The float bias gradient (an AVX-512 path of 16 channels per vector pair where the CPU has it,
// else 8 scalar chains; the simd_avx2 run takes the second) is exactly each channel's double sum of
// dy over images and pixels in order, rounded once: channels and pixels not multiples of 16, two
// images.
TEST(ConvBias, GradientIsTheInOrderDoubleSum) {
  for (const int k : {5, 16, 37}) {
    Conv2dShape s = Shape2d(2, 3, 7, 9, k, 3, 3);  // 2 x k x 5 x 7 outputs: 35 pixels
    const auto x = ToFloat(RandomVector(s.InputSize(), 51));
    const auto dy = ToFloat(RandomVector(s.OutputSize(), 52));
    std::vector<float> dw(s.WeightSize()), db(size_t(k), std::numeric_limits<float>::quiet_NaN());
    Conv2dBackwardWeight(s, dy.data(), x.data(), dw.data(), db.data());
    const int64_t pixels = int64_t(s.out_h()) * s.out_w();
    for (int c = 0; c < k; ++c) {
      double sum = 0.0;
      for (int ni = 0; ni < s.n; ++ni) {
        for (int64_t p = 0; p < pixels; ++p) sum += dy[size_t((int64_t(ni) * k + c) * pixels + p)];
      }
      EXPECT_EQ(db[size_t(c)], float(sum)) << "k " << k << " channel " << c;
    }
  }
}

TEST(ConvErrors, InvalidShapesThrowNamingTheField) {
  Conv3dShape s = Shape3d(1, 6, 5, 5, 5, 4, 3, 3, 3);
  s.groups = 4;  // 6 channels not divisible by 4
  std::vector<float> buf(4096);
  try {
    Conv3dForward(s, buf.data(), buf.data(), static_cast<const float*>(nullptr), buf.data());
    ADD_FAILURE() << "expected InvalidArgument";
  } catch (const InvalidArgument& e) {
    EXPECT_NE(std::string(e.what()).find("c=6"), std::string::npos) << e.what();
  }
  Conv2dShape s2 = Shape2d(1, 1, 2, 2, 1, 5, 5);  // kernel larger than the padded input
  EXPECT_THROW(Conv2dForward(s2, buf.data(), buf.data(), static_cast<const float*>(nullptr), buf.data()),
               InvalidArgument);
  ConvTranspose3dShape t = ShapeT(1, 1, 2, 2, 2, 1, 3);
  t.stride_d = 2;
  t.output_padding_d = 2;  // must be < stride
  try {
    ConvTranspose3dForward(t, buf.data(), buf.data(), static_cast<const float*>(nullptr), buf.data());
    ADD_FAILURE() << "expected InvalidArgument";
  } catch (const InvalidArgument& e) {
    EXPECT_NE(std::string(e.what()).find("output_padding_d=2"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace stereo::nn::kernels
