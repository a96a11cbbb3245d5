// Gemm vs a naive triple loop: all transpose combinations, odd sizes, padded leading dimensions,
// alpha/beta, and row counts spanning several parallel row blocks.
#include <cmath>
#include <cstring>
#include <limits>
#include <random>
#include <vector>

#include <gtest/gtest.h>

#include "stereo/base/error.h"
#include "stereo/base/parallel.h"
#include "stereo/nn/kernels.h"

namespace stereo::nn::kernels {
namespace {

template <typename T>
std::vector<T> Random(size_t size, uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> uniform(-1.0, 1.0);
  std::vector<T> v(size);
  for (T& e : v) e = T(uniform(rng));
  return v;
}

struct Case {
  bool trans_a, trans_b;
  int m, n, k;
  double alpha, beta;
};

// Runs one case with leading dimensions padded by 3 and compares with the naive loop in double.
// Tolerance: 1e-12 (double) / 1e-5 (float) times k, on values of magnitude <= k.
template <typename T>
void CheckCase(const Case& c) {
  const int a_rows = c.trans_a ? c.k : c.m, a_cols = c.trans_a ? c.m : c.k;
  const int b_rows = c.trans_b ? c.n : c.k, b_cols = c.trans_b ? c.k : c.n;
  const int lda = a_cols + 3, ldb = b_cols + 3, ldc = c.n + 3;
  const auto a = Random<T>(size_t(a_rows) * lda, 1);
  const auto b = Random<T>(size_t(b_rows) * ldb, 2);
  auto cm = Random<T>(size_t(c.m) * ldc, 3);
  if (c.beta == 0.0) {
    for (T& e : cm) e = std::numeric_limits<T>::quiet_NaN();  // beta = 0 must not read C
  }
  std::vector<double> expected(size_t(c.m) * ldc);
  for (int i = 0; i < c.m; ++i) {
    for (int j = 0; j < c.n; ++j) {
      double sum = 0.0;
      for (int p = 0; p < c.k; ++p) {
        const double av = c.trans_a ? a[size_t(p) * lda + i] : a[size_t(i) * lda + p];
        const double bv = c.trans_b ? b[size_t(j) * ldb + p] : b[size_t(p) * ldb + j];
        sum += av * bv;
      }
      const double old = c.beta == 0.0 ? 0.0 : double(cm[size_t(i) * ldc + j]);
      expected[size_t(i) * ldc + j] = c.alpha * sum + c.beta * old;
    }
  }
  const std::vector<T> padding_before(cm);
  Gemm<T>(c.trans_a, c.trans_b, c.m, c.n, c.k, T(c.alpha), a.data(), lda, b.data(), ldb, T(c.beta), cm.data(),
          ldc);
  const double tol = (std::is_same_v<T, double> ? 1e-12 : 1e-5) * std::max(1, c.k);
  double max_error = 0.0, max_abs = 0.0;
  for (int i = 0; i < c.m; ++i) {
    for (int j = 0; j < ldc; ++j) {
      const size_t idx = size_t(i) * ldc + j;
      if (j >= c.n) {  // padding columns of C are untouched
        if (c.beta != 0.0) {
          ASSERT_EQ(cm[idx], padding_before[idx]);
        }
        continue;
      }
      max_abs = std::max(max_abs, std::abs(expected[idx]));
      const double err = std::abs(double(cm[idx]) - expected[idx]);
      max_error = std::isfinite(err) ? std::max(max_error, err) : std::numeric_limits<double>::infinity();
    }
  }
  EXPECT_GT(max_abs, 0.1);
  EXPECT_LE(max_error, tol) << "trans_a=" << c.trans_a << " trans_b=" << c.trans_b << " m=" << c.m
                            << " n=" << c.n << " k=" << c.k << " alpha=" << c.alpha << " beta=" << c.beta;
}

std::vector<Case> Cases() {
  std::vector<Case> cases;
  for (int ta = 0; ta < 2; ++ta) {
    for (int tb = 0; tb < 2; ++tb) {
      cases.push_back({bool(ta), bool(tb), 37, 29, 53, 1.0, 0.0});
      cases.push_back({bool(ta), bool(tb), 37, 29, 53, 0.7, 0.3});
      cases.push_back({bool(ta), bool(tb), 211, 67, 131, -1.3, 1.0});  // several row blocks
      cases.push_back({bool(ta), bool(tb), 1, 5, 3, 2.0, -0.5});
      cases.push_back({bool(ta), bool(tb), 7, 1, 97, 1.0, 0.0});
    }
  }
  return cases;
}

TEST(Gemm, FloatMatchesNaiveLoop) {
  for (const Case& c : Cases()) CheckCase<float>(c);
}

TEST(Gemm, DoubleMatchesNaiveLoop) {
  for (const Case& c : Cases()) CheckCase<double>(c);
}

TEST(Gemm, KZeroScalesC) {
  std::vector<double> c = {1.0, 2.0, 3.0, 4.0};
  Gemm<double>(false, false, 2, 2, 0, 1.0, nullptr, 1, nullptr, 2, 0.5, c.data(), 2);
  EXPECT_EQ(c, (std::vector<double>{0.5, 1.0, 1.5, 2.0}));
}

TEST(Gemm, OneAndTwoThreadsBitIdentical) {
  const int m = 301, n = 77, k = 259;
  const auto a = Random<float>(size_t(m) * k, 5), b = Random<float>(size_t(k) * n, 6);
  std::vector<float> c1(size_t(m) * n), c2(size_t(m) * n);
  SetNumThreads(1);
  Gemm<float>(false, false, m, n, k, 1.0f, a.data(), k, b.data(), n, 0.0f, c1.data(), n);
  SetNumThreads(2);
  Gemm<float>(false, false, m, n, k, 1.0f, a.data(), k, b.data(), n, 0.0f, c2.data(), n);
  SetNumThreads(0);
  EXPECT_EQ(std::memcmp(c1.data(), c2.data(), c1.size() * sizeof(float)), 0);
}

TEST(Gemm, BadArgumentsThrow) {
  std::vector<float> buf(64);
  EXPECT_THROW(Gemm<float>(false, false, -1, 2, 2, 1.0f, buf.data(), 2, buf.data(), 2, 0.0f, buf.data(), 2),
               InvalidArgument);
  EXPECT_THROW(Gemm<float>(false, false, 2, 4, 3, 1.0f, buf.data(), 2, buf.data(), 4, 0.0f, buf.data(), 4),
               InvalidArgument);  // lda 2 < k 3
}

}  // namespace
}  // namespace stereo::nn::kernels
