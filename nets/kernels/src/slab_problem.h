// The slab engine's pieces shared by its drivers (conv_slab.cc: forward and backward-data;
// conv_slab_weight.cc: backward-weight): how a convolution is described per dimension, split into
// work items, and how one item's input region is copied into a zero-padded per-thread slab.
// See conv_slab.h for the method.
#pragma once

#include <algorithm>
#include <cstdint>
#include <vector>

#include "conv_internal.h"

namespace stereo::nn::kernels::internal::slab {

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

// A whole problem: y (k_total channels) from x (c_total channels) in groups.
struct Problem {
  int n = 1, groups = 1, cg = 1, kg = 1;  // cg: input channels per group, kg: outputs per group
  Dim dims[3];                            // d, h, w
  int kt = 1, kr = 1, ks = 1;             // kernel extents (weight tap layout)
  // Weight layout: false = [groups*kg][cg][taps] (conv), true = [groups*cg][kg][taps] (adjoint).
  bool input_major = false;
};

// Forward conv along one dimension: one phase with every tap.
Dim ConvDim(int in, int out, int kernel, int stride, int pad, int dilation);
// Backward data of a conv (conv input extent conv_in, output conv_out) along one dimension: one
// phase per output residue class, with the taps whose input index is exact.
Dim AdjointDim(int conv_in, int conv_out, int kernel, int stride, int pad, int dilation);
// y = conv(x, w) and dx = conv^T(dy) of a shape as problems.
Problem ForwardProblem(const Conv3dShape& s);
Problem AdjointProblem(const Conv3dShape& s);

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

inline int64_t Mod(int64_t a, int64_t m) { return ((a % m) + m) % m; }

// The fixed split of a problem into work items: (image, group, depth chunk, row block, column
// block) tiles of the output index space m, sized so one item's slab is about kSlabBytes.
struct Tiling {
  int tile_w = 1, tile_h = 1, chunk_d = 1;
  int blocks_w = 1, blocks_h = 1, d_chunks = 1;
  int64_t items = 1;
};

Tiling MakeTiling(const Problem& pb);

// One group-and-phase sub-convolution: taps of each dimension's phase, K = cg * taps rows.
struct PhaseRef {
  int a, b, e;             // phase index in dims d, h, w
  int64_t k_rows;          // cg * taps of this phase
  int64_t packed_offset;   // of its packed weights within one group's block
};

// Every (d, h, w) phase combination of a problem; *packed_total = floats of one group's packed
// weights over all of them.
std::vector<PhaseRef> Phases(const Problem& pb, int64_t* packed_total);

// Slab geometry of a tile whose output index ranges start at m0_w / m0_h and are len_w / len_h
// long. Layout: [c][ring slot][residue h][residue w][eh][ew], then a zeroed tail.
struct SlabLayout {
  int eh = 1, ew = 1;
  int z = 0;  // padding columns shared by consecutive rows (see Make)
  int base_h = 0, base_w = 0;  // input row / column of slab row / column 0
  int64_t grid = 1, plane_stride = 1, c_stride = 1;
  int64_t floats = 0;  // cg planes of the ring
  int64_t tail = 0;    // zeroed floats after them

  static SlabLayout Make(const Problem& pb, const Tiling& tiling, int m0_h, int len_h, int m0_w, int len_w);
  // The largest slab of any tile: the tile shapes are the full one and the short last row / column
  // blocks.
  static int64_t MaxFloats(const Problem& pb, const Tiling& tiling);
};

// Per-thread state of one work item: its output ranges, the slab with the ring of input planes,
// and the B-row offset table of a phase.
class SlabItem {
 public:
  SlabItem(const Problem& pb, const Tiling& tiling, const float* x);

  // Sets up item `item` of the tiling (output ranges, slab layout); the ring starts empty.
  void Begin(int item);
  // Makes the ring hold every input plane that output plane md reads.
  void LoadPlanes(int md);
  // Offset table (k_rows entries, order (c, td, th, tw)) of one phase at output plane md, in
  // table 0 or 1 (two phases computed side by side need one each).
  const int64_t* Offsets(const PhaseRef& ph, int md, int table = 0);
  // Grows this thread's slab and offset tables once to what every item of the call needs (the
  // second table only where a pass uses it).
  static void Reserve(int64_t slab_floats, int64_t offsets, int64_t second_offsets = 0);

