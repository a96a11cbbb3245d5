// Implicit-GEMM float convolutions over bounded input slabs (see conv_slab.h).
#include "conv_slab.h"

#include <immintrin.h>

#include <algorithm>
#include <climits>
#include <cmath>
#include <cstdint>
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

// A per-thread buffer of at least `size` elements. It grows to exactly `size` (the old one freed
// first, its contents are not kept), so the workspace is what SlabWorkspaceBytes says.
template <typename T>
T* ThreadBuffer(std::vector<T>* buffer, size_t size) {
  if (buffer->size() < size) {
    buffer->clear();
    buffer->shrink_to_fit();
    buffer->resize(size);
  }
  return buffer->data();
}

int64_t Mod(int64_t a, int64_t m) { return ((a % m) + m) % m; }

// The fixed split of a problem into work items: (image, group, depth chunk, row block, column
// block) tiles of the output index space m, sized so one item's slab is about kSlabBytes.
struct Tiling {
  int tile_w = 1, tile_h = 1, chunk_d = 1;
  int blocks_w = 1, blocks_h = 1, d_chunks = 1;
  int64_t items = 1;
};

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

// One group-and-phase sub-convolution: taps of each dimension's phase, K = cg * taps rows.
struct PhaseRef {
  int a, b, e;             // phase index in dims d, h, w
  int64_t k_rows;          // cg * taps of this phase
  int64_t packed_offset;   // of its packed weights within one group's block
};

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

// Slab geometry of a tile whose output index ranges start at m0_w / m0_h and are len_w / len_h
// long. Layout: [c][ring slot][residue h][residue w][eh][ew], then a zeroed tail.
struct SlabLayout {
  int eh = 1, ew = 1;
  int z = 0;  // padding columns shared by consecutive rows (see Make)
  int base_h = 0, base_w = 0;  // input row / column of slab row / column 0
  int64_t grid = 1, plane_stride = 1, c_stride = 1;
  int64_t floats = 0;  // cg planes of the ring
  int64_t tail = 0;    // zeroed floats after them

