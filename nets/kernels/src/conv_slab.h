// Float convolutions on AVX2+FMA without im2col: implicit GEMM over a bounded, zero-padded input
// slab.
//
// A convolution (any stride, padding, dilation, groups) is computed tile by tile. Each parallel
// work item owns a tile of output rows x columns and a run of output planes; it copies the input
// region the tile reads into a per-thread slab (zero padding included, strided dimensions split into
// their `stride` residue classes so that every tap of consecutive outputs reads consecutive slab
// floats), and keeps the input planes of the depth taps in a ring so each plane is copied once per
// run. The GEMM micro-kernel (sgemm_avx2.h) then reads its B rows straight from the slab through a
// per-tap offset table.
//
// Backward-data (and hence the transposed conv) uses the same engine through the stride-phase
// ("sub-pixel") decomposition: the outputs of each residue class o mod stride of a transposed conv
// form a stride-1 convolution of the input with the subset of taps t for which
// (o + pad - t*dilation) is divisible by stride, so no zeros are inserted and nothing is scattered.
//
// Workspace: per thread, a slab of at most kSlabBytes (2 MiB) — unless a single tile row of 32
// outputs needs more, i.e. 4 * cg * span_d * (span_h) * (32 + span_w) bytes for cg input channels
// per group and kernel extents span = dilation*(kernel-1)+1 — plus an output tile of at most
// 256 KiB and an offset table of 8 bytes per (input channel, tap) — two of each where the AVX-512
// path computes two stride-2 width phases side by side; reused across calls, grown once per call
// to exactly what its largest tile needs. Per call: one packed copy of the weight tensor and the
// epilogue's scale and shift per output channel. SlabWorkspaceBytes computes the total from the
// same tiling.
//
// Files: slab_problem.h/.cc (per-dimension phases, tiling, slab layout and filling), conv_slab.cc
// (forward and backward-data: packed weights, GEMMs, output scatter), conv_slab_weight.cc
// (backward-weight).
#pragma once

#include <cstdint>

#include "conv_internal.h"

namespace stereo::nn::kernels::internal {

// Bytes of the per-thread input slab the tiling aims for.
constexpr int64_t kSlabBytes = int64_t(2) << 20;

// True when the slab kernels can run (the CPU has AVX2 and FMA).
bool SlabAvailable();

// y = conv(x, w) with the epilogue applied; shape must be valid.
void SlabConvForward(const Conv3dShape& shape, const float* x, const float* w, const Epilogue<float>& epilogue,
                     float* y);

// dx = (d conv / d x)^T dy, with the epilogue applied to dx (a transposed conv's bias).
void SlabConvBackwardData(const Conv3dShape& shape, const float* dy, const float* w,
                          const Epilogue<float>& epilogue, float* dx);

// dw = d loss / d w from dy and the forward input x (dw in the conv weight layout, overwritten).
// Deterministic: items are summed into kWeightChunks fixed partials (8 copies of dw), then reduced
// in a fixed order.
void SlabConvBackwardWeight(const Conv3dShape& shape, const float* dy, const float* x, float* dw);

// Bytes one call of the pass allocates with `threads` workers (see Workspace in conv_slab.cc):
// the per-thread buffers (at their size for this call) of min(threads, work chunks) threads plus
// the per-call packed weights or partial dw copies. Exact for one thread, an upper bound for more
// (a thread that takes only short edge tiles needs less).
int64_t SlabWorkspaceBytes(const Conv3dShape& shape, ConvPass pass, int threads);

}  // namespace stereo::nn::kernels::internal
