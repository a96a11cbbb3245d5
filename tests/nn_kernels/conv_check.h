// Shared by the conv kernel suites (conv_test.cc, conv_sweep_test.cc): each kernel pass of one
// shape against the naive double references of reference.h, and the shape builders.
//
// Tolerances: max |fast - ref| <= tol * max(1, max |ref|), tol = 1e-12 for double and 2e-5 for
// float (inputs uniform in [-1, 1], at most a few hundred terms per output).
#pragma once

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>
#include <type_traits>
#include <utility>
#include <vector>

#include <gtest/gtest.h>

#include "reference.h"
#include "stereo/nn/kernels.h"

namespace stereo::nn::kernels::conv_check {

using testing::RandomVector;
using testing::ToFloat;

template <typename T>
double Tolerance() {
  return std::is_same_v<T, double> ? 1e-12 : 2e-5;
}

template <typename T>
void ExpectClose(const std::vector<T>& fast, const std::vector<double>& ref, const std::string& what) {
  ASSERT_EQ(fast.size(), ref.size()) << what;
  double scale = 0.0, max_error = 0.0;
  for (size_t i = 0; i < ref.size(); ++i) {
    scale = std::max(scale, std::abs(ref[i]));
    max_error = std::max(max_error, std::abs(double(fast[i]) - ref[i]));
    if (!std::isfinite(double(fast[i]))) max_error = std::numeric_limits<double>::infinity();
  }
  EXPECT_GT(scale, 0.1) << what << ": reference is (nearly) zero, the test would prove nothing";
  EXPECT_LE(max_error, Tolerance<T>() * std::max(1.0, scale)) << what << " (max |ref| = " << scale << ")";
}

template <typename T>
std::vector<T> Cast(const std::vector<double>& v) {
  return std::vector<T>(v.begin(), v.end());
}

// Runs forward / backward-data / backward-weight of one conv3d shape in precision T.
template <typename T>
void CheckConv3d(const Conv3dShape& s, const std::string& name) {
  const auto x = RandomVector(s.InputSize(), 1);
  const auto w = RandomVector(s.WeightSize(), 2);
  const auto b = RandomVector(size_t(s.k), 3);
  const auto dy = RandomVector(s.OutputSize(), 4);
  const auto xt = Cast<T>(x), wt = Cast<T>(w), bt = Cast<T>(b), dyt = Cast<T>(dy);
  // Outputs start as NaN: the kernels must overwrite every element.
  std::vector<T> y(s.OutputSize(), std::numeric_limits<T>::quiet_NaN());
  Conv3dForward(s, xt.data(), wt.data(), bt.data(), y.data());
  ExpectClose(y, testing::RefConvForward(s, x, w, &b), name + " forward");
  std::vector<T> dx(s.InputSize(), std::numeric_limits<T>::quiet_NaN());
  Conv3dBackwardData(s, dyt.data(), wt.data(), dx.data());
  ExpectClose(dx, testing::RefConvBackwardData(s, dy, w), name + " backward data");
  std::vector<T> dw(s.WeightSize(), std::numeric_limits<T>::quiet_NaN()), db(size_t(s.k));
  Conv3dBackwardWeight(s, dyt.data(), xt.data(), dw.data(), db.data());
  ExpectClose(dw, testing::RefConvBackwardWeight(s, dy, x), name + " backward weight");
  const size_t pixels = s.OutputSize() / (size_t(s.n) * s.k);
  std::vector<double> db_ref(size_t(s.k), 0.0);
  for (size_t i = 0; i < dy.size(); ++i) db_ref[(i / pixels) % s.k] += dy[i];
  ExpectClose(db, db_ref, name + " backward bias");
}

inline Conv3dShape Shape3d(int n, int c, int d, int h, int w, int k, int t, int r, int s) {
  Conv3dShape shape;
  shape.n = n;
  shape.c = c;
  shape.d = d;
  shape.h = h;
  shape.w = w;
  shape.k = k;
  shape.t = t;
  shape.r = r;
  shape.s = s;
  return shape;
}

template <typename T>
void CheckConv2d(const Conv2dShape& s, const std::string& name) {
  // The reference is the 3-D one on an explicitly written depth-1 shape.
  Conv3dShape s3 = Shape3d(s.n, s.c, 1, s.h, s.w, s.k, 1, s.r, s.s);
  s3.stride_h = s.stride_h, s3.stride_w = s.stride_w, s3.pad_h = s.pad_h, s3.pad_w = s.pad_w;
  s3.dilation_h = s.dilation_h, s3.dilation_w = s.dilation_w, s3.groups = s.groups;
  ASSERT_EQ(s.OutputSize(), s3.OutputSize()) << name;
  const auto x = RandomVector(s.InputSize(), 11);
  const auto w = RandomVector(s.WeightSize(), 12);
  const auto b = RandomVector(size_t(s.k), 13);
  const auto dy = RandomVector(s.OutputSize(), 14);
  const auto xt = Cast<T>(x), wt = Cast<T>(w), bt = Cast<T>(b), dyt = Cast<T>(dy);
  std::vector<T> y(s.OutputSize(), std::numeric_limits<T>::quiet_NaN());
  Conv2dForward(s, xt.data(), wt.data(), bt.data(), y.data());
  ExpectClose(y, testing::RefConvForward(s3, x, w, &b), name + " forward");
  std::vector<T> dx(s.InputSize(), std::numeric_limits<T>::quiet_NaN());
  Conv2dBackwardData(s, dyt.data(), wt.data(), dx.data());
  ExpectClose(dx, testing::RefConvBackwardData(s3, dy, w), name + " backward data");
  std::vector<T> dw(s.WeightSize(), std::numeric_limits<T>::quiet_NaN());
  Conv2dBackwardWeight(s, dyt.data(), xt.data(), dw.data(), static_cast<T*>(nullptr));
  ExpectClose(dw, testing::RefConvBackwardWeight(s3, dy, x), name + " backward weight");
}

inline Conv2dShape Shape2d(int n, int c, int h, int w, int k, int r, int s) {
  Conv2dShape shape;
  shape.n = n;
  shape.c = c;
  shape.h = h;
  shape.w = w;
  shape.k = k;
  shape.r = r;
  shape.s = s;
  return shape;
}

// First-conv-like layers whose items (3-4 output rows, rows >= 93 wide) the AVX-512 path computes
// over a ring of slab rows (SlabItem::BeginRing), the last short item over a whole slab: stride 2
// with padding 1, stride (1, 2) (a ring of 4 rows, one height residue) and dilation 2 (span 5).
inline std::vector<std::pair<std::string, Conv2dShape>> RingCases() {
  std::vector<std::pair<std::string, Conv2dShape>> cases;
  Conv2dShape s = Shape2d(1, 3, 97, 189, 13, 3, 3);
  s.stride_h = s.stride_w = 2;
  s.pad_h = s.pad_w = 1;
  cases.push_back({"ring 3x3 s2 p1 97x189", s});
  s = Shape2d(1, 3, 61, 201, 7, 3, 3);
  s.stride_h = 1, s.stride_w = 2;
  s.pad_h = s.pad_w = 1;
  cases.push_back({"ring 3x3 s(1,2) p1 61x201", s});
  s = Shape2d(1, 2, 95, 193, 5, 3, 3);
  s.stride_h = s.stride_w = 2;
  s.pad_h = s.pad_w = 2;
  s.dilation_h = s.dilation_w = 2;
  cases.push_back({"ring 3x3 s2 p2 d2 95x193", s});
  // The ring's rows are split up to four channels in lockstep (4 + 1 of five channels, two alone),
  // from an odd first column (odd padding) or an even one (none).
  const auto stride2 = [](int c, int h, int w, int k, int pad) {
    Conv2dShape t = Shape2d(1, c, h, w, k, 3, 3);
    t.stride_h = t.stride_w = 2;
    t.pad_h = t.pad_w = pad;
    return t;
  };
  cases.push_back({"ring 3x3 s2 p1 5 channels 97x125", stride2(5, 97, 125, 9, 1)});
  cases.push_back({"ring 3x3 s2 p1 2 channels 67x155", stride2(2, 67, 155, 3, 1)});
  cases.push_back({"ring 3x3 s2 p0 97x191", stride2(3, 97, 191, 5, 0)});
  return cases;
}

template <typename T>
void CheckTransposed(const ConvTranspose3dShape& s, const std::string& name) {
  const auto x = RandomVector(s.InputSize(), 21);
  const auto w = RandomVector(s.WeightSize(), 22);
  const auto b = RandomVector(size_t(s.k), 23);
  const auto dy = RandomVector(s.OutputSize(), 24);
  const auto xt = Cast<T>(x), wt = Cast<T>(w), bt = Cast<T>(b), dyt = Cast<T>(dy);
  std::vector<double> y_ref(s.OutputSize(), 0.0), dx_ref(s.InputSize(), 0.0), dw_ref(s.WeightSize(), 0.0);
  testing::ForEachTransposedTerm(s, [&](size_t xi, size_t wi, size_t yi) {
    y_ref[yi] += x[xi] * w[wi];
    dx_ref[xi] += dy[yi] * w[wi];
    dw_ref[wi] += x[xi] * dy[yi];
  });
  const size_t pixels = s.OutputSize() / (size_t(s.n) * s.k);
  std::vector<double> db_ref(size_t(s.k), 0.0);
  for (size_t i = 0; i < y_ref.size(); ++i) {
    y_ref[i] += b[(i / pixels) % s.k];
    db_ref[(i / pixels) % s.k] += dy[i];
  }
  std::vector<T> y(s.OutputSize(), std::numeric_limits<T>::quiet_NaN());
  ConvTranspose3dForward(s, xt.data(), wt.data(), bt.data(), y.data());
  ExpectClose(y, y_ref, name + " forward");
  std::vector<T> dx(s.InputSize(), std::numeric_limits<T>::quiet_NaN());
  ConvTranspose3dBackwardData(s, dyt.data(), wt.data(), dx.data());
  ExpectClose(dx, dx_ref, name + " backward data");
  std::vector<T> dw(s.WeightSize(), std::numeric_limits<T>::quiet_NaN()), db(size_t(s.k));
  ConvTranspose3dBackwardWeight(s, dyt.data(), xt.data(), dw.data(), db.data());
  ExpectClose(dw, dw_ref, name + " backward weight");
  ExpectClose(db, db_ref, name + " backward bias");
}

inline ConvTranspose3dShape ShapeT(int n, int c, int d, int h, int w, int k, int kernel) {
  ConvTranspose3dShape s;
  s.n = n;
  s.c = c;
  s.d = d;
  s.h = h;
  s.w = w;
  s.k = k;
  s.t = s.r = s.s = kernel;
  return s;
}

}  // namespace stereo::nn::kernels::conv_check
