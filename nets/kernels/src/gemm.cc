// Public GEMM: row blocks of C in parallel, each a serial Eigen product.
#include <string>

#include "gemm_serial.h"
#include "stereo/base/error.h"
#include "stereo/base/parallel.h"
#include "stereo/nn/kernels.h"

namespace stereo::nn::kernels {
namespace {

// Rows of C per parallel chunk. Fixed, so results never depend on the thread count.
constexpr int kGemmRowBlock = 96;

void CheckLeadingDim(const char* name, int ld, int row_length) {
  if (ld < row_length || ld < 1) {
    throw InvalidArgument(std::string("Gemm: ") + name + "=" + std::to_string(ld) + " is smaller than a row (" +
                          std::to_string(row_length) + " elements)");
  }
}

}  // namespace

template <typename T>
void Gemm(bool trans_a, bool trans_b, int m, int n, int k, T alpha, const T* a, int lda, const T* b, int ldb,
          T beta, T* c, int ldc) {
  if (m < 0 || n < 0 || k < 0) {
    throw InvalidArgument("Gemm: sizes m=" + std::to_string(m) + " n=" + std::to_string(n) +
                          " k=" + std::to_string(k) + " must be >= 0");
  }
  if (m == 0 || n == 0) return;
  CheckLeadingDim("ldc", ldc, n);
  if (k > 0) {
    CheckLeadingDim("lda", lda, trans_a ? m : k);
    CheckLeadingDim("ldb", ldb, trans_b ? k : n);
  }
  ParallelFor(0, m, kGemmRowBlock, [&](int row_begin, int row_end) {
    const int rows = row_end - row_begin;
    internal::RowMap<T> cm(c + size_t(row_begin) * ldc, rows, n, Eigen::OuterStride<>(ldc));
    if (beta == T(0)) {
      cm.setZero();
    } else if (beta != T(1)) {
      cm *= beta;
    }
    if (k == 0 || alpha == T(0)) return;
    // Rows [row_begin, row_end) of op(A): a row block of A, or a column block of A^T.
    const T* a_block = trans_a ? a + row_begin : a + size_t(row_begin) * lda;
    if (alpha == T(1)) {
      internal::GemmSerial(trans_a, trans_b, rows, n, k, a_block, lda, b, ldb, true, cm.data(), ldc);
      return;
    }
    const internal::ConstRowMap<T> am(a_block, trans_a ? k : rows, trans_a ? rows : k, Eigen::OuterStride<>(lda));
    const internal::ConstRowMap<T> bm(b, trans_b ? n : k, trans_b ? k : n, Eigen::OuterStride<>(ldb));
    if (!trans_a && !trans_b) {
      cm.noalias() += alpha * am * bm;
    } else if (!trans_a) {
      cm.noalias() += alpha * am * bm.transpose();
    } else if (!trans_b) {
      cm.noalias() += alpha * am.transpose() * bm;
    } else {
      cm.noalias() += alpha * am.transpose() * bm.transpose();
    }
  });
}

template void Gemm<float>(bool, bool, int, int, int, float, const float*, int, const float*, int, float, float*,
                          int);
template void Gemm<double>(bool, bool, int, int, int, double, const double*, int, const double*, int, double,
                           double*, int);

}  // namespace stereo::nn::kernels
