// Fast convolution kernels vs naive double references (reference.h) on odd shapes, per kernel
// pass; the tolerances are conv_check.h's.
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

std::vector<std::pair<std::string, Conv3dShape>> Conv3dCases() {
  std::vector<std::pair<std::string, Conv3dShape>> cases;
  Conv3dShape s = Shape3d(2, 3, 5, 7, 9, 4, 3, 3, 3);
  s.pad_d = s.pad_h = s.pad_w = 1;
  cases.push_back({"k3 s1 p1", s});
  s = Shape3d(2, 3, 5, 7, 9, 4, 3, 3, 3);
  s.stride_d = s.stride_h = s.stride_w = 2;
  cases.push_back({"k3 s2 p0", s});
  s = Shape3d(2, 3, 5, 7, 9, 4, 3, 3, 3);
  s.stride_d = 2, s.stride_h = 1, s.stride_w = 2;
  s.pad_d = s.pad_h = s.pad_w = 2;
  s.dilation_d = s.dilation_h = s.dilation_w = 2;
  cases.push_back({"k3 s(2,1,2) p2 d2", s});
  s = Shape3d(2, 6, 5, 7, 9, 6, 3, 1, 2);
  s.pad_d = 1, s.pad_h = 0, s.pad_w = 1;
  s.groups = 3;
  cases.push_back({"k(3,1,2) groups 3", s});
  s = Shape3d(2, 5, 5, 7, 9, 4, 1, 1, 1);
  cases.push_back({"pointwise", s});
  s = Shape3d(1, 3, 5, 7, 9, 4, 2, 2, 2);
  s.stride_d = s.stride_h = s.stride_w = 3;
  s.pad_d = s.pad_h = s.pad_w = 1;
  cases.push_back({"k2 s3 p1", s});
  // Many channels: several pixel tiles and input-channel blocks per call.
  s = Shape3d(1, 12, 9, 17, 33, 5, 3, 3, 3);
  s.pad_d = s.pad_h = s.pad_w = 1;
  cases.push_back({"12ch multi-tile", s});
  return cases;
}

TEST(Conv3d, FloatMatchesReference) {
  for (const auto& [name, shape] : Conv3dCases()) CheckConv3d<float>(shape, name);
}

TEST(Conv3d, DoubleMatchesReference) {
  for (const auto& [name, shape] : Conv3dCases()) CheckConv3d<double>(shape, name);
}

// ---- conv2d ----

std::vector<std::pair<std::string, Conv2dShape>> Conv2dCases() {
  std::vector<std::pair<std::string, Conv2dShape>> cases;
  Conv2dShape s = Shape2d(2, 3, 13, 11, 4, 3, 3);
  s.pad_h = s.pad_w = 1;
  cases.push_back({"3x3 s1 p1", s});
  s = Shape2d(2, 3, 13, 11, 4, 3, 3);
  s.stride_h = s.stride_w = 2;
  cases.push_back({"3x3 s2 p0", s});
  s = Shape2d(2, 3, 13, 11, 4, 3, 3);
  s.pad_h = s.pad_w = 2;
  s.dilation_h = s.dilation_w = 2;
  cases.push_back({"3x3 p2 d2", s});
  s = Shape2d(2, 3, 13, 11, 6, 3, 3);
  s.pad_h = s.pad_w = 1;
  s.groups = 3;
  cases.push_back({"depthwise x2 groups 3", s});
  s = Shape2d(2, 6, 13, 11, 3, 3, 2);
  s.stride_h = 2, s.stride_w = 1, s.pad_h = 1, s.pad_w = 2;
  s.groups = 3;
  cases.push_back({"3x2 s(2,1) p(1,2) groups 3", s});
  s = Shape2d(2, 5, 13, 11, 4, 1, 1);
  cases.push_back({"1x1", s});
  s = Shape2d(1, 16, 97, 131, 5, 3, 3);
  s.pad_h = s.pad_w = 1;
  cases.push_back({"131x97 16ch", s});
  // A first-conv-like stride-2 layer whose 58-wide output rows end in one 49-64 column block (4
  // vectors per row on AVX-512, in passes of 4 and then 4 + 1 of the 13 output channels).
  s = Shape2d(1, 3, 9, 115, 13, 3, 3);
  s.stride_h = s.stride_w = 2;
  s.pad_h = s.pad_w = 1;
  cases.push_back({"3x3 s2 p1 58 wide 13 outputs", s});
  // K = 207 (two k blocks, so C is read back): 112-wide rows written straight into y as 48 + 64
  // columns (the AVX-512 whole-block kernels, no masks), 80-wide ones through the C tile; 11
  // output channels (a last pass of 3 rows).
  s = Shape2d(1, 23, 5, 112, 11, 3, 3);
  s.pad_h = s.pad_w = 1;
  cases.push_back({"3x3 p1 112 wide K 207", s});
  s = Shape2d(1, 23, 5, 80, 11, 3, 3);
  s.pad_h = s.pad_w = 1;
  cases.push_back({"3x3 p1 80 wide K 207", s});
  // Backward-weight's AVX-512 column blocks 64 + 32 + 16 (100 outputs pad to 112; K = 63 rows: 8
  // blocks of 6 and 3 of 5 in the 64-column block, 3 of 11 and 3 of 10 in the others), dilated.
  s = Shape2d(1, 7, 9, 13, 100, 3, 3);
  s.pad_h = s.pad_w = 2;
  s.dilation_h = s.dilation_w = 2;
  cases.push_back({"3x3 p2 d2 100 outputs K 63", s});
  for (const auto& [name, shape] : RingCases()) cases.push_back({name, shape});
  return cases;
}

