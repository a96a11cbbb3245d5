// Forward and backward-data float convolutions on the slab engine (see conv_slab.h): packed
// weights, one GEMM per tile and phase straight from the slab, outputs scattered with the epilogue.
#include "conv_slab.h"

#include <immintrin.h>

#include <algorithm>
#include <cassert>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <memory>
#include <vector>

#include "sgemm_avx2.h"
#include "slab_problem.h"
#include "stereo/base/parallel.h"

namespace stereo::nn::kernels::internal {
namespace slab {
namespace {

// Output positions per GEMM call (a multiple of the 24-wide register block); the C tile is at most
// kTileBytes so it stays in L2 next to the slab's hot rows.
constexpr int64_t kMaxTilePositions = 1008;
constexpr int64_t kTileBytes = int64_t(256) << 10;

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

// True when a phase's output rows (vw valid of ew slab columns, K = k_rows) are better computed one
// GEMM per row straight into y (SgemmOffsetBStore) than as a C tile over whole slab rows that is
// copied out: the rows are contiguous in y, not streamed (non-temporal stores stay with StoreRow),
// the AVX-512 kernel runs, rounding each row up to whole 16-lane vectors wastes at most ~1/8 more
// lanes than the tile's junk columns do, and either K is one k block (the copy costs as much as a
// sizeable part of the GEMM) or the row is wide enough that few of its column blocks are narrower
// than 48 (measured: 64-wide rows of a K = 864 conv run ~2 % slower per row than as a tile).
bool DirectRows(int y_step, int vw, int ew, int64_t k_rows, bool stream) {
  return y_step == 1 && !stream && UseAvx512Sgemm() && (vw + 15) / 16 * 16 <= ew + ew / 8 &&
         (k_rows <= kSgemmKc || vw >= 96);
}

// True when the two residue classes of a stride-2 output width (backward-data / transposed conv)
// are computed side by side, tile by tile, and written into y interleaved by StorePair: every
// 64-byte line of y is written once with whole-vector (streamed, for large outputs) stores,
// instead of twice by StoreStride2 reading it back. AVX-512 kernels only.
bool PairedWidthPhases(const Problem& pb) {
  const Dim& W = pb.dims[2];
  return UseAvx512Sgemm() && W.phases.size() == 2 && W.phases[0].y_step == 2 && W.phases[0].y_first == 0 &&
         W.phases[1].y_first == 1;
}

// dst[2j] = even[j] for j < n_even and dst[2j + 1] = odd[j] for j < n_odd (n_odd <= n_even <=
// n_odd + 1): two stride-2 phases of an output row interleaved. stream: non-temporal stores for
// the 64-byte-aligned whole vectors (visible to other threads after an sfence).
__attribute__((target("avx512f"))) void StorePair(const float* even, const float* odd, int n_even, int n_odd,
                                                  bool stream, float* dst) {
  int j = 0;
  stream = stream && (reinterpret_cast<uintptr_t>(dst) & 7) == 0;  // else no pair is ever aligned
  for (; stream && j < n_odd && (reinterpret_cast<uintptr_t>(dst + 2 * j) & 63) != 0; ++j) {
    dst[2 * j] = even[j], dst[2 * j + 1] = odd[j];
  }
  const __m512i lo = _mm512_setr_epi32(0, 16, 1, 17, 2, 18, 3, 19, 4, 20, 5, 21, 6, 22, 7, 23);
  const __m512i hi = _mm512_setr_epi32(8, 24, 9, 25, 10, 26, 11, 27, 12, 28, 13, 29, 14, 30, 15, 31);
  for (; j + 16 <= n_odd; j += 16) {
    const __m512 e = _mm512_loadu_ps(even + j), o = _mm512_loadu_ps(odd + j);
    const __m512 first = _mm512_permutex2var_ps(e, lo, o), second = _mm512_permutex2var_ps(e, hi, o);
    if (stream) {
      _mm512_stream_ps(dst + 2 * j, first);
      _mm512_stream_ps(dst + 2 * j + 16, second);
    } else {
      _mm512_storeu_ps(dst + 2 * j, first);
      _mm512_storeu_ps(dst + 2 * j + 16, second);
    }
  }
  for (; j < n_odd; ++j) dst[2 * j] = even[j], dst[2 * j + 1] = odd[j];
  for (; j < n_even; ++j) dst[2 * j] = even[j];
}

int64_t TilePositions(int kg) {
  return std::max<int64_t>(kSgemmNr,
                           std::min(kMaxTilePositions, kTileBytes / int64_t(sizeof(float)) / kg) / kSgemmNr * kSgemmNr);
}

Workspace RunWorkspace(const Problem& pb, const Tiling& tiling) {
  int64_t packed_total = 0;
  Workspace ws;
  const std::vector<PhaseRef> phases = Phases(pb, &packed_total);
  for (const PhaseRef& ph : phases) ws.offsets = std::max(ws.offsets, std::max<int64_t>(1, ph.k_rows));
  if (!pb.input_major && phases.size() == 1) {  // the ring layout's tables (see Run)
    ws.offsets = std::max(ws.offsets, SlabItem::RingOffsetEntries(pb, phases[0].k_rows));
  }
  ws.slab_floats = SlabLayout::MaxFloats(pb, tiling);
  ws.tile_floats = int64_t(pb.kg) * TilePositions(pb.kg);
  if (PairedWidthPhases(pb)) ws.offsets *= 2, ws.tile_floats *= 2;  // a second table and C tile
  ws.call_floats = packed_total * pb.groups + 2 * int64_t(pb.kg) * pb.groups;  // + Run's row_scale, row_shift
  ws.chunks = tiling.items;
  return ws;
}

// The packed A of one phase of an input-major (backward-data / transposed) problem, in the
// micro-kernel's panel layout: a[(kk / Mr) * Mr * K + p * Mr + kk % Mr] = weight of output kk at
// K index p = (c, td, th, tw) of the phase's taps, w[((gi * cg + c) * kg + kk) * taps + tap].
// The phase's taps as flat indices once, then per input channel the Mr output rows of a panel,
// which are consecutive weight rows in this layout; panel rows past kg are left as they are
// (zeroed by the caller).
void PackInputMajorPhase(const Problem& pb, const float* w, int gi, const PhaseRef& ph, float* a) {
  std::vector<int> taps;
  for (int td : pb.dims[0].phases[ph.a].taps) {
    for (int th : pb.dims[1].phases[ph.b].taps) {
      for (int tw : pb.dims[2].phases[ph.e].taps) taps.push_back((td * pb.kr + th) * pb.ks + tw);
    }
  }
  const int kg = pb.kg, nt = int(taps.size());
  const int64_t taps_total = int64_t(pb.kt) * pb.kr * pb.ks;
  for (int k0 = 0; k0 < kg; k0 += kSgemmMr) {
    const int rows = std::min(kSgemmMr, kg - k0);
    float* panel = a + int64_t(k0 / kSgemmMr) * kSgemmMr * ph.k_rows;
    for (int c = 0; c < pb.cg; ++c) {
      // Weight rows of (gi, c, k0 + r): [groups * cg][kg][taps].
      const float* src = w + ((int64_t(gi) * pb.cg + c) * kg + k0) * taps_total;
      float* dst = panel + int64_t(c) * nt * kSgemmMr;
      for (int t = 0; t < nt; ++t) {
        for (int r = 0; r < rows; ++r) dst[t * kSgemmMr + r] = src[r * taps_total + taps[size_t(t)]];
      }
    }
  }
}

void Run(const Problem& pb, const float* x, const float* w, const Epilogue<float>& epilogue, float* y) {
  const Dim& D = pb.dims[0];
  const Dim& H = pb.dims[1];
  const Dim& W = pb.dims[2];
  const int kg = pb.kg;
  const Tiling tiling = MakeTiling(pb);
  const int64_t tile_positions = TilePositions(kg);

  // Weights: one packed A (kg x K) per group and phase, K ordered (c, td, th, tw).
  int64_t packed_total = 0;
  const std::vector<PhaseRef> phases = Phases(pb, &packed_total);
  // Written straight in the micro-kernel's panel layout (sgemm_avx2.h: panels of 4 rows
  // interleaved per k, rows past kg zero), no dense copy. Zeroed first only where kg leaves
  // padding rows (every other float is written below).
  const size_t packed_size = size_t(packed_total * pb.groups);
  std::unique_ptr<float[]> packed_buffer(packed_size > 0 ? new float[packed_size] : nullptr);
  float* const packed = packed_buffer.get();
  if (kg % kSgemmMr != 0) std::fill(packed, packed + packed_size, 0.0f);
  for (int gi = 0; gi < pb.groups; ++gi) {
    for (const PhaseRef& ph : phases) {
      float* a = packed + gi * packed_total + ph.packed_offset;
      if (!pb.input_major) {
        // A forward problem has one phase with every tap in weight order, so K is a contiguous
        // weight row: a strided copy instead of an index computation per weight.
        for (int kk = 0; kk < kg; ++kk) {
          float* panel = a + int64_t(kk / kSgemmMr) * kSgemmMr * ph.k_rows + kk % kSgemmMr;
          const float* row = w + (int64_t(gi) * kg + kk) * ph.k_rows;
          for (int64_t p = 0; p < ph.k_rows; ++p) panel[kSgemmMr * p] = row[p];
        }
        continue;
      }
      PackInputMajorPhase(pb, w, gi, ph, a);
    }
  }
  const int64_t y_plane = int64_t(H.y_extent) * W.y_extent;
  const int64_t y_volume = int64_t(D.y_extent) * y_plane;
  const int k_total = kg * pb.groups;
  const bool stream = int64_t(pb.n) * k_total * y_volume * int64_t(sizeof(float)) >= kStreamOutputBytes;
  const bool affine = epilogue.bias || epilogue.scale || epilogue.shift;

  // Per output channel, the factors StoreRow applies (as it computes them), for the GEMMs that
  // store straight into y.
  std::vector<float> row_scale(static_cast<size_t>(k_total)), row_shift(static_cast<size_t>(k_total));
  for (int k = 0; k < k_total; ++k) {
    row_scale[size_t(k)] = epilogue.scale ? epilogue.scale[k] : 1.0f;
    row_shift[size_t(k)] = (epilogue.bias ? epilogue.bias[k] : 0.0f) + (epilogue.shift ? epilogue.shift[k] : 0.0f);
  }

  const Workspace ws = RunWorkspace(pb, tiling);
  const bool paired = PairedWidthPhases(pb);
  ParallelFor(0, int(tiling.items), 1, [&](int item_begin, int item_end) {
    thread_local std::vector<float> c_buffer;
    float* c_tile = ThreadBuffer(&c_buffer, size_t(ws.tile_floats));
    SlabItem::Reserve(ws.slab_floats, paired ? ws.offsets / 2 : ws.offsets, paired ? ws.offsets / 2 : 0);
    SlabItem it(pb, tiling, x);
    for (int item = item_begin; item < item_end; ++item) {
      it.Begin(item);
      // The first conv's layout: its one phase's rows go straight into y, in order, over a ring of
      // slab rows that each row tops up for the next one (see below).
      const bool ring = !pb.input_major && phases.size() == 1 && it.CanRing() &&
                        DirectRows(W.phases[0].y_step, std::min(it.m1_w, W.phases[0].count) - it.m0_w, it.ew,
                                   phases[0].k_rows, stream) &&
                        it.BeginRing();
      for (int md = it.m0_d; md < it.m1_d; ++md) {
        if (!ring) it.LoadPlanes(md);
        for (size_t pi = 0; pi < phases.size(); ++pi) {
          const PhaseRef& ph = phases[pi];
          const DimPhase& pd = D.phases[ph.a];
          const DimPhase& phh = H.phases[ph.b];
          const DimPhase& pw = W.phases[ph.e];
          if (md >= pd.count) continue;
          const int vh = std::min(it.m1_h, phh.count) - it.m0_h, vw = std::min(it.m1_w, pw.count) - it.m0_w;
          if (vh <= 0 || vw <= 0) continue;
          // Paired: phase e = 1 (the next one in the list, e varies fastest) is computed together
          // with its e = 0 partner; it has no columns the partner lacks (count_1 <= count_0).
          if (paired && ph.e == 1) continue;
          const PhaseRef* odd_ph = paired ? &phases[pi + 1] : nullptr;
          const int odd_vw = paired ? std::min(it.m1_w, W.phases[1].count) - it.m0_w : 0;
          const int64_t* offsets = it.Offsets(ph, md);
          const float* a_packed = packed + it.gi * packed_total + ph.packed_offset;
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
          if (DirectRows(pw.y_step, vw, ew, ph.k_rows, stream)) {
            // One GEMM per output row, written into y with the epilogue applied in the registers:
            // no C tile, no copy pass (what dominates when K is small, e.g. 27 for a 3-channel 3x3).
            StoreEpilogue store;
            if (affine) {
              // Without a scale the factors are 1: the kernel then adds the shift (same bits).
              if (epilogue.scale != nullptr) store.scale = row_scale.data() + it.gi * kg;
              store.shift = row_shift.data() + it.gi * kg;
            }
            store.relu = epilogue.relu;
            for (int lh = 0; lh < vh; ++lh) {
              const int yh = phh.y_first + (it.m0_h + lh) * phh.y_step;
              float* y_row = y_base + int64_t(yh) * W.y_extent + pw.y_first + it.m0_w;
              if (ring) {
                // The ring rows output row lh + 1 adds are written before row lh's GEMM (which does
                // not read them), so that none of the fill's stores is still in flight when a GEMM
                // loads its B rows.
                if (lh == 0) it.FillRows(md, 0, it.RowsRead(0));
                if (lh + 1 < vh) it.FillRows(md, it.RowsRead(lh), it.RowsRead(lh + 1));
                SgemmOffsetBStore(kg, vw, int(ph.k_rows), a_packed, it.slab, it.RingOffsets(ph, lh), store, y_row,
                                  y_volume);
                continue;
              }
              SgemmOffsetBStore(kg, vw, int(ph.k_rows), a_packed, it.slab + int64_t(lh) * ew, offsets, store, y_row,
                                y_volume);
            }
            continue;
          }
          assert(!ring);  // the ring is filled only by the direct rows above
          if (odd_ph != nullptr && odd_vw > 0) {
            // Both width phases over the same tile positions (the odd one reads its own taps of
            // the same slab; positions past its last column are junk, never stored), then one
            // interleaved store.
            const int64_t* odd_offsets = it.Offsets(*odd_ph, md, 1);
            const float* odd_packed = packed + it.gi * packed_total + odd_ph->packed_offset;
            float* odd_tile = c_tile + ws.tile_floats / 2;
            for (int64_t q0 = 0; q0 < total; q0 += step) {
              const int64_t len = std::min(step, gemm_total - q0);
              const int64_t stored_end = std::min(q0 + len, total);
              SgemmOffsetB(kg, int(len), int(ph.k_rows), a_packed, it.slab + q0, offsets, false, c_tile, len);
              SgemmOffsetB(kg, int(len), int(odd_ph->k_rows), odd_packed, it.slab + q0, odd_offsets, false, odd_tile,
                           len);
              epilogue.Apply(it.gi * kg, kg, int(stored_end - q0), len, c_tile);
              epilogue.Apply(it.gi * kg, kg, int(stored_end - q0), len, odd_tile);
              for (int64_t q = q0; q < stored_end;) {
                const int lh = int(q / ew), lw = int(q % ew);
                const int64_t row_end = std::min(stored_end, int64_t(lh) * ew + ew);
                const auto valid = [&](int cols) {
                  return int(std::max<int64_t>(0, std::min<int64_t>(row_end, int64_t(lh) * ew + cols) - q));
                };
                const int n_even = valid(vw), n_odd = valid(odd_vw);
                if (n_even > 0) {
                  const int yh = phh.y_first + (it.m0_h + lh) * phh.y_step;
                  for (int kk = 0; kk < kg; ++kk) {
                    StorePair(c_tile + kk * len + (q - q0), odd_tile + kk * len + (q - q0), n_even, n_odd, stream,
                              y_base + kk * y_volume + int64_t(yh) * W.y_extent + 2 * int64_t(it.m0_w + lw));
                  }
                }
                q = row_end;
              }
            }
            continue;
          }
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

}  // namespace
}  // namespace slab

bool SlabAvailable() { return HasAvx2Fma(); }

void SlabConvForward(const Conv3dShape& s, const float* x, const float* w, const Epilogue<float>& epilogue,
                     float* y) {
  slab::Run(slab::ForwardProblem(s), x, w, epilogue, y);
}

void SlabConvBackwardData(const Conv3dShape& s, const float* dy, const float* w, const Epilogue<float>& epilogue,
                          float* dx) {
  slab::Run(slab::AdjointProblem(s), dy, w, epilogue, dx);
}

int64_t SlabWorkspaceBytes(const Conv3dShape& s, ConvPass pass, int threads) {
  const slab::Problem pb = pass == ConvPass::kBackwardData ? slab::AdjointProblem(s) : slab::ForwardProblem(s);
  const slab::Tiling tiling = slab::MakeTiling(pb);
  return (pass == ConvPass::kBackwardWeight ? slab::WeightWorkspace(pb, tiling) : slab::RunWorkspace(pb, tiling))
      .Bytes(threads);
}

}  // namespace stereo::nn::kernels::internal
