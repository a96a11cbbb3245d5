// The fast paths of the memory-bound stereo ops (fused LSP, cost volumes, separable
// interpolation, float32 softmax, AVX2 exp, grid_sample, batch norm, the fused losses, channel L2
// norm) against naive double-precision references on odd shapes, their float32 gradients against
// the float64 ones (which the finite-difference checks validate), extra gradient checks on border
// cases, and bit-identity for 1 vs 2 threads. Elementwise ops, reductions and copies: see
// ops_fast_elementwise_test.cc.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <functional>
#include <vector>

#include "fast_path_check.h"
#include "simd_math.h"
#include "stereo/base/parallel.h"
#include "stereo/nn/ops.h"

namespace stereo::nn {
namespace {

using namespace fast_check;  // R, ExpectClose, ExpectFastPathsAgree, ExpectGrad, ...

// --- LSP ---------------------------------------------------------------------------------------

std::vector<double> NaiveLsp(const Tensor& x, int kernel, int dilation) {
  const Shape& s = x.shape();
  const std::vector<double> v = x.ToDoubleVector();
  const int64_t n = s[0], c = s[1], h = s[2], w = s[3], r = kernel / 2;
  std::vector<double> norm(static_cast<size_t>(n * h * w));
  for (int64_t b = 0; b < n; ++b)
    for (int64_t y = 0; y < h; ++y)
      for (int64_t xx = 0; xx < w; ++xx) {
        double sq = 0;
        for (int64_t ch = 0; ch < c; ++ch) sq += v[At4(s, b, ch, y, xx)] * v[At4(s, b, ch, y, xx)];
        norm[(b * h + y) * w + xx] = std::max(std::sqrt(sq), 1e-12);
      }
  const int64_t k = kernel * kernel - 1;
  std::vector<double> out(static_cast<size_t>(n * k * h * w), 0.0);
  for (int64_t b = 0; b < n; ++b) {
    int64_t j = 0;
    for (int64_t i = 0; i < kernel; ++i)
      for (int64_t jj = 0; jj < kernel; ++jj) {
        if (i == r && jj == r) continue;
        const int64_t dy = (i - r) * dilation, dx = (jj - r) * dilation;
        for (int64_t y = 0; y < h; ++y)
          for (int64_t xx = 0; xx < w; ++xx) {
            const int64_t qy = y + dy, qx = xx + dx;
            if (qy < 0 || qy >= h || qx < 0 || qx >= w) continue;
            double dot = 0;
            for (int64_t ch = 0; ch < c; ++ch) {
              dot += v[At4(s, b, ch, y, xx)] / norm[(b * h + y) * w + xx] * v[At4(s, b, ch, qy, qx)] /
                     norm[(b * h + qy) * w + qx];
            }
            out[((b * k + j) * h + y) * w + xx] = dot;
          }
        ++j;
      }
  }
  return out;
}

TEST(OpsFast, LspMatchesNaive) {
  for (int kernel : {3, 5}) {
    for (int dilation : {1, 2, 3, 8}) {
      const Tensor x = R({2, 5, 7, 9}, 10 + dilation);
      ExpectClose(LspAffinity(x, kernel, dilation).ToDoubleVector(), NaiveLsp(x, kernel, dilation), 1e-12, "lsp f64");
      ExpectClose(LspAffinity(x.To(DType::kF32), kernel, dilation).ToDoubleVector(), NaiveLsp(x, kernel, dilation),
                  2e-6, "lsp f32");
    }
  }
  // A zero feature (norm clamped to eps): affinities are 0, never NaN.
  Tensor z = Tensor::Zeros({1, 3, 4, 5}, DType::kF32);
  for (double v : LspAffinity(z, 3, 1).ToDoubleVector()) EXPECT_EQ(v, 0.0);
}

TEST(OpsFast, LspGradientsAndThreads) {
  for (int dilation : {1, 2, 5}) {
    ExpectFastPathsAgree([dilation](const Inputs& v) { return LspAffinity(v[0], 3, dilation); }, {R({2, 6, 7, 9}, 20)});
  }
  ExpectFastPathsAgree([](const Inputs& v) { return LspAffinity(v[0], 5, 2); }, {R({1, 4, 9, 11}, 21)});
  // Dilation beyond the image: most neighbours are outside.
  ExpectGrad([](const Inputs& v) { return LspAffinity(v[0], 3, 4); }, {R({1, 3, 5, 6}, 22)});
  ExpectGrad([](const Inputs& v) { return LspAffinity(v[0], 5, 2); }, {R({1, 2, 5, 7}, 23)});
}

// --- Cost volumes --------------------------------------------------------------------------------

std::vector<double> NaiveGwc(const Tensor& l, const Tensor& r, int64_t dn, int64_t groups) {
  const Shape& s = l.shape();
  const std::vector<double> a = l.ToDoubleVector(), b = r.ToDoubleVector();
  const int64_t n = s[0], c = s[1], h = s[2], w = s[3], cpg = c / groups;
  std::vector<double> out(static_cast<size_t>(n * groups * dn * h * w), 0.0);
  for (int64_t bn = 0; bn < n; ++bn)
    for (int64_t g = 0; g < groups; ++g)
      for (int64_t d = 0; d < dn; ++d)
        for (int64_t y = 0; y < h; ++y)
          for (int64_t x = d; x < w; ++x) {
            double acc = 0;
            for (int64_t k = 0; k < cpg; ++k) acc += a[At4(s, bn, g * cpg + k, y, x)] * b[At4(s, bn, g * cpg + k, y, x - d)];
            out[(((bn * groups + g) * dn + d) * h + y) * w + x] = acc / static_cast<double>(cpg);
          }
  return out;
}

std::vector<double> NaiveConcatVolume(const Tensor& l, const Tensor& r, int64_t dn) {
  const Shape& s = l.shape();
  const std::vector<double> a = l.ToDoubleVector(), b = r.ToDoubleVector();
  const int64_t n = s[0], c = s[1], h = s[2], w = s[3];
  std::vector<double> out(static_cast<size_t>(n * 2 * c * dn * h * w), 0.0);
  for (int64_t bn = 0; bn < n; ++bn)
    for (int64_t ch = 0; ch < 2 * c; ++ch)
      for (int64_t d = 0; d < dn; ++d)
        for (int64_t y = 0; y < h; ++y)
          for (int64_t x = d; x < w; ++x) {
            out[(((bn * 2 * c + ch) * dn + d) * h + y) * w + x] =
                ch < c ? a[At4(s, bn, ch, y, x)] : b[At4(s, bn, ch - c, y, x - d)];
          }
  return out;
}

TEST(OpsFast, CostVolumesMatchNaive) {
  for (int dn : {1, 4, 12}) {  // 12 > width 9: the far disparities are all zero
    const Tensor l = R({2, 6, 5, 9}, 30), r = R({2, 6, 5, 9}, 31);
    ExpectClose(GroupCorrelationVolume(l, r, dn, 3).ToDoubleVector(), NaiveGwc(l, r, dn, 3), 1e-14, "gwc f64");
    ExpectClose(GroupCorrelationVolume(l.To(DType::kF32), r.To(DType::kF32), dn, 3).ToDoubleVector(),
                NaiveGwc(l, r, dn, 3), 1e-6, "gwc f32");
    ExpectClose(ConcatCostVolume(l, r, dn).ToDoubleVector(), NaiveConcatVolume(l, r, dn), 0.0, "concat f64");
    ExpectClose(ConcatCostVolume(l.To(DType::kF32), r.To(DType::kF32), dn).ToDoubleVector(),
                NaiveConcatVolume(l, r, dn), 1e-7, "concat f32");
  }
}

TEST(OpsFast, CostVolumeGradientsAndThreads) {
  for (int dn : {3, 11}) {
    ExpectFastPathsAgree([dn](const Inputs& v) { return GroupCorrelationVolume(v[0], v[1], dn, 2); },
                         {R({2, 4, 5, 9}, 40), R({2, 4, 5, 9}, 41)});
    ExpectFastPathsAgree([dn](const Inputs& v) { return ConcatCostVolume(v[0], v[1], dn); },
                         {R({2, 3, 5, 9}, 42), R({2, 3, 5, 9}, 43)});
  }
  ExpectGrad([](const Inputs& v) { return GroupCorrelationVolume(v[0], v[1], 9, 3); }, {R({1, 3, 2, 7}, 44), R({1, 3, 2, 7}, 45)});
  ExpectGrad([](const Inputs& v) { return ConcatCostVolume(v[0], v[1], 9); }, {R({1, 2, 2, 7}, 46), R({1, 2, 2, 7}, 47)});
  // Only one side differentiated.
  Tensor l = R({1, 4, 3, 6}, 48).set_requires_grad(true), r = R({1, 4, 3, 6}, 49);
  Sum(GroupCorrelationVolume(l, r, 3, 2)).Backward();
  EXPECT_TRUE(l.grad().defined());
}

// --- Interpolation -------------------------------------------------------------------------------

// PyTorch's source index for one output index along an axis.
void NaiveAxis(int64_t in, int64_t out, bool ac, int64_t o, int64_t* i0, int64_t* i1, double* l) {
  double src = ac ? (out > 1 ? static_cast<double>(o) * (in - 1) / (out - 1) : 0.0)
                  : std::max((o + 0.5) * in / out - 0.5, 0.0);
  *i0 = std::min(static_cast<int64_t>(src), in - 1);
  *i1 = std::min(*i0 + 1, in - 1);
  *l = src - static_cast<double>(*i0);
}

std::vector<double> NaiveTrilinear(const Tensor& x, int64_t od, int64_t oh, int64_t ow, bool ac) {
  const Shape& s = x.shape();
  const std::vector<double> v = x.ToDoubleVector();
  const int64_t planes = s[0] * s[1], d = s[2], h = s[3], w = s[4];
  std::vector<double> out;
  for (int64_t p = 0; p < planes; ++p)
    for (int64_t a = 0; a < od; ++a)
      for (int64_t b = 0; b < oh; ++b)
        for (int64_t c = 0; c < ow; ++c) {
          int64_t d0, d1, h0, h1, w0, w1;
          double ld, lh, lw;
          NaiveAxis(d, od, ac, a, &d0, &d1, &ld);
          NaiveAxis(h, oh, ac, b, &h0, &h1, &lh);
          NaiveAxis(w, ow, ac, c, &w0, &w1, &lw);
          auto at = [&](int64_t i, int64_t j, int64_t k) { return v[((p * d + i) * h + j) * w + k]; };
          double acc = 0;
          for (int di = 0; di < 2; ++di)
            for (int hi = 0; hi < 2; ++hi)
              for (int wi = 0; wi < 2; ++wi) {
                acc += (di ? ld : 1 - ld) * (hi ? lh : 1 - lh) * (wi ? lw : 1 - lw) *
                       at(di ? d1 : d0, hi ? h1 : h0, wi ? w1 : w0);
              }
          out.push_back(acc);
        }
  return out;
}

TEST(OpsFast, InterpolationMatchesNaive) {
  const Tensor x = R({1, 3, 5, 7, 9}, 50);
  for (bool ac : {false, true}) {
    for (const auto& o : std::vector<std::array<int64_t, 3>>{{19, 29, 37}, {3, 4, 5}, {1, 1, 1}, {5, 70, 9}}) {
      ExpectClose(InterpolateTrilinear(x, o[0], o[1], o[2], ac).ToDoubleVector(), NaiveTrilinear(x, o[0], o[1], o[2], ac),
                  1e-13, "trilinear f64");
      ExpectClose(InterpolateTrilinear(x.To(DType::kF32), o[0], o[1], o[2], ac).ToDoubleVector(),
                  NaiveTrilinear(x, o[0], o[1], o[2], ac), 1e-6, "trilinear f32");
    }
    const Tensor x2 = R({2, 3, 7, 9}, 51);
    ExpectClose(InterpolateBilinear(x2, 29, 37, ac).ToDoubleVector(),
                NaiveTrilinear(x2.Reshape({2, 3, 1, 7, 9}), 1, 29, 37, ac), 1e-13, "bilinear f64");
  }
}

TEST(OpsFast, InterpolationGradientsAndThreads) {
  for (bool ac : {false, true}) {
    ExpectFastPathsAgree([ac](const Inputs& v) { return InterpolateTrilinear(v[0], 13, 29, 37, ac); },
                         {R({1, 2, 3, 7, 9}, 60)});
    ExpectFastPathsAgree([ac](const Inputs& v) { return InterpolateBilinear(v[0], 70, 5, ac); }, {R({2, 3, 7, 9}, 61)});
    // Downsampling and single-output axes.
    ExpectGrad([ac](const Inputs& v) { return InterpolateTrilinear(v[0], 2, 1, 3, ac); }, {R({1, 2, 5, 3, 7}, 62)});
    ExpectGrad([ac](const Inputs& v) { return InterpolateBilinear(v[0], 9, 2, ac); }, {R({1, 2, 3, 5}, 63)});
  }
}

// --- Softmax and exp ----------------------------------------------------------------------------

std::vector<double> NaiveSoftmax(const Tensor& x, int dim, bool log) {
  const Shape& s = x.shape();
  int64_t outer = 1, inner = 1;
  for (int i = 0; i < dim; ++i) outer *= s[i];
  for (size_t i = dim + 1; i < s.size(); ++i) inner *= s[i];
  const int64_t size = s[dim];
  const std::vector<double> v = x.ToDoubleVector();
  std::vector<double> out(v.size());
  for (int64_t o = 0; o < outer; ++o)
    for (int64_t i = 0; i < inner; ++i) {
      double m = -INFINITY, z = 0;
      for (int64_t k = 0; k < size; ++k) m = std::max(m, v[(o * size + k) * inner + i]);
      for (int64_t k = 0; k < size; ++k) z += std::exp(v[(o * size + k) * inner + i] - m);
      for (int64_t k = 0; k < size; ++k) {
        const double e = v[(o * size + k) * inner + i] - m;
        out[(o * size + k) * inner + i] = log ? e - std::log(z) : std::exp(e) / z;
      }
    }
  return out;
}

TEST(OpsFast, SoftmaxMatchesNaive) {
  // inner 143 (> one 128-column block, not a multiple of 8), inner 1 (last dim, 37 long), inner 3.
  const std::vector<std::pair<Shape, int>> cases{{{2, 7, 13, 11}, 1}, {{3, 5, 37}, 2}, {{2, 19, 3}, 1}};
  for (const auto& [shape, dim] : cases) {
    for (bool log : {false, true}) {
      const Tensor x = R(shape, 70, -30, 30);
      const std::vector<double> want = NaiveSoftmax(x, dim, log);
      const Tensor y = log ? LogSoftmax(x.To(DType::kF32), dim) : Softmax(x.To(DType::kF32), dim);
      ExpectClose(y.ToDoubleVector(), want, log ? 3e-6 : 1e-6, "softmax f32");
      ExpectFastPathsAgree([dim = dim, log = log](const Inputs& v) { return log ? LogSoftmax(v[0], dim) : Softmax(v[0], dim); },
                           {R(shape, 71, -5, 5)}, 1e-5);
    }
  }
  // Very large and very negative logits: no overflow, probabilities sum to 1, underflow to 0.
  Tensor x = Tensor::FromVector(std::vector<float>{1000.0f, 0.0f, -1000.0f, 999.0f}, {1, 4});
  const std::vector<double> p = Softmax(x, 1).ToDoubleVector();
  EXPECT_NEAR(p[0], 1.0 / (1.0 + std::exp(-1.0)), 1e-6);
  EXPECT_EQ(p[1], 0.0);
  EXPECT_EQ(p[2], 0.0);
  EXPECT_NEAR(p[0] + p[3], 1.0, 1e-6);
}

TEST(OpsFast, VectorExpMatchesStdExpAndItsScalarTail) {
  std::vector<float> x;
  for (float v = -87.0f; v <= 88.0f; v += 0.0137f) x.push_back(v);
  std::vector<float> y(x.size());
  detail::ExpArray(x.data(), y.data(), static_cast<int>(x.size()));
  double worst = 0;
  for (size_t i = 0; i < x.size(); ++i) {
    EXPECT_EQ(y[i], detail::ExpScalar(x[i])) << "x = " << x[i];  // vector body == scalar tail, bit for bit
    worst = std::max(worst, std::abs(static_cast<double>(y[i]) - std::exp(static_cast<double>(x[i]))) /
                                std::exp(static_cast<double>(x[i])));
  }
  EXPECT_LT(worst, 3e-7);
  // The softmax pass (16-lane body where the build has AVX-512, then 8 lanes, then the tail):
  // 29 elements reach every body; each must equal the scalar form of exp(x - m).
  for (size_t start = 0; start + 29 <= x.size(); start += 977) {
    std::vector<float> m(29), e(29), sum(29, 0.5f);
    for (int i = 0; i < 29; ++i) m[i] = 0.25f * static_cast<float>(i % 5);
    detail::ExpSubAccumulate(&x[start], m.data(), e.data(), sum.data(), 29);
    for (int i = 0; i < 29; ++i) {
      const float want = detail::ExpScalar(x[start + i] - m[i]);
      ASSERT_EQ(e[i], want) << "x = " << x[start + i] << ", lane " << i;
      ASSERT_EQ(sum[i], 0.5f + want) << "lane " << i;
    }
  }
  EXPECT_EQ(detail::ExpScalar(-1000.0f), 0.0f);
  EXPECT_EQ(detail::ExpScalar(0.0f), 1.0f);
}

TEST(OpsFast, GridSampleGradientsAndThreads) {
  // Grid points partly outside [-1, 1] (zeros padding), several pixel chunks per batch.
  for (bool ac : {false, true}) {
    // 6 planes: the sliced input-gradient scatter; 10 planes: one chunk per plane.
    ExpectFastPathsAgree([ac](const Inputs& v) { return GridSample(v[0], v[1], ac); },
                         {R({2, 3, 7, 9}, 95), R({2, 40, 60, 2}, 96, -1.2, 1.2)}, 1e-4);
    ExpectFastPathsAgree([ac](const Inputs& v) { return GridSample(v[0], v[1], ac); },
                         {R({2, 5, 7, 9}, 93), R({2, 11, 13, 2}, 94, -1.2, 1.2)}, 1e-4);
    ExpectGrad([ac](const Inputs& v) { return GridSample(v[0], v[1], ac); },
               {R({1, 2, 4, 5}, 97), R({1, 3, 4, 2}, 98, -1.1, 1.1)}, 1e-5);
    ExpectGrad([ac](const Inputs& v) { return GridSample(v[0], v[1], ac); },
               {R({2, 5, 3, 4}, 91), R({2, 3, 2, 2}, 92, -1.1, 1.1)}, 1e-5);
  }
}

// One channel, few planes and a local grid (each pixel's own position +-1.5 px, as LaC's
// refinement samples): the sliced scatter then only zeroes and sums each slice's band of rows,
// and the grid gradient is computed in the same pass. Finite differences check both; a NaN or
// infinite grid point contributes nothing, exactly like a point far outside.
Tensor LocalGrid(int64_t n, int64_t oh, int64_t ow, int64_t h, int64_t w, uint64_t seed) {
  Rng rng(seed);
  Tensor grid = Tensor::Empty({n, oh, ow, 2}, DType::kF64);
  double* p = grid.data<double>();
  for (int64_t b = 0; b < n; ++b)
    for (int64_t y = 0; y < oh; ++y)
      for (int64_t x = 0; x < ow; ++x) {
        const double sx = static_cast<double>(x) * (w - 1) / (ow - 1) + rng.Uniform(-1.5, 1.5);
        const double sy = static_cast<double>(y) * (h - 1) / (oh - 1) + rng.Uniform(-1.5, 1.5);
        *p++ = sx / (w - 1) * 2 - 1;
        *p++ = sy / (h - 1) * 2 - 1;
      }
  return grid;
}

TEST(OpsFast, GridSampleBandedScatterAndFusedGridGradient) {
  for (bool ac : {false, true}) {
    ExpectGrad([ac](const Inputs& v) { return GridSample(v[0], v[1], ac); },
               {R({1, 1, 9, 7}, 140), LocalGrid(1, 12, 14, 9, 7, 141)}, 1e-5);
    ExpectGrad([ac](const Inputs& v) { return GridSample(v[0], v[1], ac); },
               {R({2, 1, 11, 5}, 142), LocalGrid(2, 23, 4, 11, 5, 143)}, 1e-5);
    // float32 grid coordinates carry ~1e-6 px of rounding at this size, which the grid gradient
    // (scaled by (size - 1) / 2) shows at the 1e-4 level: a looser bound than the small cases.
    ExpectFastPathsAgree([ac](const Inputs& v) { return GridSample(v[0], v[1], ac); },
                         {R({1, 1, 64, 48}, 144), LocalGrid(1, 64, 96, 64, 48, 145)}, 1e-3);
  }
  Tensor x = R({1, 1, 9, 7}, 146, -1, 1, DType::kF32);
  Tensor grid = LocalGrid(1, 12, 14, 9, 7, 147).To(DType::kF32);
  Tensor far = grid.Clone();
  const float specials[] = {std::nanf(""), INFINITY, -INFINITY};
  for (int i = 0; i < 3; ++i) {
    grid.data<float>()[2 * (i * 50 + 7) + 1] = specials[i];
    far.data<float>()[2 * (i * 50 + 7) + 1] = 100.0f;
  }
  std::vector<std::vector<double>> grads;
  for (const Tensor& gr : {grid, far}) {
    Tensor leaf = x.Detach().set_requires_grad(true);
    Tensor g_leaf = gr.Detach().set_requires_grad(true);
    Dot(GridSample(leaf, g_leaf, false), R({1, 1, 12, 14}, 148, -1, 1, DType::kF32)).Backward();
    grads.push_back(leaf.grad().ToDoubleVector());
  }
  EXPECT_EQ(grads[0], grads[1]);
}

// Batch norm's channel loops (AVX2 float32 with double sums, streamed when large) against the
// float64 path, 1 vs 2 threads, on odd spatial sizes, N > 1 and an output above the streaming
// threshold; and the shifted moments keep the variance of values far from zero.
TEST(OpsFast, BatchNormFastPathsAgree) {
  for (bool training : {true, false}) {
    Tensor rm = Tensor::FromVector(std::vector<double>{0.1, -0.2, 0.3}, {3});
    Tensor rv = Tensor::FromVector(std::vector<double>{0.5, 1.5, 0.9}, {3});
    const Op op = [&, training](const Inputs& v) {
      Tensor m = rm.To(v[0].dtype()).Clone(), var = rv.To(v[0].dtype()).Clone();  // fresh each pass
      return BatchNorm(v[0], v[1], v[2], m, var, training, 0.1, 1e-5);
    };
    ExpectFastPathsAgree(op, {R({2, 3, 5, 7, 9}, 90), R({3}, 91, 0.5, 1.5), R({3}, 92)}, 1e-4);
    ExpectFastPathsAgree(op, {R({2, 3, 1, 181, 977}, 93), R({3}, 94, 0.5, 1.5), R({3}, 95)}, 1e-4);
  }
  // Values around 1000 with spread 0.01: a naive E[x^2] - E[x]^2 in float would lose every digit,
  // and x - mean with the mean rounded to float would be off by ~0.5% of the spread.
  Tensor x = R({1, 2, 7, 1001}, 96, 999.99, 1000.01, DType::kF32);
  const std::vector<double> xv = x.ToDoubleVector();
  Tensor y = BatchNorm(x, Tensor(), Tensor(), Tensor(), Tensor(), true, 0.1, 0.0);
  for (int c = 0; c < 2; ++c) {
    double sum = 0, sq = 0;
    for (int i = 0; i < 7007; ++i) sum += xv[c * 7007 + i];
    const double mean = sum / 7007;
    for (int i = 0; i < 7007; ++i) sq += (xv[c * 7007 + i] - mean) * (xv[c * 7007 + i] - mean);
    const double invstd = 1.0 / std::sqrt(sq / 7007);
    for (int i : {0, 1234, 7006}) {
      EXPECT_NEAR(y.Get(c * 7007 + i), (xv[c * 7007 + i] - mean) * invstd, 1e-4) << c << " " << i;
    }
  }
}

// The fused losses: float32 (AVX2 exp, blocks of pixels, streamed gradient above 4 MiB) against
// float64, 1 vs 2 threads, with ground truth outside [0, D) and masked pixels; a float64 mask
// on a float32 loss.
TEST(OpsFast, FusedLossesAgree) {
  for (const Shape& shape : {Shape{2, 7, 5, 9}, Shape{1, 33, 181, 181}}) {
    const Shape pixels{shape[0], shape[2], shape[3]};
    Tensor gt = R(pixels, 110, -5, static_cast<double>(shape[1]) + 5);
    Tensor mask = R(pixels, 111, 0, 1);
    for (int64_t i = 0; i < mask.numel(); ++i) mask.data<double>()[i] = mask.data<double>()[i] < 0.3 ? 0.0 : 1.0;
    ExpectFastPathsAgree(
        [&](const Inputs& v) { return LaplacianCrossEntropy(v[0], gt.To(v[0].dtype()), mask, 2.0); },
        {R(shape, 112, -6, 0)}, 1e-4);
  }
  Tensor target = R({3, 1001}, 113, -3, 3);
  Tensor mask = R({3, 1001}, 114, 0, 1);  // float64 mask for both dtypes
  ExpectFastPathsAgree([&](const Inputs& v) { return MaskedSmoothL1(v[0], target.To(v[0].dtype()), mask); },
                       {R({3, 1001}, 115, -3, 3)});
}

// Channel L2 normalisation in pixel blocks: float32 vs float64 and 1 vs 2 threads over several
// blocks with a partial last one, N > 1, and all-zero pixels (the clamped, linear branch).
TEST(OpsFast, L2NormalizeBlocksAgree) {
  Tensor x = R({2, 5, 3, 301}, 120);
  for (int64_t c = 0; c < 5; ++c)
    for (int64_t p : {0, 257, 902}) x.data<double>()[(1 * 5 + c) * 903 + p] = 0.0;
  ExpectFastPathsAgree([](const Inputs& v) { return L2NormalizeChannels(v[0]); }, {x});
  // Half the pixels far below eps (clamped), half far above: no finite difference crosses the kink.
  Tensor mixed = R({1, 3, 2, 300}, 121);
  for (int64_t c = 0; c < 3; ++c)
    for (int64_t p = 0; p < 300; ++p) mixed.data<double>()[c * 600 + p] *= 1e-4;
  ExpectGrad([](const Inputs& v) { return L2NormalizeChannels(v[0], 1e-3); }, {mixed});
}

}  // namespace
}  // namespace stereo::nn
