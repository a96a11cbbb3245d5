// Single-precision GEMM with an AVX2+FMA 4x24 register-blocked micro-kernel (and an AVX-512 8x48
// one where the CPU has it), for the float
// convolution forward pass (Y = W * im2col): A (the weights) is packed once per call, B (the
// im2col tile) is read in place, so the tile is never copied a second time. Layouts:
//   packed A: ceil(m/4) panels, each k x 4 (the 4 rows of a panel interleaved per k), zero-padded
//   B: row-major k x n with row stride ldb
// C is row-major with row stride ldc; only the m x n valid part is written. Measured on this
// machine (1 core): ~44 GFLOP/s vs ~38 for Eigen's GEMM on the conv shapes (m=32, k=864).
#pragma once

#include <cstdint>

namespace stereo::nn::kernels::internal {

constexpr int kSgemmMr = 4;   // rows of C per micro-kernel call (output channels)
constexpr int kSgemmNr = 24;  // columns of C per micro-kernel call (pixels): 3 AVX registers
constexpr int kSgemmKc = 160;  // deepest k block (a longer k runs in equal blocks of at most this)

// True when the AVX2 + FMA kernels may run: ActiveSimd() (stereo/base/simd.h: the CPU, capped by
// STEREO_SIMD, read once) is avx2 or wider. Throws InvalidArgument for an invalid STEREO_SIMD.
bool HasAvx2Fma();
// True when the GEMMs run an AVX-512 8x48 micro-kernel (4x64 for the last 49-64 columns, edge
// blocks masked) instead: ActiveSimd() is avx512. Same results bit for bit.
bool UseAvx512Sgemm();

// Packs op(A) (m x k; A row-major with row stride lda, transposed if trans) into `packed`, which
// must hold PackedASize(m, k) floats.
inline int64_t PackedASize(int m, int k) { return int64_t((m + kSgemmMr - 1) / kSgemmMr) * kSgemmMr * k; }
void PackA(int m, int k, const float* a, int64_t lda, bool trans, float* packed);

// C (+)= A * B with A packed and B row-major (k x n, row stride ldb) read in place (only its
// k x n part is read).
void SgemmRowMajorB(int m, int n, int k, const float* a_packed, const float* b, int64_t ldb, bool accumulate,
                    float* c, int64_t ldc);

// Same with row p of B starting at b + row_offsets[p] (columns contiguous from there): the taps of
// a stride-1 convolution read straight from a zero-padded input, with no im2col copy.
void SgemmOffsetB(int m, int n, int k, const float* a_packed, const float* b, const int64_t* row_offsets,
                  bool accumulate, float* c, int64_t ldc);

// What SgemmOffsetBStore applies to each element of row i of C as it stores it: v = fma(scale[i], v,
// shift[i]) when scale is non-null (shift then too), v = v + shift[i] (the same bits as with a
// scale of 1) when only shift is, then max(0, v) when relu.
struct StoreEpilogue {
  const float* scale = nullptr;
  const float* shift = nullptr;
  bool relu = false;
};

// SgemmOffsetB (not accumulating) with the epilogue applied in the registers before the store, so
// C can be the final output (a conv writing its rows straight into y). Only where UseAvx512Sgemm().
void SgemmOffsetBStore(int m, int n, int k, const float* a_packed, const float* b, const int64_t* row_offsets,
                       const StoreEpilogue& epilogue, float* c, int64_t ldc);

}  // namespace stereo::nn::kernels::internal
