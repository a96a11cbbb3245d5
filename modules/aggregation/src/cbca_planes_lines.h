// Private to the SIMD plane kernels (cbca_planes_avx2.cc, cbca_planes_avx512.cc): the three line
// loops of cbca_planes.h written once over a vector width's operations (on prefixed lines). Each translation unit
// defines STEREO_PLANES_TARGET (its target attribute) and an Ops struct, then includes this
// header, so the loops are compiled (with internal linkage) for that unit's instruction set:
//   V                          a vector of kLanes uint32 cells
//   Zero(), Load(p), Store(p, v), Stream(p, v) (aligned, non-temporal), Fence()
//   Scan(v, previous)          inclusive prefix sums of v plus the last lane of `previous`
//   Arms(near, far)            per cell hi | lo << 8
//   HiIndex(arms), LoIndex(arms)  the table indices of the segments' two ends
//   Segment(prev, cur, next, hi_index, lo_index)  segment sums of the middle block from three
//                              blocks' prefixes
//   Requantize(total)          kOne + round(sum / count), or 0 where the count is 0
//   MeanConstants(quant, empty), StoreMeans(out, total, constants)  the last stage 2's floats
#pragma once

#include <cstdint>

#include "cbca_planes.h"

#ifndef STEREO_PLANES_TARGET
#error "define STEREO_PLANES_TARGET before including cbca_planes_lines.h"
#endif

namespace stereo::aggregation::cbca_planes {
namespace {

// A block's segment end indices, made once for both stages of a fused pass.
template <class Ops>
struct SegmentEnds {
  typename Ops::V hi, lo;
  STEREO_PLANES_TARGET explicit SegmentEnds(typename Ops::V arms) : hi(Ops::HiIndex(arms)), lo(Ops::LoIndex(arms)) {}
};
template <class Ops>
STEREO_PLANES_TARGET inline typename Ops::V SegmentSums(typename Ops::V prev, typename Ops::V cur,
                                                        typename Ops::V next, const SegmentEnds<Ops>& ends) {
  return Ops::Segment(prev, cur, next, ends.hi, ends.lo);
}

// One stage along a line: emit(b, segment sums of block b) for every block in order; block b is
// read before block b - 1 is emitted, so in place is safe.
template <class Ops, class Emit>
STEREO_PLANES_TARGET inline void ForEachSegmentBlock(const uint32_t* in, const uint16_t* near,
                                                     const uint16_t* far, int len, const Emit& emit) {
  constexpr int kL = Ops::kLanes;
  using V = typename Ops::V;
  const int blocks = len / kL;
  V prev = Ops::Zero(), cur = Ops::Load(in);
  for (int b = 0; b < blocks; ++b) {
    const V next = b + 1 < blocks ? Ops::Load(in + kL * (b + 1)) : cur;
    emit(b, SegmentSums(prev, cur, next, SegmentEnds<Ops>(Ops::Arms(near + kL * b, far + kL * b))));
    prev = cur;
    cur = next;
  }
}

// Pass 1 writes whole planes that are read again only after the whole volume: streamed stores
// where the line is 64-byte aligned (no read for ownership, no cache pollution). (Emitters are
// structs, not lambdas: a lambda would not carry the target attribute.)
template <class Ops>
struct EmitSums {
  uint32_t* out;
  bool stream;
  STEREO_PLANES_TARGET void operator()(int b, typename Ops::V sums) const {
    if (stream) Ops::Stream(out + Ops::kLanes * b, sums);
    else Ops::Store(out + Ops::kLanes * b, sums);
  }
};
template <class Ops>
STEREO_PLANES_TARGET void LineSumsOf(const uint32_t* in, const uint16_t* near, const uint16_t* far,
                                     int len, uint32_t* out) {
  const EmitSums<Ops> emit{out, (reinterpret_cast<uintptr_t>(out) & 63) == 0 && out != in};
  ForEachSegmentBlock<Ops>(in, near, far, len, emit);
  if (emit.stream) Ops::Fence();
}

template <class Ops>
struct EmitMeans {
  float* out;
  typename Ops::Means constants;
  STEREO_PLANES_TARGET void operator()(int b, typename Ops::V totals) const {
    Ops::StoreMeans(out + Ops::kLanes * b, totals, constants);
  }
};
template <class Ops>
STEREO_PLANES_TARGET void LineMeansOf(const uint32_t* in, const uint16_t* near, const uint16_t* far,
                                      int len, Quant quant, float empty, float* out) {
  ForEachSegmentBlock<Ops>(in, near, far, len, EmitMeans<Ops>{out, Ops::MeanConstants(quant, empty)});
}

// Stage 2 of block b needs the first sums of block b + 1; stage 1 of block b - 1 then has the
// second sums of block b. The loop is software-pipelined: iteration b runs stage 1 and the
// requantisation of block b, the scan of block b - 2's cells and stage 2 of block b - 3, so the
// long chain of one block (segment, divide, scan, segment) is spread over three iterations and the
// out-of-order window holds more blocks' independent work (~15 % fewer cycles per block than
// finishing each block in its own iteration; same operations on the same values). The output
// trails the input by three blocks, so in place is safe.
template <class Ops>
STEREO_PLANES_TARGET void LineFusedOf(const uint32_t* in, const uint16_t* near, const uint16_t* far,
                                      int len, uint32_t* out) {
  constexpr int kL = Ops::kLanes;
  using V = typename Ops::V;
  const int blocks = len / kL;
  const V z = Ops::Zero();
  V p_prev = z, p_cur = Ops::Load(in);  // stage 1's prefixed input around block b
  V cells1 = z, cells2 = z;             // requantised cells of blocks b - 1 and b - 2
  V q3 = z, q2 = z;                     // stage 2's prefix sums of blocks b - 4 and b - 3
  SegmentEnds<Ops> ends1(z), ends2(z), ends3(z);  // of blocks b - 1, b - 2 and b - 3
  for (int b = 0; b < blocks; ++b) {
    const V p_next = b + 1 < blocks ? Ops::Load(in + kL * (b + 1)) : p_cur;
    const SegmentEnds<Ops> ends(Ops::Arms(near + kL * b, far + kL * b));
    const V cells = Ops::Requantize(SegmentSums(p_prev, p_cur, p_next, ends));
    if (b >= 2) {
      const V q1 = Ops::Scan(cells2, q2);
      if (b >= 3) Ops::Store(out + kL * (b - 3), SegmentSums(q3, q2, q1, ends3));
      q3 = q2;
      q2 = q1;
    }
    cells2 = cells1;
    cells1 = cells;
    ends3 = ends2;
    ends2 = ends1;
    ends1 = ends;
    p_prev = p_cur;
    p_cur = p_next;
  }
  // The last two or three blocks (the line's last block is its own next block).
  if (blocks >= 2) {
    const V q1 = Ops::Scan(cells2, q2);
    if (blocks >= 3) Ops::Store(out + kL * (blocks - 3), SegmentSums(q3, q2, q1, ends3));
    q3 = q2;
    q2 = q1;
  }
  const V q1 = Ops::Scan(cells1, q2);
  if (blocks >= 2) Ops::Store(out + kL * (blocks - 2), SegmentSums(q3, q2, q1, ends2));
  Ops::Store(out + kL * (blocks - 1), SegmentSums(q2, q1, q1, ends1));
}

}  // namespace
}  // namespace stereo::aggregation::cbca_planes
