// Implicit-GEMM float convolutions over bounded input slabs (see conv_slab.h).
#include "conv_slab.h"

#include <algorithm>
#include <climits>
#include <cstring>
#include <string>
#include <vector>

#include "sgemm_avx2.h"
#include "stereo/core/error.h"
#include "stereo/core/parallel.h"

namespace stereo::nn::kernels::internal {
namespace {

// Output positions per GEMM call (a multiple of the 24-wide register block); the C tile is at most
// kTileBytes so it stays in L2 next to the slab's hot rows.
constexpr int64_t kMaxTilePositions = 1008;
constexpr int64_t kTileBytes = int64_t(256) << 10;
// Enough work items that both cores stay busy on a loaded machine (the split never depends on the
// thread count).
constexpr int kMinItems = 16;
// Narrowest tile the width is cut to when even one row of the full width exceeds kSlabBytes.
constexpr int kMinTileWidth = 32;

// One residue class of outputs along one dimension: outputs m = 0..count-1 are written to
// y index y_first + m*y_step and read input m*in_stride + offs[j] with kernel tap taps[j].
struct DimPhase {
  std::vector<int> taps, offs;
  int count = 0;
  int y_first = 0, y_step = 1;
};

// Everything about one spatial dimension; the slab covers the union of all phases' offsets.
struct Dim {
  int in = 1;         // input extent
  int in_stride = 1;  // input step per output
  int y_extent = 1;   // output tensor extent
  std::vector<DimPhase> phases;
  int min_off = 0, max_off = 0;
  int span = 1;    // max_off - min_off + 1
  int rcount = 1;  // residue classes stored in the slab: min(in_stride, span)
  int qmax = 0;    // largest (off - min_off) / in_stride
  int m_count = 0;  // largest phase count