TEST(Conv2d, FloatMatchesReference) {
  for (const auto& [name, shape] : Conv2dCases()) CheckConv2d<float>(shape, name);
}

TEST(Conv2d, DoubleMatchesReference) {
  for (const auto& [name, shape] : Conv2dCases()) CheckConv2d<double>(shape, name);
}

// ---- conv_transpose3d ----

std::vector<std::pair<std::string, ConvTranspose3dShape>> TransposedCases() {
  std::vector<std::pair<std::string, ConvTranspose3dShape>> cases;
  ConvTranspose3dShape s = ShapeT(2, 3, 3, 4, 5, 4, 3);
  s.stride_d = s.stride_h = s.stride_w = 2;
  s.pad_d = s.pad_h = s.pad_w = 1;
  s.output_padding_d = s.output_padding_h = s.output_padding_w = 1;
  cases.push_back({"hourglass up: s2 p1 op1", s});
  s = ShapeT(2, 3, 3, 4, 5, 4, 3);
  cases.push_back({"s1 p0", s});
  s = ShapeT(1, 3, 3, 4, 5, 4, 3);
  s.stride_d = 2, s.stride_h = 3, s.stride_w = 1;
  s.pad_d = 0, s.pad_h = 1, s.pad_w = 1;
  s.output_padding_d = 1, s.output_padding_h = 2, s.output_padding_w = 0;
  s.dilation_w = 2;
  cases.push_back({"s(2,3,1) p(0,1,1) op(1,2,0) dil_w 2", s});
  s = ShapeT(2, 4, 3, 4, 5, 6, 3);
  s.stride_d = s.stride_h = s.stride_w = 2;
  s.pad_d = s.pad_h = s.pad_w = 1;
  s.groups = 2;
  cases.push_back({"groups 2 s2 p1", s});
  return cases;
}

TEST(ConvTranspose3d, FloatMatchesReference) {
  for (const auto& [name, shape] : TransposedCases()) CheckTransposed<float>(shape, name);
}

TEST(ConvTranspose3d, DoubleMatchesReference) {
  for (const auto& [name, shape] : TransposedCases()) CheckTransposed<double>(shape, name);
}

TEST(ConvTranspose3d, OutputSizeFollowsPyTorch) {
  // torch.nn.ConvTranspose3d(64, 32, 3, stride=2, padding=1, output_padding=1) on 24x32x64.
  ConvTranspose3dShape s = ShapeT(1, 64, 24, 32, 64, 32, 3);
  s.stride_d = s.stride_h = s.stride_w = 2;
  s.pad_d = s.pad_h = s.pad_w = 1;
  s.output_padding_d = s.output_padding_h = s.output_padding_w = 1;
  EXPECT_EQ(s.out_d(), 48);
  EXPECT_EQ(s.out_h(), 64);
  EXPECT_EQ(s.out_w(), 128);
  EXPECT_EQ(s.WeightSize(), size_t(64) * 32 * 27);
}

}  // namespace
}  // namespace stereo::nn::kernels
