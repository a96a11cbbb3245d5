// Backward-weight float convolutions on the slab engine (see conv_slab.h): dw from the slab rows
// and dy, summed over fixed chunks of work items so the result never depends on the thread count.
#include <immintrin.h>

#include <algorithm>
#include <cstdint>
#include <memory>
#include <vector>

#include "conv_slab.h"
#include "sgemm_avx2.h"
#include "slab_problem.h"
#include "stereo/base/parallel.h"
#include "stereo/base/simd_kernel.h"
#include "transpose16.h"

STEREO_IGNORE_GCC105593_BEGIN

namespace stereo::nn::kernels::internal {
namespace slab {
namespace {

// Backward-weight: dw^T (K x kg) = slab rows (K x positions) * dy^T (positions x kg), positions
// in tiles of kWeightTile so a 16-column block of dy^T (16 KB) stays in L1 while every K row
// streams past it.
constexpr int64_t kWeightTile = 256;
constexpr int kWeightNr = 16;  // columns (output channels) per micro-kernel call: 2 AVX registers
constexpr int kWeightMr = 6;   // K rows per call: 6 x 2 accumulators + 2 B + 1 broadcast registers
// Items are reduced in this many fixed chunks (partial dw each), then summed in chunk order.
constexpr int kWeightChunks = 8;

// out[i][0..16) += sum_p rows[i][p] * bt[p][0..16) for i < MR; rows[i] = slab + offsets[i]; with
// `first` the sums are stored instead (out is uninitialised): acc instead of acc + 0, which differs
// only in the sign of a zero, and that vanishes in the chunk reduction (it starts from +0).
// noinline: inlined into RunWeight's loop nest GCC ran out of registers and kept the p counter in
// a vector register, a dependency chain longer than the FMAs of one step.
template <int MR>
__attribute__((target("avx2,fma"), noinline)) void WeightKernel(int len, const float* slab, const int64_t* offsets,
                                                      const float* bt, int64_t ldb, bool first, float* out,
                                                      int64_t ldo) {
  const float* rows[MR];
  __m256 acc[MR][2];
#pragma GCC unroll 6
  for (int i = 0; i < MR; ++i) {
    rows[i] = slab + offsets[i];
    acc[i][0] = _mm256_setzero_ps();
    acc[i][1] = _mm256_setzero_ps();
  }
  for (int p = 0; p < len; ++p) {
    const __m256 b0 = _mm256_loadu_ps(bt + p * ldb);
    const __m256 b1 = _mm256_loadu_ps(bt + p * ldb + 8);
#pragma GCC unroll 6
    for (int i = 0; i < MR; ++i) {
      const __m256 a = _mm256_broadcast_ss(rows[i] + p);
      acc[i][0] = _mm256_fmadd_ps(a, b0, acc[i][0]);
      acc[i][1] = _mm256_fmadd_ps(a, b1, acc[i][1]);
    }
  }
#pragma GCC unroll 6
  for (int i = 0; i < MR; ++i) {
    float* o = out + i * ldo;
    _mm256_storeu_ps(o, first ? acc[i][0] : _mm256_add_ps(acc[i][0], _mm256_loadu_ps(o)));
    _mm256_storeu_ps(o + 8, first ? acc[i][1] : _mm256_add_ps(acc[i][1], _mm256_loadu_ps(o + 8)));
  }
}

void WeightRows(int rows, int len, const float* slab, const int64_t* offsets, const float* bt, int64_t ldb,
                bool first, float* out, int64_t ldo) {
  int r = 0;
  for (; r + kWeightMr <= rows; r += kWeightMr) {
    WeightKernel<kWeightMr>(len, slab, offsets + r, bt, ldb, first, out + r * ldo, ldo);
  }
  switch (rows - r) {
    case 5: WeightKernel<5>(len, slab, offsets + r, bt, ldb, first, out + r * ldo, ldo); break;
    case 4: WeightKernel<4>(len, slab, offsets + r, bt, ldb, first, out + r * ldo, ldo); break;
    case 3: WeightKernel<3>(len, slab, offsets + r, bt, ldb, first, out + r * ldo, ldo); break;
    case 2: WeightKernel<2>(len, slab, offsets + r, bt, ldb, first, out + r * ldo, ldo); break;
    case 1: WeightKernel<1>(len, slab, offsets + r, bt, ldb, first, out + r * ldo, ldo); break;
    default: break;
  }
}

// --- AVX-512 ---------------------------------------------------------------------------------
// The same sums with 16-lane vectors, 16 * NV columns per call and up to 12 (NV <= 2) or 6 (NV = 4)
// rows: every element of out gets the FMAs of WeightKernel in the same order (over p, from zero,
// then one add to out), so which kernel runs never changes a result (gemm_isa_test compares them).
constexpr int kWeightMr512 = 12;    // 12 x 2 accumulators + 2 B + 1 broadcast of 32 zmm registers
constexpr int kWeightMr512x4 = 6;   // 6 x 4 accumulators + 4 B + 1 broadcast

template <int MR, int NV>
__attribute__((target("avx512f"), noinline)) void WeightKernel512(int len, const float* slab, const int64_t* offsets,
                                                                  const float* bt, int64_t ldb, bool first,
                                                                  float* out, int64_t ldo) {
  const float* rows[MR];
  __m512 acc[MR][NV];
#pragma GCC unroll 12
  for (int i = 0; i < MR; ++i) {
    rows[i] = slab + offsets[i];
#pragma GCC unroll 4
    for (int v = 0; v < NV; ++v) acc[i][v] = _mm512_setzero_ps();
  }
  for (int p = 0; p < len; ++p) {
    __m512 b[NV];
#pragma GCC unroll 4
    for (int v = 0; v < NV; ++v) b[v] = _mm512_loadu_ps(bt + p * ldb + 16 * v);
#pragma GCC unroll 12
    for (int i = 0; i < MR; ++i) {
      const __m512 a = _mm512_set1_ps(rows[i][p]);
#pragma GCC unroll 4
      for (int v = 0; v < NV; ++v) acc[i][v] = _mm512_fmadd_ps(a, b[v], acc[i][v]);
    }
  }
#pragma GCC unroll 12
  for (int i = 0; i < MR; ++i) {
#pragma GCC unroll 4
    for (int v = 0; v < NV; ++v) {
      float* o = out + i * ldo + 16 * v;
      _mm512_storeu_ps(o, first ? acc[i][v] : _mm512_add_ps(acc[i][v], _mm512_loadu_ps(o)));
    }
  }
}

// WeightKernel512<n, NV> for a block of n <= MR rows (n is known only at run time).
template <int NV, int MR>
void WeightBlock512(int n, int len, const float* slab, const int64_t* offsets, const float* bt, int64_t ldb,
                    bool first, float* out, int64_t ldo) {
  if constexpr (MR > 1) {
    if (n < MR) return WeightBlock512<NV, MR - 1>(n, len, slab, offsets, bt, ldb, first, out, ldo);
  }
  WeightKernel512<MR, NV>(len, slab, offsets, bt, ldb, first, out, ldo);
}

// Rows in blocks of at most 12 (6 for 64 columns), as equal as possible (27 = 9 + 9 + 9, not
// 12 + 12 + 3: a block of 3 rows has 6 accumulator chains, too few to cover the FMA latency).
// 64 columns per call (6 broadcasts and 4 B loads per 24 FMAs instead of 12 and 2) made conv2d
// 128->128 and 64->64 backward-weight ~4 % faster than 32.
template <int NV>
void WeightRows512(int rows, int len, const float* slab, const int64_t* offsets, const float* bt, int64_t ldb,
                   bool first, float* out, int64_t ldo) {
  constexpr int kMaxRows = NV == 4 ? kWeightMr512x4 : kWeightMr512;
  const int blocks = (rows + kMaxRows - 1) / kMaxRows;
  for (int b = 0, r = 0; b < blocks; ++b) {
    const int n = (rows - r + (blocks - b) - 1) / (blocks - b);
    WeightBlock512<NV, kMaxRows>(n, len, slab, offsets + r, bt, ldb, first, out + r * ldo, ldo);
    r += n;
  }
}

// Columns of the AVX-512 dy^T tile in panels of 64, then 32 and 16 (kg_pad is a multiple of 16):
// the width of the panel that starts at column cb. A panel of width w starting at cb holds its
// kWeightTile positions x w columns contiguously from float cb * kWeightTile on, so the kernel's
// B rows (one position, w columns) are consecutive and one call's B block is one stream.
int PanelWidth512(int cb, int kg_pad) {
  return cb + 4 * kWeightNr <= kg_pad ? 4 * kWeightNr : cb + 2 * kWeightNr <= kg_pad ? 2 * kWeightNr : kWeightNr;
}

// All kg_pad columns of dw^T += slab rows * dy^T (= with `first`). AVX-512: one call per panel
// (bt in panels, see PanelWidth512); AVX2: 16 columns per call of bt[p * kg_pad + column].
void WeightColumns(int rows, int len, const float* slab, const int64_t* offsets, const float* bt, int kg_pad,
                   bool first, float* out) {
  if (UseAvx512Sgemm()) {
    for (int cb = 0; cb < kg_pad;) {
      const int w = PanelWidth512(cb, kg_pad);
      const float* panel = bt + int64_t(cb) * kWeightTile;
      if (w == 4 * kWeightNr) {
        WeightRows512<4>(rows, len, slab, offsets, panel, w, first, out + cb, kg_pad);
      } else if (w == 2 * kWeightNr) {
        WeightRows512<2>(rows, len, slab, offsets, panel, w, first, out + cb, kg_pad);
      } else {
        WeightRows512<1>(rows, len, slab, offsets, panel, w, first, out + cb, kg_pad);
      }
      cb += w;
    }
    return;
  }
  for (int cb = 0; cb < kg_pad; cb += kWeightNr) {
    WeightRows(rows, len, slab, offsets, bt + cb, kg_pad, first, out + cb, kg_pad);
  }
}

// bt[j * ld + c] = src[c * src_stride + j] for j < n (n <= 16) and c < 16, where rows c >= channels
// read as zero: a 16-position, 16-channel block of dy^T, transposed in registers (the scalar loop's
// strided stores cost more than the GEMM where K is small, e.g. 27 for the 3-channel first conv).
__attribute__((target("avx512f"))) void TransposeBlock16(const float* src, int64_t src_stride, int channels, int n,
                                                         float* bt, int64_t ld) {
  __m512 r[16];
  LoadTransposed16(src, src_stride, channels, n, r);
  for (int j = 0; j < n; ++j) _mm512_storeu_ps(bt + int64_t(j) * ld, r[j]);
}

// Positions [pos, pos + valid) of the dy^T tile from src (column kk of position pos + j =
// src[kk * src_stride + j], zero for kk >= kg) and zeros at the next `junk` positions, all kg_pad
// columns, in the layout WeightColumns reads (AVX-512 panels, else bt[p * kg_pad + column]).
void WriteTileRun(const float* src, int64_t src_stride, int kg, int kg_pad, int64_t pos, int valid, int64_t junk,
                  float* bt) {
  if (UseAvx512Sgemm()) {
    for (int cb = 0; cb < kg_pad;) {
      const int w = PanelWidth512(cb, kg_pad);
      float* panel = bt + int64_t(cb) * kWeightTile;
      for (int kk = cb; kk < cb + w; kk += 16) {
        for (int j = 0; j < valid; j += 16) {
          TransposeBlock16(src + kk * src_stride + j, src_stride, std::min(16, kg - kk), std::min(16, valid - j),
                           panel + (pos + j) * w + (kk - cb), w);
        }
      }
      std::fill(panel + (pos + valid) * w, panel + (pos + valid + junk) * w, 0.0f);
      cb += w;
    }
    return;
  }
  float* dst = bt + pos * kg_pad;
  for (int j = 0; j < valid; ++j) std::fill(dst + int64_t(j) * kg_pad + kg, dst + int64_t(j + 1) * kg_pad, 0.0f);
  for (int kk = 0; kk < kg; ++kk) {
    const float* s = src + kk * src_stride;
    for (int j = 0; j < valid; ++j) dst[j * kg_pad + kk] = s[j];
  }
  std::fill(dst + int64_t(valid) * kg_pad, dst + (valid + junk) * kg_pad, 0.0f);
}

// dw[g][kk][row] = sum over chunks, in chunk order from +0, of partial[chunk][g][row][kk]: blocks of
// 16 rows x 16 columns summed along the contiguous columns (16 independent lanes, each in the
// same order as one scalar sum), then written out transposed.
void ReduceChunks(const float* partial, int chunks, int groups, int kg, int kg_pad, int64_t k_rows, float* dw) {
  constexpr int kBlock = 16;
  const int64_t part_size = k_rows * kg_pad;
  const int64_t row_blocks = (k_rows + kBlock - 1) / kBlock;
  const int col_blocks = kg_pad / kBlock;  // kg_pad is a multiple of 16
  const int64_t blocks = int64_t(groups) * col_blocks * row_blocks;
  ParallelFor(0, int(blocks), 1, [&](int block_begin, int block_end) {
    for (int block = block_begin; block < block_end; ++block) {
      const int64_t rb = block % row_blocks;
      const int cb = int((block / row_blocks) % col_blocks), gi = int(block / (row_blocks * col_blocks));
      const int64_t r0 = rb * kBlock;
      const int rows = int(std::min<int64_t>(kBlock, k_rows - r0));
      const int cols = std::min(kBlock, kg - cb * kBlock);
      if (cols <= 0) continue;  // only padding columns
      float sum[kBlock][kBlock];
      for (int i = 0; i < rows; ++i) {
        for (int j = 0; j < kBlock; ++j) sum[i][j] = 0.0f;
        for (int chunk = 0; chunk < chunks; ++chunk) {
          const float* p = partial + (int64_t(chunk) * groups + gi) * part_size + (r0 + i) * kg_pad + cb * kBlock;
          for (int j = 0; j < kBlock; ++j) sum[i][j] += p[j];
        }
      }
      for (int j = 0; j < cols; ++j) {
        float* out = dw + (int64_t(gi) * kg + cb * kBlock + j) * k_rows + r0;
        for (int i = 0; i < rows; ++i) out[i] = sum[i][j];
      }
    }
  });
}

void RunWeight(const Problem& pb, const float* dy, const float* x, float* dw) {
  const Dim& D = pb.dims[0];
  const Dim& H = pb.dims[1];
  const Dim& W = pb.dims[2];
  const int kg = pb.kg;
  const int kg_pad = (kg + kWeightNr - 1) / kWeightNr * kWeightNr;
  const Tiling tiling = MakeTiling(pb);
  int64_t packed_total = 0;
  const std::vector<PhaseRef> phases = Phases(pb, &packed_total);  // one phase: every tap
  const PhaseRef& ph = phases.front();
  const int64_t k_rows = ph.k_rows;
  const int chunks = int(std::min<int64_t>(kWeightChunks, tiling.items));
  const int64_t part_size = k_rows * kg_pad;
  // Not zeroed: each (chunk, group) partial is stored by its first GEMM (or zeroed if the chunk has
  // no item of that group), so no pass over 8 copies of dw before the GEMMs.
  std::unique_ptr<float[]> partial(new float[size_t(int64_t(chunks) * pb.groups * part_size)]);
  const int64_t y_plane = int64_t(H.y_extent) * W.y_extent;
  const int64_t y_volume = int64_t(D.y_extent) * y_plane;
  const int k_total = kg * pb.groups;

  const Workspace ws = WeightWorkspace(pb, tiling);
  ParallelFor(0, chunks, 1, [&](int chunk_begin, int chunk_end) {
    thread_local std::vector<float> bt_buffer;
    float* bt = ThreadBuffer(&bt_buffer, size_t(ws.tile_floats));
    SlabItem::Reserve(ws.slab_floats, ws.offsets);
    SlabItem it(pb, tiling, x);
    std::vector<char> stored(size_t(pb.groups));
    for (int chunk = chunk_begin; chunk < chunk_end; ++chunk) {
      const int64_t item_begin = tiling.items * chunk / chunks, item_end = tiling.items * (chunk + 1) / chunks;
      std::fill(stored.begin(), stored.end(), 0);
      for (int64_t item = item_begin; item < item_end; ++item) {
        it.Begin(int(item));
        float* part = partial.get() + (int64_t(chunk) * pb.groups + it.gi) * part_size;
        const int vh = it.m1_h - it.m0_h, vw = it.m1_w - it.m0_w, ew = it.ew;
        const int64_t total = int64_t(vh - 1) * ew + vw;
        for (int md = it.m0_d; md < it.m1_d; ++md) {
          it.LoadPlanes(md);
          const int64_t* offsets = it.Offsets(ph, md);
          const float* dy_plane = dy + (int64_t(it.ni) * k_total + int64_t(it.gi) * kg) * y_volume + md * y_plane;
          for (int64_t q0 = 0; q0 < total; q0 += kWeightTile) {
            const int64_t len = std::min(kWeightTile, total - q0);
            // dy^T of the tile; junk positions (slab columns >= vw) and padded channels are zero.
            for (int64_t q = q0; q < q0 + len;) {
              const int lh = int(q / ew), lw = int(q % ew);
              const int64_t row_end = std::min(q0 + len, int64_t(lh) * ew + ew);
              const int valid = int(std::max<int64_t>(0, std::min<int64_t>(row_end, int64_t(lh) * ew + vw) - q));
              const float* src = dy_plane + int64_t(it.m0_h + lh) * W.y_extent + it.m0_w + lw;
              WriteTileRun(src, y_volume, kg, kg_pad, q - q0, valid, row_end - q - valid, bt);
              q = row_end;
            }
            WeightColumns(int(k_rows), int(len), it.slab + q0, offsets, bt, kg_pad, !stored[size_t(it.gi)], part);
            stored[size_t(it.gi)] = 1;
          }
        }
      }
      for (int gi = 0; gi < pb.groups; ++gi) {
        float* part = partial.get() + (int64_t(chunk) * pb.groups + gi) * part_size;
        if (!stored[size_t(gi)]) std::fill(part, part + part_size, 0.0f);
      }
    }
  });
  ReduceChunks(partial.get(), chunks, pb.groups, kg, kg_pad, k_rows, dw);
}

}  // namespace

Workspace WeightWorkspace(const Problem& pb, const Tiling& tiling) {
  int64_t packed_total = 0;
  const int64_t k_rows = Phases(pb, &packed_total).front().k_rows;  // one phase: every tap
  const int64_t kg_pad = (pb.kg + kWeightNr - 1) / kWeightNr * kWeightNr;
  Workspace ws;
  ws.slab_floats = SlabLayout::MaxFloats(pb, tiling);
  ws.offsets = std::max<int64_t>(1, k_rows);
  ws.tile_floats = kWeightTile * kg_pad;
  ws.chunks = std::min<int64_t>(kWeightChunks, tiling.items);
  ws.call_floats = ws.chunks * pb.groups * k_rows * kg_pad;
  return ws;
}

}  // namespace slab

void SlabConvBackwardWeight(const Conv3dShape& s, const float* dy, const float* x, float* dw) {
  slab::RunWeight(slab::ForwardProblem(s), dy, x, dw);
}

}  // namespace stereo::nn::kernels::internal

STEREO_IGNORE_GCC105593_END