  void Finish() {
    bool any = false;
    for (const DimPhase& p : phases) {
      m_count = std::max(m_count, p.count);
      for (int off : p.offs) {
        min_off = any ? std::min(min_off, off) : off;
        max_off = any ? std::max(max_off, off) : off;
        any = true;
      }
    }
    span = max_off - min_off + 1;
    rcount = std::min(in_stride, span);
    qmax = (span - 1) / in_stride;
  }
  int Residue(int off) const { return (off - min_off) % in_stride; }
  int Quotient(int off) const { return (off - min_off) / in_stride; }
};

// Forward conv: one phase with every tap.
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

// Backward data of a conv (conv input extent conv_in, output conv_out): outputs i = ph + m*stride
// read dy[m + (ph + pad - t*dilation) / stride] for the taps where that division is exact.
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

// A whole problem: y (k_total channels) from x (c_total channels) in groups.
struct Problem {
  int n = 1, groups = 1, cg = 1, kg = 1;  // cg: input channels per group, kg: outputs per group
  Dim dims[3];                            // d, h, w
  int kt = 1, kr = 1, ks = 1;             // kernel extents (weight tap layout)
  // Weight layout: false = [groups*kg][cg][taps] (conv), true = [groups*cg][kg][taps] (adjoint).
  bool input_major = false;
};

template <typename T>
T* ThreadBuffer(std::vector<T>* buffer, size_t size) {
  if (buffer->size() < size) buffer->resize(size);
  return buffer->data();
}

int64_t Mod(int64_t a, int64_t m) { return ((a % m) + m) % m; }

void Run(const Problem& pb, const float* x, const float* w, const Epilogue<float>& epilogue, float* y) {
  const Dim& D = pb.dims[0];
  const Dim& H = pb.dims[1];
  const Dim& W = pb.dims[2];
  const int cg = pb.cg, kg = pb.kg;
  const int taps_total = pb.kt * pb.kr * pb.ks;

  // ---- tiling (depends on the shape only) ----
  const int64_t budget = kSlabBytes / int64_t(sizeof(float));
  const int64_t per_cell = int64_t(cg) * D.span * H.rcount * W.rcount;  // floats per (row, column)
  int tile_w = W.m_count, tile_h = H.m_count;
  if (per_cell * (1 + H.qmax) * (tile_w + W.qmax) > budget) {
    tile_h = 1;
    const int64_t fit = budget / (per_cell * (1 + H.qmax)) - W.qmax;
    tile_w = int(std::max<int64_t>(std::min(W.m_count, kMinTileWidth), std::min<int64_t>(W.m_count, fit)));
  } else {
    const int64_t fit = budget / (per_cell * (tile_w + W.qmax)) - H.qmax;
    tile_h = int(std::max<int64_t>(1, std::min<int64_t>(H.m_count, fit)));
  }
  const int blocks_w = (W.m_count + tile_w - 1) / tile_w;
  tile_w = (W.m_count + blocks_w - 1) / blocks_w;
  const int blocks_h = (H.m_count + tile_h - 1) / tile_h;
  tile_h = (H.m_count + blocks_h - 1) / blocks_h;
  const int64_t base_items = int64_t(pb.n) * pb.groups * blocks_h * blocks_w;
  const int d_chunks_wanted = int(std::min<int64_t>(D.m_count, (kMinItems + base_items - 1) / base_items));
  const int chunk_d = (D.m_count + d_chunks_wanted - 1) / d_chunks_wanted;
  const int d_chunks = (D.m_count + chunk_d - 1) / chunk_d;
  const int64_t items = base_items * d_chunks;
  if (items > INT32_MAX) throw InvalidArgument("conv: too many tiles (" + std::to_string(items) + ")");
  const int64_t tile_positions =
      std::max<int64_t>(kSgemmNr, std::min(kMaxTilePositions, kTileBytes / int64_t(sizeof(float)) / kg) /
                                      kSgemmNr * kSgemmNr);

  // ---- weights: one packed A (kg x K) per group and phase, K ordered (c, td, th, tw) ----
  struct PhaseRef {
    int a, b, e;
    int64_t k_rows;
    int64_t packed_offset;
  };
  std::vector<PhaseRef> phases;
  int64_t packed_total = 0;
  for (int a = 0; a < int(D.phases.size()); ++a) {
    for (int b = 0; b < int(H.phases.size()); ++b) {
      for (int e = 0; e < int(W.phases.size()); ++e) {
        const int64_t k_rows = int64_t(cg) * D.phases[a].taps.size() * H.phases[b].taps.size() *
                               W.phases[e].taps.size();
        phases.push_back({a, b, e, k_rows, packed_total});
        packed_total += PackedASize(kg, int(k_rows));
      }
    }
  }
  std::vector<float> packed(size_t(packed_total * pb.groups));
  {
    std::vector<float> dense;
    for (int gi = 0; gi < pb.groups; ++gi) {
      for (const PhaseRef& ph : phases) {
        const DimPhase& pd = D.phases[ph.a];
        const DimPhase& phh = H.phases[ph.b];
        const DimPhase& pw = W.phases[ph.e];
        dense.assign(size_t(kg * ph.k_rows), 0.0f);
        for (int kk = 0; kk < kg; ++kk) {
          int64_t p = 0;
          for (int c = 0; c < cg; ++c) {
            const int64_t row = pb.input_major ? (int64_t(gi) * cg + c) * kg + kk : (int64_t(gi) * kg + kk) * cg + c;
            const float* wr = w + row * taps_total;
            for (int td : pd.taps) {
              for (int th : phh.taps) {
                for (int tw : pw.taps) dense[size_t(kk * ph.k_rows + p++)] = wr[(td * pb.kr + th) * pb.ks + tw];
              }
            }
          }
        }
        PackA(kg, int(ph.k_rows), dense.data(), ph.k_rows, false,
              packed.data() + gi * packed_total + ph.packed_offset);
      }
    }
  }
  // Depth offsets any phase uses (planes to keep in the ring).
  std::vector<char> d_used(size_t(D.span), 0);
  for (const DimPhase& p : D.phases) {
    for (int off : p.offs) d_used[size_t(off - D.min_off)] = 1;
  }

  const int64_t in_plane = int64_t(H.in) * W.in;
  const int64_t in_volume = int64_t(D.in) * in_plane;
  const int64_t y_plane = int64_t(H.y_extent) * W.y_extent;
  const int64_t y_volume = int64_t(D.y_extent) * y_plane;
  const int c_total = cg * pb.groups, k_total = kg * pb.groups;

  ParallelFor(0, int(items), 1, [&](int item_begin, int item_end) {
    thread_local std::vector<float> slab_buffer, c_buffer;
    thread_local std::vector<int64_t> offsets_buffer;
    thread_local std::vector<int> held_buffer;
    for (int item = item_begin; item < item_end; ++item) {
      int64_t rest = item;
      const int bw = int(rest % blocks_w);
      rest /= blocks_w;
      const int bh = int(rest % blocks_h);
      rest /= blocks_h;
      const int bd = int(rest % d_chunks);
      rest /= d_chunks;
      const int gi = int(rest % pb.groups);
      const int ni = int(rest / pb.groups);
      const int m0_w = bw * tile_w, m1_w = std::min(W.m_count, m0_w + tile_w);
      const int m0_h = bh * tile_h, m1_h = std::min(H.m_count, m0_h + tile_h);
      const int m0_d = bd * chunk_d, m1_d = std::min(D.m_count, m0_d + chunk_d);
      // Slab layout: [c][ring slot][residue h][residue w][Eh][Ew].
      const int eh = (m1_h - m0_h) + H.qmax, ew = (m1_w - m0_w) + W.qmax;
      const int64_t grid = int64_t(eh) * ew;
      const int64_t plane_stride = int64_t(H.rcount) * W.rcount * grid;
      const int64_t c_stride = int64_t(D.span) * plane_stride;
      float* slab = ThreadBuffer(&slab_buffer, size_t(cg * c_stride));
      float* c_tile = ThreadBuffer(&c_buffer, size_t(int64_t(kg) * tile_positions));
      int* held = ThreadBuffer(&held_buffer, size_t(D.span));
      std::fill(held, held + D.span, INT_MIN);
      const int base_h = m0_h * H.in_stride + H.min_off, base_w = m0_w * W.in_stride + W.min_off;
      const float* x_group = x + (int64_t(ni) * c_total + int64_t(gi) * cg) * in_volume;

      // Copies input plane id (all channels of the group) into ring slot `slot`.
      auto fill_plane = [&](int slot, int id) {
        for (int c = 0; c < cg; ++c) {
          float* dst = slab + c * c_stride + slot * plane_stride;
          if (id < 0 || id >= D.in) {
            std::fill(dst, dst + plane_stride, 0.0f);
            continue;
          }
          const float* src_plane = x_group + c * in_volume + id * in_plane;
          for (int rh = 0; rh < H.rcount; ++rh) {
            for (int rw = 0; rw < W.rcount; ++rw) {
              float* sub = dst + (rh * W.rcount + rw) * grid;
              for (int uh = 0; uh < eh; ++uh) {
                float* row = sub + int64_t(uh) * ew;
                const int ih = base_h + uh * H.in_stride + rh;
                if (ih < 0 || ih >= H.in) {
                  std::fill(row, row + ew, 0.0f);
                  continue;
                }
                const float* src = src_plane + int64_t(ih) * W.in;
                // Columns uw with 0 <= base_w + uw*stride + rw < W.in.
                const int first = base_w + rw;
                const int lo = std::min(ew, first >= 0 ? 0 : (-first + W.in_stride - 1) / W.in_stride);
                const int hi = std::max(lo, std::min(ew, first >= W.in ? 0 : (W.in - 1 - first) / W.in_stride + 1));
                std::fill(row, row + lo, 0.0f);
                if (W.in_stride == 1) {
                  std::memcpy(row + lo, src + first + lo, sizeof(float) * size_t(hi - lo));
                } else {
                  for (int uw = lo; uw < hi; ++uw) row[uw] = src[first + uw * W.in_stride];
                }
                std::fill(row + hi, row + ew, 0.0f);
              }
            }
          }
        }
      };

      for (int md = m0_d; md < m1_d; ++md) {
        for (int j = 0; j < D.span; ++j) {
          if (!d_used[size_t(j)]) continue;
          const int id = md * D.in_stride + D.min_off + j;
          const int slot = int(Mod(id, D.span));
          if (held[slot] != id) {
            fill_plane(slot, id);
            held[slot] = id;
          }
        }
        for (const PhaseRef& ph : phases) {
          const DimPhase& pd = D.phases[ph.a];
          const DimPhase& phh = H.phases[ph.b];
          const DimPhase& pw = W.phases[ph.e];
          if (md >= pd.count) continue;
          const int vh = std::min(m1_h, phh.count) - m0_h, vw = std::min(m1_w, pw.count) - m0_w;
          if (vh <= 0 || vw <= 0) continue;
          // B row of (c, td, th, tw): where its first output's input sits in the slab.
          int64_t* offsets = ThreadBuffer(&offsets_buffer, size_t(std::max<int64_t>(1, ph.k_rows)));
          {
            int64_t p = 0;
            for (int c = 0; c < cg; ++c) {
              for (int od : pd.offs) {
                const int64_t base_c = c * c_stride + Mod(int64_t(md) * D.in_stride + od, D.span) * plane_stride;
                for (int oh : phh.offs) {
                  const int64_t base_h_off =
                      base_c + int64_t(H.Residue(oh) * W.rcount) * grid + int64_t(H.Quotient(oh)) * ew;
                  for (int ow : pw.offs) {
                    offsets[p++] = base_h_off + int64_t(W.Residue(ow)) * grid + W.Quotient(ow);
                  }
                }
              }
            }
          }
          const float* a_packed = packed.data() + gi * packed_total + ph.packed_offset;
          const int64_t total = int64_t(vh - 1) * ew + vw;
          float* y_base = y + (int64_t(ni) * k_total + int64_t(gi) * kg) * y_volume +
                          int64_t(pd.y_first + md * pd.y_step) * y_plane;
          for (int64_t q0 = 0; q0 < total; q0 += tile_positions) {
            const int64_t len = std::min(tile_positions, total - q0);
            SgemmOffsetB(kg, int(len), int(ph.k_rows), a_packed, slab + q0, offsets, false, c_tile, len);
            epilogue.Apply(gi * kg, kg, int(len), len, c_tile);
            // Scatter the valid positions (column < vw) of each slab row of the tile.
            for (int64_t q = q0; q < q0 + len;) {
              const int lh = int(q / ew), lw = int(q % ew);
              const int64_t row_end = std::min(q0 + len, int64_t(lh) * ew + ew);
              const int valid = int(std::max<int64_t>(0, std::min<int64_t>(row_end, int64_t(lh) * ew + vw) - q));
              if (valid > 0) {
                const int yh = phh.y_first + (m0_h + lh) * phh.y_step;
                const int yw0 = pw.y_first + (m0_w + lw) * pw.y_step;
                for (int kk = 0; kk < kg; ++kk) {
                  const float* src = c_tile + kk * len + (q - q0);
                  float* dst = y_base + kk * y_volume + int64_t(yh) * W.y_extent + yw0;
                  if (pw.y_step == 1) {
                    std::memcpy(dst, src, sizeof(float) * size_t(valid));
                  } else {
                    for (int j = 0; j < valid; ++j) dst[int64_t(j) * pw.y_step] = src[j];
                  }
                }
              }
              q = row_end;
            }
          }
        }
      }
    }
  });
}

}  // namespace

bool SlabAvailable() { return HasAvx2Fma(); }

void SlabConvForward(const Conv3dShape& s, const float* x, const float* w, const Epilogue<float>& epilogue,
                     float* y) {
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
  Run(pb, x, w, epilogue, y);
}

void SlabConvBackwardData(const Conv3dShape& s, const float* dy, const float* w, const Epilogue<float>& epilogue,
                          float* dx) {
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
  Run(pb, dy, w, epilogue, dx);
}

}  // namespace stereo::nn::kernels::internal
