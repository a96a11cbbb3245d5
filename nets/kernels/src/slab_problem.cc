// Problem description, tiling and slab filling of the slab engine (see slab_problem.h).
#include "slab_problem.h"

#include <immintrin.h>

#include <algorithm>
#include <climits>
#include <cstdint>
#include <cstring>
#include <string>
#include <vector>

#include "conv_slab.h"
#include "sgemm_avx2.h"
#include "stereo/base/error.h"

namespace stereo::nn::kernels::internal::slab {
namespace {

// Enough work items that both cores stay busy on a loaded machine (the split never depends on the
// thread count).
constexpr int kMinItems = 16;
// Narrowest tile the width is cut to when even one row of the full width exceeds kSlabBytes.
constexpr int kMinTileWidth = 32;

// Prefetches the cache lines of floats [p, p + count).
inline void PrefetchRow(const float* p, int64_t count) {
  const char* begin = reinterpret_cast<const char*>(p);
  const char* end = reinterpret_cast<const char*>(p + std::max<int64_t>(count, 1));
  for (const char* line = begin; line < end; line += 64) __builtin_prefetch(line, 0, 3);
  __builtin_prefetch(end - 1, 0, 3);  // the last line when p is not line-aligned
}

// even[u] = src[2u], odd[u] = src[2u + 1] for u in [lo, hi): 16 of each per step, the last step
// masked (the compiler's vector loop leaves up to 15 pairs to a scalar tail, which for the short
// rows of strided layers, 64-256 pairs, cost as much as the vector part).
__attribute__((target("avx512f"))) void Deinterleave512(const float* src, int lo, int hi, float* even, float* odd) {
  const __m512i even_idx = _mm512_setr_epi32(0, 2, 4, 6, 8, 10, 12, 14, 16, 18, 20, 22, 24, 26, 28, 30);
  const __m512i odd_idx = _mm512_setr_epi32(1, 3, 5, 7, 9, 11, 13, 15, 17, 19, 21, 23, 25, 27, 29, 31);
  for (int u = lo; u < hi; u += 16) {
    const int n = std::min(16, hi - u);
    const __mmask16 out_mask = static_cast<__mmask16>(n == 16 ? 0xFFFF : (1u << n) - 1u);
    const __mmask16 lo_mask = static_cast<__mmask16>(n >= 8 ? 0xFFFF : (1u << (2 * n)) - 1u);
    const __mmask16 hi_mask = static_cast<__mmask16>(n == 16 ? 0xFFFF : n > 8 ? (1u << (2 * n - 16)) - 1u : 0u);
    const float* s = src + 2 * int64_t(u);
    const __m512 a = _mm512_maskz_loadu_ps(lo_mask, s), b = _mm512_maskz_loadu_ps(hi_mask, s + 16);
    _mm512_mask_storeu_ps(even + u, out_mask, _mm512_permutex2var_ps(a, even_idx, b));
    _mm512_mask_storeu_ps(odd + u, out_mask, _mm512_permutex2var_ps(a, odd_idx, b));
  }
}

// even[i][u] = rows[i][first + 2u], odd[i][u] = rows[i][first + 2u + 1] for the N rows i < N and
// u in [0, count rounded up to 16), zero where that column is outside [0, in): whole 16-float
// vectors with plain stores (even and odd 64-byte aligned: no store splits a cache line), masked
// loads only at the rows' ends. Writes up to 15 floats past count. The rows are split in lockstep
// (N channels of the same input row, each a plane apart): their loads are in flight together,
// rather than one row streamed after another with the next one prefetched (~1 % of the first
// conv's time). kOddFirst (first odd, as an odd padding makes it): the 32-column windows start at
// column first + 1 instead (64-byte aligned where the row is and first = -1, e.g. the first conv,
// so no load splits a cache line: ~1 % less time for one permute more per window); their even
// columns are odd's and their odd ones even's one position on, even's first lane coming from the
// previous window (column first at the start).
template <int N, bool kOddFirst>
__attribute__((target("avx512f"))) void SplitPaddedRows512(const float* const* rows, int first, int in, int count,
                                                           float* const* even, float* const* odd) {
  const __m512i even_idx = _mm512_setr_epi32(0, 2, 4, 6, 8, 10, 12, 14, 16, 18, 20, 22, 24, 26, 28, 30);
  const __m512i odd_idx = _mm512_setr_epi32(1, 3, 5, 7, 9, 11, 13, 15, 17, 19, 21, 23, 25, 27, 29, 31);
  // Lane 0 from the second operand's lane 15, lanes j >= 1 from the first operand's lane j - 1.
  const __m512i shift_idx = _mm512_setr_epi32(31, 0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14);
  __m512 carry[N];  // kOddFirst: lane 15 holds the column even[u] needs (first + 2u), zero outside
  const __mmask16 first_in = static_cast<__mmask16>(kOddFirst && first >= 0 && first < in ? 0x8000 : 0);
#pragma GCC unroll 4
  for (int i = 0; i < N; ++i) {
    const uintptr_t lane0 = reinterpret_cast<uintptr_t>(rows[i]) + sizeof(float) * uintptr_t(intptr_t(first - 15));
    carry[i] = _mm512_maskz_loadu_ps(first_in, reinterpret_cast<const float*>(lane0));
  }
  for (int u = 0; u < count; u += 16) {
    const int c0 = first + (kOddFirst ? 1 : 0) + 2 * u;  // input column of lane 0 of the window
    const bool inside = c0 >= 0 && c0 + 32 <= in;
    // Lanes j of the window with 0 <= c0 + j < in.
    const int j_lo = std::clamp(-c0, 0, 32), j_hi = std::clamp(in - c0, j_lo, 32);
    const uint32_t valid = uint32_t((uint64_t(1) << j_hi) - (uint64_t(1) << j_lo));
#pragma GCC unroll 4
    for (int i = 0; i < N; ++i) {
      __m512 a, b;
      if (inside) {
        a = _mm512_loadu_ps(rows[i] + c0), b = _mm512_loadu_ps(rows[i] + c0 + 16);
      } else {
        const uintptr_t base = reinterpret_cast<uintptr_t>(rows[i]) + sizeof(float) * uintptr_t(intptr_t(c0));
        a = _mm512_maskz_loadu_ps(static_cast<__mmask16>(valid & 0xFFFF), reinterpret_cast<const float*>(base));
        b = _mm512_maskz_loadu_ps(static_cast<__mmask16>(valid >> 16), reinterpret_cast<const float*>(base + 64));
      }
      const __m512 window_even = _mm512_permutex2var_ps(a, even_idx, b);  // columns c0 + 2j
      const __m512 window_odd = _mm512_permutex2var_ps(a, odd_idx, b);    // columns c0 + 2j + 1
      if constexpr (kOddFirst) {
        _mm512_storeu_ps(odd[i] + u, window_even);
        _mm512_storeu_ps(even[i] + u, _mm512_permutex2var_ps(window_odd, shift_idx, carry[i]));
        carry[i] = window_odd;
      } else {
        _mm512_storeu_ps(even[i] + u, window_even);
        _mm512_storeu_ps(odd[i] + u, window_odd);
      }
    }
  }
}

// SplitPaddedRows512 of n rows, 1 <= n <= kLockstepRows.
constexpr int kLockstepRows = 4;
template <bool kOddFirst>
void SplitPaddedRows(int n, const float* const* rows, int first, int in, int count, float* const* even,
                     float* const* odd) {
  switch (n) {
    case 4: SplitPaddedRows512<4, kOddFirst>(rows, first, in, count, even, odd); return;
    case 3: SplitPaddedRows512<3, kOddFirst>(rows, first, in, count, even, odd); return;
    case 2: SplitPaddedRows512<2, kOddFirst>(rows, first, in, count, even, odd); return;
    default: SplitPaddedRows512<1, kOddFirst>(rows, first, in, count, even, odd); return;
  }
}

}  // namespace

Dim ConvDim(int in, int out, int kernel, int stride, int pad, int dilation) {
  Dim d;
  d.in = in;
  d.in_stride = stride;
  d.y_extent = out;
  DimPhase p;
  for (int t = 0; t < kernel; ++t) {
    p.taps.push_back(t);
    p.offs.push_back(t * dilation - pad);
  }
  p.count = out;
  d.phases.push_back(p);
  d.Finish();
  return d;
}

// Outputs i = ph + m*stride read dy[m + (ph + pad - t*dilation) / stride] for the taps where that
// division is exact.
Dim AdjointDim(int conv_in, int conv_out, int kernel, int stride, int pad, int dilation) {
  Dim d;
  d.in = conv_out;
  d.in_stride = 1;
  d.y_extent = conv_in;
  for (int ph = 0; ph < std::min(stride, conv_in); ++ph) {
    DimPhase p;
    p.y_first = ph;
    p.y_step = stride;
    p.count = (conv_in - ph + stride - 1) / stride;
    for (int t = 0; t < kernel; ++t) {
      const int v = ph + pad - t * dilation;
      if (((v % stride) + stride) % stride != 0) continue;
      p.taps.push_back(t);
      p.offs.push_back(v / stride);  // exact
    }
    d.phases.push_back(p);
  }
  d.Finish();
  return d;
}

Problem ForwardProblem(const Conv3dShape& s) {
  Problem pb;
  pb.n = s.n;
  pb.groups = s.groups;
  pb.cg = s.c / s.groups;
  pb.kg = s.k / s.groups;
  pb.dims[0] = ConvDim(s.d, s.out_d(), s.t, s.stride_d, s.pad_d, s.dilation_d);
  pb.dims[1] = ConvDim(s.h, s.out_h(), s.r, s.stride_h, s.pad_h, s.dilation_h);
  pb.dims[2] = ConvDim(s.w, s.out_w(), s.s, s.stride_w, s.pad_w, s.dilation_w);
  pb.kt = s.t, pb.kr = s.r, pb.ks = s.s;
  pb.input_major = false;
  return pb;
}

Problem AdjointProblem(const Conv3dShape& s) {
  Problem pb;
  pb.n = s.n;
  pb.groups = s.groups;
  pb.cg = s.k / s.groups;  // dy channels feed ...
  pb.kg = s.c / s.groups;  // ... dx channels
  pb.dims[0] = AdjointDim(s.d, s.out_d(), s.t, s.stride_d, s.pad_d, s.dilation_d);
  pb.dims[1] = AdjointDim(s.h, s.out_h(), s.r, s.stride_h, s.pad_h, s.dilation_h);
  pb.dims[2] = AdjointDim(s.w, s.out_w(), s.s, s.stride_w, s.pad_w, s.dilation_w);
  pb.kt = s.t, pb.kr = s.r, pb.ks = s.s;
  pb.input_major = true;  // conv weight [k][c/groups][taps]: dy channel k is the "input"
  return pb;
}

Tiling MakeTiling(const Problem& pb) {
  const Dim& D = pb.dims[0];
  const Dim& H = pb.dims[1];
  const Dim& W = pb.dims[2];
  Tiling t;
  const int64_t budget = kSlabBytes / int64_t(sizeof(float));
  const int64_t per_cell = int64_t(pb.cg) * D.span * H.rcount * W.rcount;  // floats per (row, column)
  t.tile_w = W.m_count;
  if (per_cell * (1 + H.qmax) * (t.tile_w + W.qmax) > budget) {
    t.tile_h = 1;
    const int64_t fit = budget / (per_cell * (1 + H.qmax)) - W.qmax;
    t.tile_w = int(std::max<int64_t>(std::min(W.m_count, kMinTileWidth), std::min<int64_t>(W.m_count, fit)));
  } else {
    const int64_t fit = budget / (per_cell * (t.tile_w + W.qmax)) - H.qmax;
    t.tile_h = int(std::max<int64_t>(1, std::min<int64_t>(H.m_count, fit)));
  }
  t.blocks_w = (W.m_count + t.tile_w - 1) / t.tile_w;
  t.tile_w = (W.m_count + t.blocks_w - 1) / t.blocks_w;
  t.blocks_h = (H.m_count + t.tile_h - 1) / t.tile_h;
  t.tile_h = (H.m_count + t.blocks_h - 1) / t.blocks_h;
  // Enough items: split depth first (each chunk re-reads span_d - 1 planes), then rows (each block
  // re-reads span_h - 1 rows).
  int64_t base_items = int64_t(pb.n) * pb.groups * t.blocks_h * t.blocks_w;
  const int d_chunks_wanted = int(std::min<int64_t>(D.m_count, (kMinItems + base_items - 1) / base_items));
  t.chunk_d = (D.m_count + d_chunks_wanted - 1) / d_chunks_wanted;
  t.d_chunks = (D.m_count + t.chunk_d - 1) / t.chunk_d;
  if (base_items * t.d_chunks < kMinItems && t.blocks_h < H.m_count) {
    const int64_t per_row_block = int64_t(pb.n) * pb.groups * t.blocks_w * t.d_chunks;
    t.blocks_h = int(std::min<int64_t>(H.m_count, (kMinItems + per_row_block - 1) / per_row_block));
    t.tile_h = (H.m_count + t.blocks_h - 1) / t.blocks_h;
    t.blocks_h = (H.m_count + t.tile_h - 1) / t.tile_h;
    base_items = int64_t(pb.n) * pb.groups * t.blocks_h * t.blocks_w;
  }
  t.items = base_items * t.d_chunks;
  if (t.items > INT32_MAX) throw InvalidArgument("conv: too many tiles (" + std::to_string(t.items) + ")");
  return t;
}

std::vector<PhaseRef> Phases(const Problem& pb, int64_t* packed_total) {
  std::vector<PhaseRef> phases;
  *packed_total = 0;
  const Dim* dm = pb.dims;
  for (int a = 0; a < int(dm[0].phases.size()); ++a) {
    for (int b = 0; b < int(dm[1].phases.size()); ++b) {
      for (int e = 0; e < int(dm[2].phases.size()); ++e) {
        const int64_t k_rows = int64_t(pb.cg) * dm[0].phases[a].taps.size() * dm[1].phases[b].taps.size() *
                               dm[2].phases[e].taps.size();
        phases.push_back({a, b, e, k_rows, *packed_total});
        *packed_total += PackedASize(pb.kg, int(k_rows));
      }
    }
  }
  return phases;
}

SlabLayout SlabLayout::Make(const Problem& pb, const Tiling& tiling, int m0_h, int len_h, int m0_w, int len_w) {
  const Dim& D = pb.dims[0];
  const Dim& H = pb.dims[1];
  const Dim& W = pb.dims[2];
  SlabLayout l;
  l.base_h = m0_h * H.in_stride + H.min_off, l.base_w = m0_w * W.in_stride + W.min_off;
  l.eh = len_h + H.qmax, l.ew = len_w + W.qmax;
  // Shared padding columns: when every slab row starts with z zero (left-padding) columns and
  // would end with z zero (right-padding) ones, the row stride drops by z and a tap that runs
  // off the right end reads the next row's leading zeros instead (3x3, pad 1: 129 columns per
  // row for 128 outputs instead of 130, so 1 junk GEMM position per row instead of 2). Only for
  // unstrided, untiled width: there every row has the same zero columns.
  if (W.in_stride == 1 && tiling.blocks_w == 1) {
    const int lead = std::clamp(-l.base_w, 0, l.ew), data_end = std::clamp(W.in - l.base_w, lead, l.ew);
    l.z = std::min({lead, l.ew - data_end, W.qmax});  // ew stays >= the valid columns
  }
  l.ew -= l.z;
  l.grid = int64_t(l.eh) * l.ew;
  l.plane_stride = int64_t(H.rcount) * W.rcount * l.grid;
  l.c_stride = int64_t(D.span) * l.plane_stride;
  l.floats = pb.cg * l.c_stride;
  // GEMMs run over whole register blocks (see Run), so the last block of a tile may read up to
  // kSgemmNr - 1 floats past the last slab plane, plus the z wrapped columns.
  l.tail = kSgemmNr + l.z;
  return l;
}

int64_t SlabLayout::MaxFloats(const Problem& pb, const Tiling& tiling) {
  const int last_h = pb.dims[1].m_count - (tiling.blocks_h - 1) * tiling.tile_h;
  const int last_w = pb.dims[2].m_count - (tiling.blocks_w - 1) * tiling.tile_w;
  int64_t most = 0;
  for (int bh : {0, tiling.blocks_h - 1}) {
    for (int bw : {0, tiling.blocks_w - 1}) {
      const SlabLayout l = Make(pb, tiling, bh * tiling.tile_h, bh + 1 < tiling.blocks_h ? tiling.tile_h : last_h,
                                bw * tiling.tile_w, bw + 1 < tiling.blocks_w ? tiling.tile_w : last_w);
      most = std::max(most, l.floats + l.tail);
    }
  }
  return most;
}

SlabItem::SlabItem(const Problem& pb, const Tiling& tiling, const float* x) : pb_(pb), tiling_(tiling), x_(x) {
  const Dim& D = pb.dims[0];
  d_used_.assign(size_t(D.span), 0);
  for (const DimPhase& p : D.phases) {
    for (int off : p.offs) d_used_[size_t(off - D.min_off)] = 1;
  }
}

void SlabItem::Begin(int item) {
  const Dim& D = pb_.dims[0];
  const Dim& H = pb_.dims[1];
  const Dim& W = pb_.dims[2];
  int64_t rest = item;
  const int bw = int(rest % tiling_.blocks_w);
  rest /= tiling_.blocks_w;
  const int bh = int(rest % tiling_.blocks_h);
  rest /= tiling_.blocks_h;
  const int bd = int(rest % tiling_.d_chunks);
  rest /= tiling_.d_chunks;
  gi = int(rest % pb_.groups);
  ni = int(rest / pb_.groups);
  m0_w = bw * tiling_.tile_w, m1_w = std::min(W.m_count, m0_w + tiling_.tile_w);
  m0_h = bh * tiling_.tile_h, m1_h = std::min(H.m_count, m0_h + tiling_.tile_h);
  m0_d = bd * tiling_.chunk_d, m1_d = std::min(D.m_count, m0_d + tiling_.chunk_d);
  const SlabLayout l = SlabLayout::Make(pb_, tiling_, m0_h, m1_h - m0_h, m0_w, m1_w - m0_w);
  base_h_ = l.base_h, base_w_ = l.base_w, eh = l.eh, ew = l.ew;
  grid_ = l.grid, plane_stride_ = l.plane_stride, c_stride_ = l.c_stride;
  slab = ThreadBuffer(&SlabBuffer(), size_t(l.floats + l.tail));
  slab_floats_ = l.floats + l.tail;
  std::fill(slab + l.floats, slab + l.floats + l.tail, 0.0f);
  // The wrap from a plane's last row reads the next ring slot's first z floats, and with dilated
  // depth a slot may stay unfilled (holding another call's layout) while its neighbour is read.
  for (int64_t slot = 0; l.z > 0 && slot < int64_t(pb_.cg) * D.span; ++slot) {
    std::fill_n(slab + slot * plane_stride_, l.z, 0.0f);
  }
  held_.assign(size_t(D.span), INT_MIN);
  ring_ = 0;
  const int64_t in_volume = int64_t(D.in) * H.in * W.in;
  x_group_ = x_ + (int64_t(ni) * pb_.cg * pb_.groups + int64_t(gi) * pb_.cg) * in_volume;
}

// Makes the ring hold every input plane that output plane md reads.
void SlabItem::LoadPlanes(int md) {
  const Dim& D = pb_.dims[0];
  for (int j = 0; j < D.span; ++j) {
    if (!d_used_[size_t(j)]) continue;
    const int id = md * D.in_stride + D.min_off + j;
    const int slot = int(Mod(id, D.span));
    if (held_[size_t(slot)] != id) {
      FillPlane(slot, id);
      held_[size_t(slot)] = id;
    }
  }
}

// Offset table (k_rows entries, order (c, td, th, tw)) of one phase at output plane md.
const int64_t* SlabItem::Offsets(const PhaseRef& ph, int md, int table) {
  const Dim& D = pb_.dims[0];
  const Dim& H = pb_.dims[1];
  const Dim& W = pb_.dims[2];
  int64_t* offsets = ThreadBuffer(&OffsetBuffer(table), size_t(std::max<int64_t>(1, ph.k_rows)));
  int64_t p = 0;
  for (int c = 0; c < pb_.cg; ++c) {
    for (int od : D.phases[ph.a].offs) {
      const int64_t base_c = c * c_stride_ + Mod(int64_t(md) * D.in_stride + od, D.span) * plane_stride_;
      for (int oh : H.phases[ph.b].offs) {
        const int64_t base_hh = base_c + int64_t(H.Residue(oh) * W.rcount) * grid_ + int64_t(H.Quotient(oh)) * ew;
        for (int ow : W.phases[ph.e].offs) offsets[p++] = base_hh + int64_t(W.Residue(ow)) * grid_ + W.Quotient(ow);
      }
    }
  }
  return offsets;
}

// Copies input plane id (all channels of the group) into ring slot `slot`, zeros outside.
void SlabItem::FillPlane(int slot, int id) {
  const Dim& D = pb_.dims[0];
  const Dim& H = pb_.dims[1];
  const Dim& W = pb_.dims[2];
  const int64_t in_plane = int64_t(H.in) * W.in, in_volume = int64_t(D.in) * in_plane;
  for (int c = 0; c < pb_.cg; ++c) {
    float* dst = slab + c * c_stride_ + slot * plane_stride_;
    if (id < 0 || id >= D.in) {
      std::fill(dst, dst + plane_stride_, 0.0f);
      continue;
    }
    const float* src_plane = x_group_ + c * in_volume + id * in_plane;
    // The next channel's rows are prefetched while this one's are copied: channels are planes
    // apart, so each starts a new stream that the hardware prefetchers would only pick up late.
    const float* next_plane = c + 1 < pb_.cg ? src_plane + in_volume : nullptr;
    if (W.in_stride == 2 && W.rcount == 2) {
      FillStride2Columns(src_plane, next_plane, dst);
      continue;
    }
    for (int rh = 0; rh < H.rcount; ++rh) {
      for (int rw = 0; rw < W.rcount; ++rw) {
        float* sub = dst + (rh * W.rcount + rw) * grid_;
        // Columns uw with 0 <= first + uw*stride < W.in.
        const int first = base_w_ + rw;
        const int lo = std::min(ew, first >= 0 ? 0 : (-first + W.in_stride - 1) / W.in_stride);
        const int hi = std::max(lo, std::min(ew, first >= W.in ? 0 : (W.in - 1 - first) / W.in_stride + 1));
        for (int uh = 0; uh < eh; ++uh) {
          float* row = sub + int64_t(uh) * ew;
          const int ih = base_h_ + uh * H.in_stride + rh;
          if (ih < 0 || ih >= H.in) {
            std::fill(row, row + ew, 0.0f);
            continue;
          }
          const float* src = src_plane + int64_t(ih) * W.in + first;
          if (next_plane != nullptr) PrefetchRow(next_plane + int64_t(ih) * W.in + first + int64_t(lo) * W.in_stride,
                                                 int64_t(hi - lo) * W.in_stride);
          std::fill(row, row + lo, 0.0f);
          if (W.in_stride == 1) {
            std::memcpy(row + lo, src + lo, sizeof(float) * size_t(hi - lo));
          } else if (W.in_stride == 2) {
            // Constant stride: the compiler turns this into vector loads and shuffles.
            for (int uw = lo; uw < hi; ++uw) row[uw] = src[2 * int64_t(uw)];
          } else {
            for (int uw = lo; uw < hi; ++uw) row[uw] = src[int64_t(uw) * W.in_stride];
          }
          std::fill(row + hi, row + ew, 0.0f);
        }
      }
    }
  }
}

// FillPlane's rows for a width stride of 2 with both residue classes stored: each input row is
// read once and split into its even and odd columns in one pass (the general loop reads it once
// per class).
void SlabItem::FillStride2Columns(const float* src_plane, const float* next_plane, float* dst) {
  const Dim& H = pb_.dims[1];
  // Rows in input order (uh outer, height residue inner), so the reads run through the plane
  // sequentially, as the hardware prefetchers like it.
  for (int r = 0; r < eh * H.rcount; ++r) FillStride2Row(src_plane, next_plane, dst, r);
}

// Row r of one channel of FillStride2Columns, in input order: slab row uh = r / rcount of height
// residue r % rcount (a ring's rows are written by FillRows).
void SlabItem::FillStride2Row(const float* src_plane, const float* next_plane, float* dst, int r) {
  const Dim& H = pb_.dims[1];
  const Dim& W = pb_.dims[2];
  const int uh = r / H.rcount, rh = r % H.rcount;
  // Columns uw of class rw with 0 <= base_w_ + rw + 2*uw < W.in: [lo[rw], hi[rw]).
  int lo[2], hi[2];
  for (int rw = 0; rw < 2; ++rw) {
    const int first = base_w_ + rw;
    lo[rw] = std::min(ew, first >= 0 ? 0 : (-first + 1) / 2);
    hi[rw] = std::max(lo[rw], std::min(ew, first >= W.in ? 0 : (W.in - 1 - first) / 2 + 1));
  }
  const int both_lo = std::max(lo[0], lo[1]), both_hi = std::max(both_lo, std::min(hi[0], hi[1]));
  float* even = dst + (rh * 2) * grid_ + int64_t(uh) * ew;  // (the ring's rows: FillRows)
  float* odd = even + grid_;
  const int ih = base_h_ + uh * H.in_stride + rh;
  if (ih < 0 || ih >= H.in) {
    std::fill(even, even + ew, 0.0f);
    std::fill(odd, odd + ew, 0.0f);
    return;
  }
  const float* src = src_plane + int64_t(ih) * W.in + base_w_;  // column 2*uw + rw at src[2*uw + rw]
  if (next_plane != nullptr) {
    const int first = std::min(2 * lo[0], 2 * lo[1] + 1), last = std::max(2 * hi[0] - 1, 2 * hi[1]);
    PrefetchRow(next_plane + int64_t(ih) * W.in + base_w_ + first, last - first);
  }
  std::fill(even, even + lo[0], 0.0f);
  std::fill(odd, odd + lo[1], 0.0f);
  for (int uw = lo[0]; uw < both_lo; ++uw) even[uw] = src[2 * int64_t(uw)];
  for (int uw = lo[1]; uw < both_lo; ++uw) odd[uw] = src[2 * int64_t(uw) + 1];
  if (UseAvx512Sgemm()) {
    Deinterleave512(src, both_lo, both_hi, even, odd);
  } else {
    // Both classes at once: the compiler turns this into pairs of vector loads and permutes.
    for (int uw = both_lo; uw < both_hi; ++uw) {
      even[uw] = src[2 * int64_t(uw)];
      odd[uw] = src[2 * int64_t(uw) + 1];
    }
  }
  for (int uw = both_hi; uw < hi[0]; ++uw) even[uw] = src[2 * int64_t(uw)];
  for (int uw = both_hi; uw < hi[1]; ++uw) odd[uw] = src[2 * int64_t(uw) + 1];
  std::fill(even + hi[0], even + ew, 0.0f);
  std::fill(odd + hi[1], odd + ew, 0.0f);
}

bool SlabItem::RingPossible(const Problem& pb) {
  const Dim& D = pb.dims[0];
  const Dim& H = pb.dims[1];
  const Dim& W = pb.dims[2];
  return D.span == 1 && W.in_stride == 2 && W.rcount == 2 && H.rcount == H.in_stride;
}

int64_t SlabItem::RingOffsetEntries(const Problem& pb, int64_t k_rows) {
  return RingPossible(pb) ? int64_t(pb.dims[1].qmax + 2) * k_rows : 0;  // the most rows BeginRing keeps
}

bool SlabItem::BeginRing() {
  const Dim& H = pb_.dims[1];
  const Dim& W = pb_.dims[2];
  const int ring = std::min(eh, H.qmax + 2);
  // Rows 64-byte aligned, an odd number of cache lines apart: consecutive rows start in different
  // L1 sets (257-float rows 3 apart, as a plain ring of the first conv would have them, put up to
  // 12 of the 27 B rows' lines into one 12-way set and the GEMM ran ~5 % slower).
  int64_t row = (ew + 15) / 16 * 16;
  if ((row / 16) % 2 == 0) row += 16;
  const int64_t grid = ring * row, plane = int64_t(H.rcount) * W.rcount * grid;
  const int64_t align = (64 - int64_t(reinterpret_cast<uintptr_t>(slab) % 64)) % 64 / int64_t(sizeof(float));
  if (align + pb_.cg * plane > slab_floats_) return false;  // the buffer Begin sized holds no ring
  ring_ = ring, ring_row_ = row;
  slab += align;
  grid_ = grid;
  plane_stride_ = plane;
  c_stride_ = plane;  // depth span 1: one ring slot
  return true;
}

int SlabItem::RowsRead(int lh) const {
  const Dim& H = pb_.dims[1];
  return std::min(lh * H.in_stride + H.span, eh * H.rcount);
}

void SlabItem::FillRows(int md, int r_begin, int r_end) {
  const Dim& D = pb_.dims[0];
  const Dim& H = pb_.dims[1];
  const Dim& W = pb_.dims[2];
  const int id = md * D.in_stride + D.min_off;
  const bool plane_in = id >= 0 && id < D.in;
  const int64_t in_plane = int64_t(H.in) * W.in, in_volume = int64_t(D.in) * in_plane;
  // Row r (input order) is slab row uh = r / rcount of height residue rh = r % rcount, i.e. input
  // row base_h_ + r (rcount == in_stride), kept in ring row uh mod ring_: all three stepped along
  // r instead of divided per row and channel.
  int uh = r_begin / H.rcount, rh = r_begin % H.rcount, slot = uh % ring_;
  for (int r = r_begin; r < r_end; ++r) {
    const int ih = base_h_ + r;
    const int64_t at = int64_t(rh * 2) * grid_ + int64_t(slot) * ring_row_;  // the even row's offset
    if (++rh == H.rcount) rh = 0, ++uh, slot = slot + 1 == ring_ ? 0 : slot + 1;
    if (!plane_in || ih < 0 || ih >= H.in) {
      for (int c = 0; c < pb_.cg; ++c) {
        std::fill_n(slab + c * c_stride_ + at, ew, 0.0f);  // even
        std::fill_n(slab + c * c_stride_ + at + grid_, ew, 0.0f);  // odd
      }
      continue;
    }
    // The ring's rows are 64-byte aligned with room to a multiple of 16 floats (BeginRing).
    for (int c0 = 0; c0 < pb_.cg; c0 += kLockstepRows) {
      const int n = std::min(kLockstepRows, pb_.cg - c0);
      const float* rows[kLockstepRows];
      float* even[kLockstepRows];
      float* odd[kLockstepRows];
      for (int i = 0; i < n; ++i) {
        rows[i] = x_group_ + (c0 + i) * in_volume + id * in_plane + int64_t(ih) * W.in;
        even[i] = slab + (c0 + i) * c_stride_ + at;
        odd[i] = even[i] + grid_;
      }
      if ((base_w_ & 1) != 0) {
        SplitPaddedRows<true>(n, rows, base_w_, W.in, ew, even, odd);
      } else {
        SplitPaddedRows<false>(n, rows, base_w_, W.in, ew, even, odd);
      }
    }
  }
}

const int64_t* SlabItem::RingOffsets(const PhaseRef& ph, int lh) {
  const Dim& H = pb_.dims[1];
  const Dim& W = pb_.dims[2];
  // Sized for every table at once, so that it does not grow (and lose the kept tables) mid-item.
  int64_t* const tables = ThreadBuffer(&OffsetBuffer(0), size_t(std::max<int64_t>(1, ring_ * ph.k_rows)));
  int64_t* const offsets = tables + int64_t(lh % ring_) * ph.k_rows;
  if (lh >= ring_) return offsets;  // computed at row lh % ring_ of this item
  int64_t p = 0;
  for (int c = 0; c < pb_.cg; ++c) {
    for (size_t td = 0; td < pb_.dims[0].phases[ph.a].offs.size(); ++td) {  // one depth tap (span 1)
      for (int oh : H.phases[ph.b].offs) {
        const int64_t row = (lh + H.Quotient(oh)) % ring_;
        const int64_t base_hh = c * c_stride_ + int64_t(H.Residue(oh) * W.rcount) * grid_ + row * ring_row_;
        for (int ow : W.phases[ph.e].offs) offsets[p++] = base_hh + int64_t(W.Residue(ow)) * grid_ + W.Quotient(ow);
      }
    }
  }
  return offsets;
}

void SlabItem::Reserve(int64_t slab_floats, int64_t offsets, int64_t second_offsets) {
  ThreadBuffer(&SlabBuffer(), size_t(slab_floats));
  ThreadBuffer(&OffsetBuffer(0), size_t(offsets));
  if (second_offsets > 0) ThreadBuffer(&OffsetBuffer(1), size_t(second_offsets));
}

std::vector<float>& SlabItem::SlabBuffer() {
  thread_local std::vector<float> buffer;
  return buffer;
}

std::vector<int64_t>& SlabItem::OffsetBuffer(int table) {
  thread_local std::vector<int64_t> buffers[2];
  return buffers[table];
}

}  // namespace stereo::nn::kernels::internal::slab
