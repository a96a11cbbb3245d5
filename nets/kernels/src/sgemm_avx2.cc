#include "sgemm_avx2.h"

#include "stereo/nn/kernels.h"

#include <immintrin.h>

#include <algorithm>
#include <cassert>
#include <cstring>

#include "stereo/base/simd.h"
#include "stereo/base/simd_kernel.h"

STEREO_IGNORE_GCC105593_BEGIN

namespace stereo::nn::kernels::internal {
namespace {

// Depth of one k block: a 24-wide B micro-panel of kKc rows (24 KB) stays in L1 while every row
// panel of A streams past it.
constexpr int kKc = kSgemmKc;

// Where row p of a B block starts: a fixed stride (a row-major matrix) or a per-row offset table
// (the taps of a stride-1 convolution over a padded input: no im2col at all).
struct StridedRows {
  const float* b;
  int64_t ld;
  const float* Row(int p) const { return b + p * ld; }
};
struct OffsetRows {
  const float* b;
  const int64_t* offsets;
  const float* Row(int p) const { return b + offsets[p]; }
};

// C[0..MR) x [0..24) (+)= A panel (kc x 4) * B panel (kc x 24). 12 accumulators + 3 B registers
// + 1 broadcast = 16 ymm registers. Rows >= MR are not touched.
template <int MR, typename Rows>
__attribute__((target("avx2,fma"), always_inline)) inline void MicroKernel(int kc, const float* a, Rows rows,
                                                                           bool accumulate, float* c,
                                                                           int64_t ldc) {
  __m256 acc[MR][3];
#pragma GCC unroll 4
  for (int i = 0; i < MR; ++i) {
    acc[i][0] = _mm256_setzero_ps();
    acc[i][1] = _mm256_setzero_ps();
    acc[i][2] = _mm256_setzero_ps();
  }
  for (int p = 0; p < kc; ++p) {
    const float* b = rows.Row(p);
    const __m256 b0 = _mm256_loadu_ps(b);
    const __m256 b1 = _mm256_loadu_ps(b + 8);
    const __m256 b2 = _mm256_loadu_ps(b + 16);
#pragma GCC unroll 4
    for (int i = 0; i < MR; ++i) {
      const __m256 ai = _mm256_broadcast_ss(a + i);
      acc[i][0] = _mm256_fmadd_ps(ai, b0, acc[i][0]);
      acc[i][1] = _mm256_fmadd_ps(ai, b1, acc[i][1]);
      acc[i][2] = _mm256_fmadd_ps(ai, b2, acc[i][2]);
    }
    a += kSgemmMr;
  }
#pragma GCC unroll 4
  for (int i = 0; i < MR; ++i) {
    float* row = c + i * ldc;
    if (accumulate) {
      acc[i][0] = _mm256_add_ps(acc[i][0], _mm256_loadu_ps(row));
      acc[i][1] = _mm256_add_ps(acc[i][1], _mm256_loadu_ps(row + 8));
      acc[i][2] = _mm256_add_ps(acc[i][2], _mm256_loadu_ps(row + 16));
    }
    _mm256_storeu_ps(row, acc[i][0]);
    _mm256_storeu_ps(row + 8, acc[i][1]);
    _mm256_storeu_ps(row + 16, acc[i][2]);
  }
}

// One 4x24 block, possibly at the right/bottom edge (rows < 4 or cols < 24): edges go through a
// small buffer so that C outside the valid block is never read or written.
template <typename Rows>
__attribute__((target("avx2,fma"))) void Block(int rows, int cols, int kc, const float* a, Rows b_rows,
                                               bool accumulate, float* c, int64_t ldc) {
  if (cols == kSgemmNr) {
    switch (rows) {
      case 4: MicroKernel<4>(kc, a, b_rows, accumulate, c, ldc); return;
      case 3: MicroKernel<3>(kc, a, b_rows, accumulate, c, ldc); return;
      case 2: MicroKernel<2>(kc, a, b_rows, accumulate, c, ldc); return;
      default: MicroKernel<1>(kc, a, b_rows, accumulate, c, ldc); return;
    }
  }
  // Edge block: copy the valid columns of B into a zero-padded panel (never read past column n)
  // and compute into a small C buffer (never touch C outside the block).
  alignas(32) float b_panel[kKc * kSgemmNr];
  for (int p = 0; p < kc; ++p) {
    const float* b = b_rows.Row(p);
    for (int j = 0; j < kSgemmNr; ++j) b_panel[p * kSgemmNr + j] = j < cols ? b[j] : 0.0f;
  }
  alignas(32) float tmp[kSgemmMr * kSgemmNr];
  for (int i = 0; i < rows; ++i) {
    for (int j = 0; j < cols; ++j) tmp[i * kSgemmNr + j] = accumulate ? c[i * ldc + j] : 0.0f;
  }
  MicroKernel<4>(kc, a, StridedRows{b_panel, kSgemmNr}, true, tmp, kSgemmNr);
  for (int i = 0; i < rows; ++i) {
    for (int j = 0; j < cols; ++j) c[i * ldc + j] = tmp[i * kSgemmNr + j];
  }
}

// --- AVX-512 ---------------------------------------------------------------------------------
// On CPUs with full-width AVX-512 FMA (e.g. Zen 5) 16-lane FMAs double the 8-lane peak. The
// 8x48 micro-kernel computes every element of C exactly as the 4x24 one does (the same FMAs over
// p in the same order, then the one add of C when accumulating), so which kernel runs never
// changes a result. Rows 0-3 and 4-7 come from two consecutive packed A panels; edge blocks
// (fewer than 48 columns) are masked instead of copied.
constexpr int kNr512 = 48;

// 16 columns at p, the lanes outside `mask` zero (loaded) or untouched (stored); kFull: every
// lane, as plain loads and stores (a block with no padding columns skips the masked forms).
template <bool kFull>
__attribute__((target("avx512f"), always_inline)) inline __m512 LoadColumns(__mmask16 mask, const float* p) {
  if constexpr (kFull) return _mm512_loadu_ps(p);
  return _mm512_maskz_loadu_ps(mask, p);
}
template <bool kFull>
__attribute__((target("avx512f"), always_inline)) inline void StoreColumns(__mmask16 mask, __m512 v, float* p) {
  if constexpr (kFull) {
    _mm512_storeu_ps(p, v);
  } else {
    _mm512_mask_storeu_ps(p, mask, v);
  }
}

// C[0..MR) x [0..cols) (+)= A (two 4-row panels, kc deep; one for MR <= 4) * B (kc x cols), cols <= 16 * NV: NV
// 16-lane vectors per row, the columns past `cols` masked off in every load and store (no copy of
// an edge block, nothing outside it read or written, no FMAs on vectors that are all padding);
// kFull (cols == 16 * NV): plain loads and stores (conv2d 368->128 forward ~1 % less CPU time).
// MR x NV accumulators + NV B registers + 1 broadcast <= 28 zmm registers.
template <int MR, int NV, bool kFull, typename Rows>
__attribute__((target("avx512f,avx2,fma"), always_inline)) inline void MicroKernel512(
    int kc, int cols, const float* a_lo, const float* a_hi, Rows rows, bool accumulate, const StoreEpilogue* epi,
    float* c, int64_t ldc) {
  __mmask16 mask[NV];
  for (int v = 0; v < NV; ++v) {
    const int n = std::clamp(cols - 16 * v, 0, 16);
    mask[v] = static_cast<__mmask16>(n == 16 ? 0xFFFF : (1u << n) - 1u);
  }
  __m512 acc[MR][NV];
#pragma GCC unroll 8
  for (int i = 0; i < MR; ++i) {
#pragma GCC unroll 4
    for (int v = 0; v < NV; ++v) acc[i][v] = _mm512_setzero_ps();
  }
  for (int p = 0; p < kc; ++p) {
    const float* b = rows.Row(p);
    __m512 bv[NV];
#pragma GCC unroll 4
    for (int v = 0; v < NV; ++v) bv[v] = LoadColumns<kFull>(mask[v], b + 16 * v);
#pragma GCC unroll 8
    for (int i = 0; i < MR; ++i) {
      const __m512 ai = _mm512_set1_ps(i < kSgemmMr ? a_lo[i] : a_hi[i - kSgemmMr]);
#pragma GCC unroll 4
      for (int v = 0; v < NV; ++v) acc[i][v] = _mm512_fmadd_ps(ai, bv[v], acc[i][v]);
    }
    a_lo += kSgemmMr;
    a_hi += kSgemmMr;
  }
  // The epilogue's pointers and flag read once (the stores to C could alias them otherwise).
  const float* scale = epi != nullptr ? epi->scale : nullptr;
  const float* shift = epi != nullptr ? epi->shift : nullptr;
  const bool relu = epi != nullptr && epi->relu;
#pragma GCC unroll 8
  for (int i = 0; i < MR; ++i) {
    float* row = c + i * ldc;
    // The same operations, in the same order, as the conv's row store (StoreRow in conv_slab.cc).
    // A shift without a scale (a bias) is an add, as fma(1, v, b) = v + b: one FMA-pipe operation
    // fewer per 27 in the first conv's 8x48 blocks.
    const __m512 a = scale != nullptr ? _mm512_set1_ps(scale[i]) : _mm512_setzero_ps();
    const __m512 b = shift != nullptr ? _mm512_set1_ps(shift[i]) : _mm512_setzero_ps();
#pragma GCC unroll 4
    for (int v = 0; v < NV; ++v) {
      if (accumulate) acc[i][v] = _mm512_add_ps(acc[i][v], LoadColumns<kFull>(mask[v], row + 16 * v));
      if (scale != nullptr) {
        acc[i][v] = _mm512_fmadd_ps(a, acc[i][v], b);
      } else if (shift != nullptr) {
        acc[i][v] = _mm512_add_ps(acc[i][v], b);
      }
      if (relu) acc[i][v] = _mm512_max_ps(_mm512_setzero_ps(), acc[i][v]);
      StoreColumns<kFull>(mask[v], acc[i][v], row + 16 * v);
    }
  }
}

// Width of the next column block when `rest` columns are left: 48, except that the last 49-64
// columns are one block of 4 vectors per row, computed 4 rows at a time (16 accumulators, 4 B
// loads + 4 broadcasts per 16 FMAs), rather than 48 + a block of one vector per row (8 broadcasts
// per 8 FMAs) or 32 + 32 (8 broadcasts per 16 FMAs twice).
inline int ColumnBlock(int rest) {
  if (rest > kNr512 && rest <= kNr512 + 16) return rest;
  return std::min(kNr512, rest);
}

template <int NV, bool kFull, typename Rows>
__attribute__((target("avx512f,avx2,fma"))) void Block512Rows(int rows, int cols, int kc, const float* a_lo,
                                                              const float* a_hi, Rows b_rows, bool accumulate,
                                                              const StoreEpilogue* epi, float* c, int64_t ldc) {
  switch (rows) {
    case 8: MicroKernel512<8, NV, kFull>(kc, cols, a_lo, a_hi, b_rows, accumulate, epi, c, ldc); return;
    case 7: MicroKernel512<7, NV, kFull>(kc, cols, a_lo, a_hi, b_rows, accumulate, epi, c, ldc); return;
    case 6: MicroKernel512<6, NV, kFull>(kc, cols, a_lo, a_hi, b_rows, accumulate, epi, c, ldc); return;
    case 5: MicroKernel512<5, NV, kFull>(kc, cols, a_lo, a_hi, b_rows, accumulate, epi, c, ldc); return;
    case 4: MicroKernel512<4, NV, kFull>(kc, cols, a_lo, a_hi, b_rows, accumulate, epi, c, ldc); return;
    case 3: MicroKernel512<3, NV, kFull>(kc, cols, a_lo, a_hi, b_rows, accumulate, epi, c, ldc); return;
    case 2: MicroKernel512<2, NV, kFull>(kc, cols, a_lo, a_hi, b_rows, accumulate, epi, c, ldc); return;
    default: MicroKernel512<1, NV, kFull>(kc, cols, a_lo, a_hi, b_rows, accumulate, epi, c, ldc); return;
  }
}

// Rows [0, rows) (rows <= 4, A from one panel) and columns [0, cols) (cols <= 64) of a block.
template <bool kFull, typename Rows>
__attribute__((target("avx512f,avx2,fma"))) void Block512Wide(int rows, int cols, int kc, const float* a,
                                                              Rows b_rows, bool accumulate, const StoreEpilogue* epi,
                                                              float* c, int64_t ldc) {
  switch (rows) {
    case 4: MicroKernel512<4, 4, kFull>(kc, cols, a, a, b_rows, accumulate, epi, c, ldc); return;
    case 3: MicroKernel512<3, 4, kFull>(kc, cols, a, a, b_rows, accumulate, epi, c, ldc); return;
    case 2: MicroKernel512<2, 4, kFull>(kc, cols, a, a, b_rows, accumulate, epi, c, ldc); return;
    default: MicroKernel512<1, 4, kFull>(kc, cols, a, a, b_rows, accumulate, epi, c, ldc); return;
  }
}

// Rows [0, rows) (rows <= 8) and columns [0, cols) (cols <= 64) of a block.
template <typename Rows>
__attribute__((target("avx512f,avx2,fma"))) void Block512(int rows, int cols, int kc, const float* a_lo,
                                                          const float* a_hi, Rows b_rows, bool accumulate,
                                                          const StoreEpilogue* epi, float* c, int64_t ldc) {
  // A block without padding columns runs the kernel with plain loads and stores (no masks).
  const auto wide = [&](int r, const float* a, const StoreEpilogue* e, float* cc) {
    if (cols == 64) {
      Block512Wide<true>(r, cols, kc, a, b_rows, accumulate, e, cc, ldc);
    } else {
      Block512Wide<false>(r, cols, kc, a, b_rows, accumulate, e, cc, ldc);
    }
  };
  if (cols > kNr512) {  // two passes of at most 4 rows, one per A panel
    wide(std::min(rows, kSgemmMr), a_lo, epi, c);
    if (rows > kSgemmMr) {
      StoreEpilogue hi;
      if (epi != nullptr) {
        hi = *epi;
        if (hi.scale != nullptr) hi.scale += kSgemmMr;
        if (hi.shift != nullptr) hi.shift += kSgemmMr;
      }
      wide(rows - kSgemmMr, a_hi, epi != nullptr ? &hi : nullptr, c + kSgemmMr * ldc);
    }
  } else if (cols == 48) {
    Block512Rows<3, true>(rows, cols, kc, a_lo, a_hi, b_rows, accumulate, epi, c, ldc);
  } else if (cols > 32) {
    Block512Rows<3, false>(rows, cols, kc, a_lo, a_hi, b_rows, accumulate, epi, c, ldc);
  } else if (cols == 32) {
    Block512Rows<2, true>(rows, cols, kc, a_lo, a_hi, b_rows, accumulate, epi, c, ldc);
  } else if (cols > 16) {
    Block512Rows<2, false>(rows, cols, kc, a_lo, a_hi, b_rows, accumulate, epi, c, ldc);
  } else {
    Block512Rows<1, false>(rows, cols, kc, a_lo, a_hi, b_rows, accumulate, epi, c, ldc);
  }
}

}  // namespace

// Both follow the one reading of the CPU and of STEREO_SIMD that the classical stages use
// (stereo/base/simd.h), so STEREO_SIMD=scalar leaves these kernels off too and an invalid value
// throws its InvalidArgument here as well. The AVX-512 kernels need only AVX-512F: they run where
// the STEREO_SIMD cap allows avx512 and the CPU has AVX-512F, also on Skylake-X / Cascade Lake,
// whose ActiveSimd() is avx2 (no VPOPCNTDQ for the classical stages).
bool UseAvx512Sgemm() {
  static const bool use = ActiveSimd() >= SimdLevel::kAvx2 && SimdCap() == SimdLevel::kAvx512 &&
                          __builtin_cpu_supports("avx512f");
  return use;
}

bool HasAvx2Fma() { return ActiveSimd() >= SimdLevel::kAvx2; }

void PackA(int m, int k, const float* a, int64_t lda, bool trans, float* packed) {
  for (int i0 = 0; i0 < m; i0 += kSgemmMr) {
    float* panel = packed + int64_t(i0) * k;
    for (int p = 0; p < k; ++p) {
      for (int i = 0; i < kSgemmMr; ++i) {
        const int row = i0 + i;
        panel[p * kSgemmMr + i] = row < m ? (trans ? a[int64_t(p) * lda + row] : a[int64_t(row) * lda + p]) : 0.0f;
      }
    }
  }
}

// The blocked loop shared by both B layouts; rows_at(k0, j0) gives the Rows of B's block that
// starts at row k0, column j0.
namespace {

// epi (AVX-512 only, not with accumulate): applied to C as the last k block stores it.
template <typename RowsAt>
void SgemmBlocked(int m, int n, int k, const float* a_packed, RowsAt rows_at, bool accumulate,
                  const StoreEpilogue* epi, float* c, int64_t ldc) {
  assert(epi == nullptr || (UseAvx512Sgemm() && !accumulate && k > 0));
  if (k == 0) {
    if (!accumulate) {
      for (int i = 0; i < m; ++i) std::fill(c + i * ldc, c + i * ldc + n, 0.0f);
    }
    return;
  }
  // Equal k blocks of at most kKc (288 = 2 x 144, not 256 + 32: a short block wastes C traffic).
  const int k_blocks = (k + kKc - 1) / kKc;
  const int k_step = (k + k_blocks - 1) / k_blocks;
  for (int k0 = 0; k0 < k; k0 += k_step) {
    const int kc = std::min(k_step, k - k0);
    const bool acc = accumulate || k0 > 0;
    if (UseAvx512Sgemm()) {
      const bool last = k0 + kc == k;
      for (int j0 = 0, cols = 0; j0 < n; j0 += cols) {
        const auto b_rows = rows_at(k0, j0);
        cols = ColumnBlock(n - j0);
        for (int i0 = 0; i0 < m; i0 += 2 * kSgemmMr) {
          const float* a_lo = a_packed + int64_t(i0) * k + int64_t(k0) * kSgemmMr;
          const float* a_hi = a_lo + int64_t(kSgemmMr) * k;  // the next panel (read only if rows > 4)
          StoreEpilogue rows_epi;  // the epilogue of rows i0.. of this block
          if (epi != nullptr && last) {
            rows_epi = *epi;
            if (epi->scale != nullptr) rows_epi.scale += i0;
            if (epi->shift != nullptr) rows_epi.shift += i0;
          }
          Block512(std::min(2 * kSgemmMr, m - i0), cols, kc, a_lo, a_hi, b_rows, acc,
                   epi != nullptr && last ? &rows_epi : nullptr, c + i0 * ldc + j0, ldc);
        }
      }
      continue;
    }
    for (int j0 = 0; j0 < n; j0 += kSgemmNr) {
      const auto b_rows = rows_at(k0, j0);
      const int cols = std::min(kSgemmNr, n - j0);
      for (int i0 = 0; i0 < m; i0 += kSgemmMr) {
        const float* a_panel = a_packed + int64_t(i0) * k + int64_t(k0) * kSgemmMr;
        Block(std::min(kSgemmMr, m - i0), cols, kc, a_panel, b_rows, acc, c + i0 * ldc + j0, ldc);
      }
    }
  }
}

}  // namespace

void SgemmRowMajorB(int m, int n, int k, const float* a_packed, const float* b, int64_t ldb, bool accumulate,
                    float* c, int64_t ldc) {
  SgemmBlocked(m, n, k, a_packed, [&](int k0, int j0) { return StridedRows{b + int64_t(k0) * ldb + j0, ldb}; },
               accumulate, nullptr, c, ldc);
}

void SgemmOffsetB(int m, int n, int k, const float* a_packed, const float* b, const int64_t* row_offsets,
                  bool accumulate, float* c, int64_t ldc) {
  SgemmBlocked(m, n, k, a_packed, [&](int k0, int j0) { return OffsetRows{b + j0, row_offsets + k0}; },
               accumulate, nullptr, c, ldc);
}

void SgemmOffsetBStore(int m, int n, int k, const float* a_packed, const float* b, const int64_t* row_offsets,
                       const StoreEpilogue& epilogue, float* c, int64_t ldc) {
  SgemmBlocked(m, n, k, a_packed, [&](int k0, int j0) { return OffsetRows{b + j0, row_offsets + k0}; }, false,
               &epilogue, c, ldc);
}

}  // namespace stereo::nn::kernels::internal

namespace stereo::nn::kernels {

int GemmFmaLanes() { return internal::UseAvx512Sgemm() ? 16 : internal::HasAvx2Fma() ? 8 : 0; }

}  // namespace stereo::nn::kernels

STEREO_IGNORE_GCC105593_END