  // The slab as a ring of rows instead of LoadPlanes' whole planes, for a pass that computes the
  // item's output rows in order: each residue keeps the qmax_h + 1 slab rows one output row reads
  // and the next row's new one, so the ring (first conv: 3 channels x 4 residues x 3 rows x 272
  // floats, 39 KB, instead of a 111 KB slab) stays in L1 and its 64-byte aligned rows are written
  // with whole-line stores. Possible for a one-plane ring (depth span 1), a width stride of 2 with
  // both residue classes kept (FillRows splits each row) and every height residue kept (rows in
  // input order r = uh * rcount + residue are input rows base + r).
  bool CanRing() const { return RingPossible(pb_); }
  static bool RingPossible(const Problem& pb);
  // Offset-table entries the ring layout of a phase with k_rows rows needs (RingOffsets keeps one
  // table per ring row), 0 where the problem never runs over a ring.
  static int64_t RingOffsetEntries(const Problem& pb, int64_t k_rows);
  // Switches the item (after Begin) to the ring layout; false (layout unchanged) where the slab
  // buffer Begin sized cannot hold it (items of one or two output rows).
  bool BeginRing();
  // Rows (in input order) that output rows 0..lh of the item read: [0, RowsRead(lh)).
  int RowsRead(int lh) const;
  // Writes rows [r_begin, r_end) of every channel of the plane output plane md reads into their
  // ring rows (which output rows before the first one reading them no longer need).
  void FillRows(int md, int r_begin, int r_end);
  // Offset table of output row lh in the ring (relative to slab). The tables repeat with the ring's
  // period: those of the item's first rows are computed (rows 0..ring - 1, called in order) and
  // kept for the later ones (their integer divisions cost ~2-3 % of the first conv's time).
  const int64_t* RingOffsets(const PhaseRef& ph, int lh);

  int ni = 0, gi = 0, m0_d = 0, m1_d = 0, m0_h = 0, m1_h = 0, m0_w = 0, m1_w = 0, eh = 1, ew = 1;
  float* slab = nullptr;

 private:
  static std::vector<float>& SlabBuffer();
  static std::vector<int64_t>& OffsetBuffer(int table);
  // Copies input plane id (all channels of the group) into ring slot `slot`, zeros outside.
  void FillPlane(int slot, int id);
  // FillPlane's rows of one channel when the width stride is 2 and both residue classes are kept;
  // the same rows of next_plane (the next channel; nullable) are prefetched.
  void FillStride2Columns(const float* src_plane, const float* next_plane, float* dst);
  // Its row r (input order).
  void FillStride2Row(const float* src_plane, const float* next_plane, float* dst, int r);

  const Problem& pb_;
  const Tiling& tiling_;
  const float* x_;
  std::vector<char> d_used_;
  std::vector<int> held_;
  int64_t grid_ = 1, plane_stride_ = 1, c_stride_ = 1;
  int base_h_ = 0, base_w_ = 0;
  int ring_ = 0;  // slab rows per residue in the ring layout (BeginRing), 0: whole planes
  int64_t ring_row_ = 0;  // floats from one ring row to the next
  int64_t slab_floats_ = 0;  // of the slab buffer from slab on, as Begin sized it
  const float* x_group_ = nullptr;
};

// What one call allocates, from the shape alone: per taking-part thread a slab, an offset table
// and a tile (the C tile of Run, the dy^T tile of RunWeight); per call the packed weights (Run)
// or the partial dw copies (RunWeight). The kernels grow their buffers to exactly these sizes.
struct Workspace {
  int64_t slab_floats = 0, offsets = 0, tile_floats = 0;  // per thread (offsets: both tables)
  int64_t call_floats = 0;                                // per call
  int64_t chunks = 1;                                     // parallel chunks: at most this many threads

  int64_t Bytes(int threads) const {
    const int64_t per_thread = int64_t(sizeof(float)) * (slab_floats + tile_floats) + int64_t(sizeof(int64_t)) * offsets;
    return int64_t(sizeof(float)) * call_floats + std::min<int64_t>(std::max(1, threads), chunks) * per_thread;
  }
};

// The backward-weight pass's workspace (conv_slab_weight.cc).
Workspace WeightWorkspace(const Problem& pb, const Tiling& tiling);

}  // namespace stereo::nn::kernels::internal::slab