  static SlabLayout Make(const Problem& pb, const Tiling& tiling, int m0_h, int len_h, int m0_w, int len_w) {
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

  // The largest slab of any tile: the tile shapes are the full one and the short last row / column
  // blocks.
  static int64_t MaxFloats(const Problem& pb, const Tiling& tiling) {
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
};

// Per-thread state of one work item: its output ranges, the slab with the ring of input planes,
// and the B-row offset table of a phase.
class SlabItem {
 public:
  SlabItem(const Problem& pb, const Tiling& tiling, const float* x) : pb_(pb), tiling_(tiling), x_(x) {
    const Dim& D = pb.dims[0];
    d_used_.assign(size_t(D.span), 0);
    for (const DimPhase& p : D.phases) {
      for (int off : p.offs) d_used_[size_t(off - D.min_off)] = 1;
    }
  }

  void Begin(int item) {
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
    std::fill(slab + l.floats, slab + l.floats + l.tail, 0.0f);
    // The wrap from a plane's last row reads the next ring slot's first z floats, and with dilated
    // depth a slot may stay unfilled (holding another call's layout) while its neighbour is read.
    for (int64_t slot = 0; l.z > 0 && slot < int64_t(pb_.cg) * D.span; ++slot) {
      std::fill_n(slab + slot * plane_stride_, l.z, 0.0f);
    }
    held_.assign(size_t(D.span), INT_MIN);
    const int64_t in_volume = int64_t(D.in) * H.in * W.in;
    x_group_ = x_ + (int64_t(ni) * pb_.cg * pb_.groups + int64_t(gi) * pb_.cg) * in_volume;
  }

  // Makes the ring hold every input plane that output plane md reads.
  void LoadPlanes(int md) {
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
  const int64_t* Offsets(const PhaseRef& ph, int md) {
    const Dim& D = pb_.dims[0];
    const Dim& H = pb_.dims[1];
    const Dim& W = pb_.dims[2];
    int64_t* offsets = ThreadBuffer(&OffsetBuffer(), size_t(std::max<int64_t>(1, ph.k_rows)));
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

  // Grows this thread's slab and offset table once to what every item of the call needs.
  static void Reserve(int64_t slab_floats, int64_t offsets) {
    ThreadBuffer(&SlabBuffer(), size_t(slab_floats));
    ThreadBuffer(&OffsetBuffer(), size_t(offsets));
  }

  int ni = 0, gi = 0, m0_d = 0, m1_d = 0, m0_h = 0, m1_h = 0, m0_w = 0, m1_w = 0, eh = 1, ew = 1;
  float* slab = nullptr;

 private:
  static std::vector<float>& SlabBuffer() {
    thread_local std::vector<float> buffer;
    return buffer;
  }
  static std::vector<int64_t>& OffsetBuffer() {
    thread_local std::vector<int64_t> buffer;
    return buffer;
  }

  // Copies input plane id (all channels of the group) into ring slot `slot`, zeros outside.
  void FillPlane(int slot, int id) {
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

  const Problem& pb_;
  const Tiling& tiling_;
  const float* x_;
  std::vector<char> d_used_;
  std::vector<int> held_;
  int64_t grid_ = 1, plane_stride_ = 1, c_stride_ = 1;
  int base_h_ = 0, base_w_ = 0;
  const float* x_group_ = nullptr;
};

// Weight of output kk, input c, taps (td, th, tw) of group gi.
float WeightAt(const Problem& pb, const float* w, int gi, int kk, int c, int td, int th, int tw) {
  const int64_t row = pb.input_major ? (int64_t(gi) * pb.cg + c) * pb.kg + kk : (int64_t(gi) * pb.kg + kk) * pb.cg + c;
  return w[row * (pb.kt * pb.kr * pb.ks) + (td * pb.kr + th) * pb.ks + tw];
}

// dst[2*j + phase] = src[j] for j < count, phase 0 or 1: the outputs of one of two stride-2
// phases, interleaved into a row of y. Whole 16-float windows starting at dst (even y) are
// read, blended and written back; the other phase's lanes in them are preserved (they belong to
// the same work item, so no other thread writes them). `limit` = floats of the row from dst on.
__attribute__((target("avx2"))) void StoreStride2(const float* src, int count, int phase, int64_t limit,
                                                  float* dst) {
  int j = 0;
  const __m256i lo_idx = _mm256_setr_epi32(0, 0, 1, 1, 2, 2, 3, 3);
  const __m256i hi_idx = _mm256_setr_epi32(4, 4, 5, 5, 6, 6, 7, 7);
  for (; j + 8 <= count && 2 * int64_t(j) + 16 <= limit; j += 8) {
    const __m256 v = _mm256_loadu_ps(src + j);
    const __m256 lo = _mm256_permutevar8x32_ps(v, lo_idx), hi = _mm256_permutevar8x32_ps(v, hi_idx);
    float* d = dst + 2 * int64_t(j);
    const __m256 d0 = _mm256_loadu_ps(d), d1 = _mm256_loadu_ps(d + 8);
    if (phase == 0) {
      _mm256_storeu_ps(d, _mm256_blend_ps(d0, lo, 0x55));
      _mm256_storeu_ps(d + 8, _mm256_blend_ps(d1, hi, 0x55));
    } else {
      _mm256_storeu_ps(d, _mm256_blend_ps(d0, lo, 0xAA));
      _mm256_storeu_ps(d + 8, _mm256_blend_ps(d1, hi, 0xAA));
    }
  }
  for (; j < count; ++j) dst[2 * int64_t(j) + phase] = src[j];
}

// Outputs at least this large (beyond the last-level cache) are written with non-temporal stores:
// no read-for-ownership of y's lines, and the slab and tiles are not evicted by them.
constexpr int64_t kStreamOutputBytes = int64_t(16) << 20;

// dst[j] = max(0, a*src[j] + b) (without the max unless relu; just a copy unless affine) for
// j < count; stream: non-temporal stores for the 16-byte-aligned part (visible to other threads
// after an sfence).
__attribute__((target("avx2,fma"))) void StoreRow(const float* src, int count, bool affine, float a, float b,
                                                  bool relu, bool stream, float* dst) {
  if (!affine && !relu && !stream) {
    std::memcpy(dst, src, sizeof(float) * size_t(count));
    return;
  }
  const auto f = [&](float v) {
    if (affine) v = std::fma(a, v, b);
    return relu ? std::max(0.0f, v) : v;
  };
  int j = 0;
  if (stream) {
    for (; j < count && (reinterpret_cast<uintptr_t>(dst + j) & 15) != 0; ++j) dst[j] = f(src[j]);
  }
  const __m256 va = _mm256_set1_ps(a), vb = _mm256_set1_ps(b), zero = _mm256_setzero_ps();
  for (; j + 8 <= count; j += 8) {
    __m256 v = _mm256_loadu_ps(src + j);
    if (affine) v = _mm256_fmadd_ps(va, v, vb);
    if (relu) v = _mm256_max_ps(zero, v);
    if (stream) {
      _mm_stream_ps(dst + j, _mm256_castps256_ps128(v));
      _mm_stream_ps(dst + j + 4, _mm256_extractf128_ps(v, 1));
    } else {
      _mm256_storeu_ps(dst + j, v);
    }
  }
  for (; j < count; ++j) dst[j] = f(src[j]);
}

int64_t TilePositions(int kg) {
  return std::max<int64_t>(kSgemmNr,
                           std::min(kMaxTilePositions, kTileBytes / int64_t(sizeof(float)) / kg) / kSgemmNr * kSgemmNr);
}

// What one call allocates, from the shape alone: per taking-part thread a slab, an offset table
// and a tile (the C tile of Run, the dy^T tile of RunWeight); per call the packed weights (Run)
// or the partial dw copies (RunWeight). The kernels grow their buffers to exactly these sizes.
struct Workspace {
  int64_t slab_floats = 0, offsets = 0, tile_floats = 0;  // per thread
  int64_t call_floats = 0;                                // per call
  int64_t chunks = 1;                                     // parallel chunks: at most this many threads

  int64_t Bytes(int threads) const {
    const int64_t per_thread = int64_t(sizeof(float)) * (slab_floats + tile_floats) + int64_t(sizeof(int64_t)) * offsets;
    return int64_t(sizeof(float)) * call_floats + std::min<int64_t>(std::max(1, threads), chunks) * per_thread;
  }
};

Workspace RunWorkspace(const Problem& pb, const Tiling& tiling) {
  int64_t packed_total = 0;
  Workspace ws;
  for (const PhaseRef& ph : Phases(pb, &packed_total)) ws.offsets = std::max(ws.offsets, std::max<int64_t>(1, ph.k_rows));
  ws.slab_floats = SlabLayout::MaxFloats(pb, tiling);
  ws.tile_floats = int64_t(pb.kg) * TilePositions(pb.kg);
  ws.call_floats = packed_total * pb.groups;
  ws.chunks = tiling.items;
  return ws;
}

void Run(const Problem& pb, const float* x, const float* w, const Epilogue<float>& epilogue, float* y) {
  const Dim& D = pb.dims[0];
  const Dim& H = pb.dims[1];
  const Dim& W = pb.dims[2];
  const int cg = pb.cg, kg = pb.kg;
  const Tiling tiling = MakeTiling(pb);
  const int64_t tile_positions = TilePositions(kg);

  // Weights: one packed A (kg x K) per group and phase, K ordered (c, td, th, tw).
  int64_t packed_total = 0;
  const std::vector<PhaseRef> phases = Phases(pb, &packed_total);
  // Written straight in the micro-kernel's panel layout (sgemm_avx2.h: panels of 4 rows
  // interleaved per k, rows past kg zero), no dense copy.
  std::vector<float> packed(size_t(packed_total * pb.groups), 0.0f);
  for (int gi = 0; gi < pb.groups; ++gi) {
    for (const PhaseRef& ph : phases) {
      const DimPhase& pd = D.phases[ph.a];
      const DimPhase& phh = H.phases[ph.b];
      const DimPhase& pw = W.phases[ph.e];
      float* a = packed.data() + gi * packed_total + ph.packed_offset;
      for (int kk = 0; kk < kg; ++kk) {
        float* panel = a + int64_t(kk / kSgemmMr) * kSgemmMr * ph.k_rows + kk % kSgemmMr;
        int64_t p = 0;
        for (int c = 0; c < cg; ++c) {
          for (int td : pd.taps) {
            for (int th : phh.taps) {
              for (int tw : pw.taps) panel[kSgemmMr * p++] = WeightAt(pb, w, gi, kk, c, td, th, tw);
            }
          }
        }
      }
    }
  }
  const int64_t y_plane = int64_t(H.y_extent) * W.y_extent;
  const int64_t y_volume = int64_t(D.y_extent) * y_plane;
  const int k_total = kg * pb.groups;
  const bool stream = int64_t(pb.n) * k_total * y_volume * int64_t(sizeof(float)) >= kStreamOutputBytes;
  const bool affine = epilogue.bias || epilogue.scale || epilogue.shift;

  const Workspace ws = RunWorkspace(pb, tiling);
  ParallelFor(0, int(tiling.items), 1, [&](int item_begin, int item_end) {
    thread_local std::vector<float> c_buffer;
    float* c_tile = ThreadBuffer(&c_buffer, size_t(ws.tile_floats));
    SlabItem::Reserve(ws.slab_floats, ws.offsets);
    SlabItem it(pb, tiling, x);
    for (int item = item_begin; item < item_end; ++item) {
      it.Begin(item);
      for (int md = it.m0_d; md < it.m1_d; ++md) {
        it.LoadPlanes(md);
        for (const PhaseRef& ph : phases) {
          const DimPhase& pd = D.phases[ph.a];
          const DimPhase& phh = H.phases[ph.b];
          const DimPhase& pw = W.phases[ph.e];
          if (md >= pd.count) continue;
          const int vh = std::min(it.m1_h, phh.count) - it.m0_h, vw = std::min(it.m1_w, pw.count) - it.m0_w;
          if (vh <= 0 || vw <= 0) continue;
          const int64_t* offsets = it.Offsets(ph, md);
          const float* a_packed = packed.data() + it.gi * packed_total + ph.packed_offset;
          const int ew = it.ew;
          const int64_t total = int64_t(vh - 1) * ew + vw;
          // The GEMMs cover total rounded up to whole 24-wide register blocks (the extra positions
          // read the slab's junk columns or its zeroed tail and are never stored), so no block
          // takes the slow edge path; equal lengths rather than a short last one.
          const int64_t gemm_total = (total + kSgemmNr - 1) / kSgemmNr * kSgemmNr;
          const int64_t pieces = (gemm_total + tile_positions - 1) / tile_positions;
          const int64_t step = (gemm_total / pieces + kSgemmNr - 1) / kSgemmNr * kSgemmNr;
          float* y_base = y + (int64_t(it.ni) * k_total + int64_t(it.gi) * kg) * y_volume +
                          int64_t(pd.y_first + md * pd.y_step) * y_plane;
          for (int64_t q0 = 0; q0 < total; q0 += step) {
            const int64_t len = std::min(step, gemm_total - q0);
            const int64_t stored_end = std::min(q0 + len, total);
            SgemmOffsetB(kg, int(len), int(ph.k_rows), a_packed, it.slab + q0, offsets, false, c_tile, len);
            // Contiguous output rows get the epilogue while they are copied out (one pass less).
            const bool fused = pw.y_step == 1;
            if (!fused) epilogue.Apply(it.gi * kg, kg, int(stored_end - q0), len, c_tile);
            // Scatter the valid positions (column < vw) of each slab row of the tile.
            for (int64_t q = q0; q < stored_end;) {
              const int lh = int(q / ew), lw = int(q % ew);
              const int64_t row_end = std::min(stored_end, int64_t(lh) * ew + ew);
              const int valid = int(std::max<int64_t>(0, std::min<int64_t>(row_end, int64_t(lh) * ew + vw) - q));
              if (valid > 0) {
                const int yh = phh.y_first + (it.m0_h + lh) * phh.y_step;
                const int yw0 = pw.y_first + (it.m0_w + lw) * pw.y_step;
                for (int kk = 0; kk < kg; ++kk) {
                  const float* src = c_tile + kk * len + (q - q0);
                  float* dst = y_base + kk * y_volume + int64_t(yh) * W.y_extent + yw0;
                  if (fused) {
                    const int k = it.gi * kg + kk;
                    const float a = epilogue.scale ? epilogue.scale[k] : 1.0f;
                    const float b = (epilogue.bias ? epilogue.bias[k] : 0.0f) + (epilogue.shift ? epilogue.shift[k] : 0.0f);
                    StoreRow(src, valid, affine, a, b, epilogue.relu, stream, dst);
                  } else if (pw.y_step == 2 && W.phases.size() == 2) {
                    // Windows cover outputs [m, m + 8) of both phases, all inside this item.
                    StoreStride2(src, valid, pw.y_first, W.y_extent - (yw0 - pw.y_first), dst - pw.y_first);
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
    if (stream) _mm_sfence();  // the streamed rows are visible once the chunk is done
  });
}

// Backward-weight: dw^T (K x kg) = slab rows (K x positions) * dy^T (positions x kg), positions
// in tiles of kWeightTile so a 16-column block of dy^T (16 KB) stays in L1 while every K row
// streams past it.
constexpr int64_t kWeightTile = 256;
constexpr int kWeightNr = 16;  // columns (output channels) per micro-kernel call: 2 AVX registers
constexpr int kWeightMr = 6;   // K rows per call: 6 x 2 accumulators + 2 B + 1 broadcast registers
// Items are reduced in this many fixed chunks (partial dw each), then summed in chunk order.
constexpr int kWeightChunks = 8;

// out[i][0..16) += sum_p rows[i][p] * bt[p][0..16) for i < MR; rows[i] = slab + offsets[i].
template <int MR>
__attribute__((target("avx2,fma"))) void WeightKernel(int len, const float* slab, const int64_t* offsets,
                                                      const float* bt, int64_t ldb, float* out, int64_t ldo) {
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
    _mm256_storeu_ps(o, _mm256_add_ps(acc[i][0], _mm256_loadu_ps(o)));
    _mm256_storeu_ps(o + 8, _mm256_add_ps(acc[i][1], _mm256_loadu_ps(o + 8)));
  }
}

void WeightRows(int rows, int len, const float* slab, const int64_t* offsets, const float* bt, int64_t ldb,
                float* out, int64_t ldo) {
  int r = 0;
  for (; r + kWeightMr <= rows; r += kWeightMr) {
    WeightKernel<kWeightMr>(len, slab, offsets + r, bt, ldb, out + r * ldo, ldo);
  }
  switch (rows - r) {
    case 5: WeightKernel<5>(len, slab, offsets + r, bt, ldb, out + r * ldo, ldo); break;
    case 4: WeightKernel<4>(len, slab, offsets + r, bt, ldb, out + r * ldo, ldo); break;
    case 3: WeightKernel<3>(len, slab, offsets + r, bt, ldb, out + r * ldo, ldo); break;
    case 2: WeightKernel<2>(len, slab, offsets + r, bt, ldb, out + r * ldo, ldo); break;
    case 1: WeightKernel<1>(len, slab, offsets + r, bt, ldb, out + r * ldo, ldo); break;
    default: break;
  }
}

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
  std::vector<float> partial(size_t(int64_t(chunks) * pb.groups * part_size), 0.0f);
  const int64_t y_plane = int64_t(H.y_extent) * W.y_extent;
  const int64_t y_volume = int64_t(D.y_extent) * y_plane;
  const int k_total = kg * pb.groups;

  const Workspace ws = WeightWorkspace(pb, tiling);
  ParallelFor(0, chunks, 1, [&](int chunk_begin, int chunk_end) {
    thread_local std::vector<float> bt_buffer;
    float* bt = ThreadBuffer(&bt_buffer, size_t(ws.tile_floats));
    SlabItem::Reserve(ws.slab_floats, ws.offsets);
    SlabItem it(pb, tiling, x);
    for (int chunk = chunk_begin; chunk < chunk_end; ++chunk) {
      const int64_t item_begin = tiling.items * chunk / chunks, item_end = tiling.items * (chunk + 1) / chunks;
      for (int64_t item = item_begin; item < item_end; ++item) {
        it.Begin(int(item));
        float* part = partial.data() + (int64_t(chunk) * pb.groups + it.gi) * part_size;
        const int vh = it.m1_h - it.m0_h, vw = it.m1_w - it.m0_w, ew = it.ew;
        const int64_t total = int64_t(vh - 1) * ew + vw;
        for (int md = it.m0_d; md < it.m1_d; ++md) {
          it.LoadPlanes(md);
          const int64_t* offsets = it.Offsets(ph, md);
          const float* dy_plane = dy + (int64_t(it.ni) * k_total + int64_t(it.gi) * kg) * y_volume + md * y_plane;
          for (int64_t q0 = 0; q0 < total; q0 += kWeightTile) {
            const int64_t len = std::min(kWeightTile, total - q0);
            // dy^T of the tile; junk positions (slab columns >= vw) and padded channels are zero.
            std::fill(bt, bt + len * kg_pad, 0.0f);
            for (int64_t q = q0; q < q0 + len;) {
              const int lh = int(q / ew), lw = int(q % ew);
              const int64_t row_end = std::min(q0 + len, int64_t(lh) * ew + ew);
              const int valid = int(std::max<int64_t>(0, std::min<int64_t>(row_end, int64_t(lh) * ew + vw) - q));
              const float* src = dy_plane + int64_t(it.m0_h + lh) * W.y_extent + it.m0_w + lw;
              float* dst = bt + (q - q0) * kg_pad;
              for (int kk = 0; kk < kg; ++kk) {
                const float* s = src + kk * y_volume;
                for (int j = 0; j < valid; ++j) dst[j * kg_pad + kk] = s[j];
              }
              q = row_end;
            }
            for (int cb = 0; cb < kg_pad; cb += kWeightNr) {
              WeightRows(int(k_rows), int(len), it.slab + q0, offsets, bt + cb, kg_pad, part + cb, kg_pad);
            }
          }
        }
      }
    }
  });
  // dw[g][kk][row] = sum of the chunks' partials in chunk order.
  ParallelFor(0, k_total, 1, [&](int k_begin, int k_end) {
    for (int k = k_begin; k < k_end; ++k) {
      const int gi = k / kg, kk = k % kg;
      float* out = dw + int64_t(k) * k_rows;
      for (int64_t row = 0; row < k_rows; ++row) {
        float sum = 0.0f;
        for (int chunk = 0; chunk < chunks; ++chunk) {
          sum += partial[size_t((int64_t(chunk) * pb.groups + gi) * part_size + row * kg_pad + kk)];
        }
        out[row] = sum;
      }
    }
  });
}

}  // namespace

bool SlabAvailable() { return HasAvx2Fma(); }

namespace {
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
}  // namespace

void SlabConvForward(const Conv3dShape& s, const float* x, const float* w, const Epilogue<float>& epilogue,
                     float* y) {
  Run(ForwardProblem(s), x, w, epilogue, y);
}

void SlabConvBackwardWeight(const Conv3dShape& s, const float* dy, const float* x, float* dw) {
  RunWeight(ForwardProblem(s), dy, x, dw);
}

namespace {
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
}  // namespace

void SlabConvBackwardData(const Conv3dShape& s, const float* dy, const float* w, const Epilogue<float>& epilogue,
                          float* dx) {
  Run(AdjointProblem(s), dy, w, epilogue, dx);
}

int64_t SlabWorkspaceBytes(const Conv3dShape& s, ConvPass pass, int threads) {
  const Problem pb = pass == ConvPass::kBackwardData ? AdjointProblem(s) : ForwardProblem(s);
  const Tiling tiling = MakeTiling(pb);
  return (pass == ConvPass::kBackwardWeight ? WeightWorkspace(pb, tiling) : RunWorkspace(pb, tiling)).Bytes(threads);
}

}  // namespace stereo::nn::kernels::internal
