// Single-threaded row-major GEMM on Eigen maps: the building block of every convolution kernel.
// Parallelism is added by the callers (stereo::ParallelFor over fixed blocks), never by Eigen:
// this library is compiled with EIGEN_DONT_PARALLELIZE.
#pragma once

#include "stereo/base/simd_kernel.h"

STEREO_IGNORE_GCC105593_BEGIN

#include <Eigen/Core>

namespace stereo::nn::kernels::internal {

template <typename T>
using RowMajorMatrix = Eigen::Matrix<T, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
template <typename T>
using ConstRowMap = Eigen::Map<const RowMajorMatrix<T>, 0, Eigen::OuterStride<>>;
template <typename T>
using RowMap = Eigen::Map<RowMajorMatrix<T>, 0, Eigen::OuterStride<>>;

// C (m x n, row stride ldc) = op(A) * op(B), or += when accumulate. A is m x k (k x m if trans_a)
// with row stride lda, B is k x n (n x k if trans_b) with row stride ldb.
template <typename T>
void GemmSerial(bool trans_a, bool trans_b, int m, int n, int k, const T* a, int lda, const T* b, int ldb,
                bool accumulate, T* c, int ldc) {
  if (m <= 0 || n <= 0) return;
  RowMap<T> cm(c, m, n, Eigen::OuterStride<>(ldc));
  if (k <= 0) {
    if (!accumulate) cm.setZero();
    return;
  }
  const ConstRowMap<T> am(a, trans_a ? k : m, trans_a ? m : k, Eigen::OuterStride<>(lda));
  const ConstRowMap<T> bm(b, trans_b ? n : k, trans_b ? k : n, Eigen::OuterStride<>(ldb));
  // Each branch is one Eigen product expression type; accumulate selects = or +=.
  auto run = [&](const auto& lhs, const auto& rhs) {
    if (accumulate) {
      cm.noalias() += lhs * rhs;
    } else {
      cm.noalias() = lhs * rhs;
    }
  };
  if (!trans_a && !trans_b) {
    run(am, bm);
  } else if (!trans_a && trans_b) {
    run(am, bm.transpose());
  } else if (trans_a && !trans_b) {
    run(am.transpose(), bm);
  } else {
    run(am.transpose(), bm.transpose());
  }
}

}  // namespace stereo::nn::kernels::internal

STEREO_IGNORE_GCC105593_END
