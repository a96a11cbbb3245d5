// Convolution kernels: tiled im2col + serial GEMM per parallel chunk, for double and for CPUs
// without AVX2 (float on AVX2 CPUs goes to conv_slab.h for all three passes).
//
// Work split (fixed by the shape alone, so bit-identical for any thread count):
//   forward          chunks = (image, group, tile of output pixels); each writes its own y tile.
//   backward data    chunks = (group, block of input channels); each owns those dx channels and
//                    loops over all images and pixel tiles in order (col2im scatter stays private).
//   backward weight  chunks = (group, block of input channels); each owns those dw columns and
//                    accumulates over images and tiles in a fixed order.
#include <algorithm>
#include <cstdint>
#include <cstring>
#include <string>
#include <type_traits>
#include <vector>

#include "conv_internal.h"
#include "conv_slab.h"
#include "gemm_serial.h"
#include "im2col.h"
#include "sgemm_avx2.h"
#include "stereo/base/error.h"
#include "stereo/base/parallel.h"

namespace stereo::nn::kernels {
namespace internal {
namespace {

// Bytes of one im2col tile. Big enough that the GEMM's pixel dimension is long (hundreds), small
// enough to stay in L2/L3 while the GEMM packs it.
constexpr int64_t kColTileBytes = int64_t(1) << 20;
// Pixel tiles are multiples of this (the GEMM's register block is 24 or 16 rows wide).
constexpr int64_t kTileQuantum = 48;
// Backward passes split each group's input channels into at most this many blocks.
constexpr int kChannelBlocks = 8;

// Per-thread scratch, grown on demand and reused across calls (bounded by kColTileBytes-ish).
template <typename T>
T* Scratch(size_t elements) {
  thread_local std::vector<T> buffer;
  if (buffer.size() < elements) buffer.resize(elements);
  return buffer.data();
}

template <typename T>
int64_t PixelTile(int64_t rows, int64_t pixels) {
  int64_t tile = kColTileBytes / (rows * int64_t(sizeof(T)));
  tile = std::max<int64_t>(kTileQuantum, tile / kTileQuantum * kTileQuantum);
  return std::min(tile, pixels);
}

// 1x1x1 kernels with unit stride and no padding read x directly as the column matrix.
bool IsPointwise(const ConvGeometry& g) {
  return g.t == 1 && g.r == 1 && g.s == 1 && g.stride_d == 1 && g.stride_h == 1 && g.stride_w == 1 &&
         g.pad_d == 0 && g.pad_h == 0 && g.pad_w == 0;
}

int ChannelBlock(int channels_per_group) {
  const int blocks = std::min(channels_per_group, kChannelBlocks);
  return (channels_per_group + blocks - 1) / blocks;
}

}  // namespace

void CheckShape(const Conv3dShape& shape, const char* function) {
  std::string error;
  if (!shape.IsValid(&error)) throw InvalidArgument(std::string(function) + ": invalid shape: " + error);
}

template <typename T>
void ConvForward(const Conv3dShape& shape, const T* x, const T* w, const Epilogue<T>& epilogue, T* y) {
  if constexpr (std::is_same_v<T, float>) {
    if (SlabAvailable()) {
      SlabConvForward(shape, x, w, epilogue, y);
      return;
    }
  }
  const ConvGeometry g(shape);
  const int groups = shape.groups;
  const int cg = shape.c / groups, kg = shape.k / groups;
  const int64_t rows = int64_t(cg) * g.Taps();
  const int64_t in_pixels = g.InPixels(), out_pixels = g.OutPixels();
  const bool pointwise = IsPointwise(g);
  const int64_t tile = PixelTile<T>(rows, out_pixels);
  const int64_t tiles = (out_pixels + tile - 1) / tile;
  const int64_t items = int64_t(shape.n) * groups * tiles;
  if (items > INT32_MAX) throw InvalidArgument("conv forward: too many pixel tiles (" + std::to_string(items) + ")");
  ParallelFor(0, int(items), 1, [&](int item_begin, int item_end) {
    for (int item = item_begin; item < item_end; ++item) {
      const int64_t ti = item % tiles;
      const int gi = int((item / tiles) % groups);
      const int ni = int(item / (tiles * groups));
      const int64_t p0 = ti * tile, p1 = std::min(out_pixels, p0 + tile), len = p1 - p0;
      const T* x_n = x + int64_t(ni) * shape.c * in_pixels;
      const T* col;
      int64_t ld_col;
      if (pointwise) {
        col = x_n + int64_t(gi) * cg * in_pixels + p0;
        ld_col = in_pixels;
      } else {
        T* buffer = Scratch<T>(size_t(rows * len));
        Im2ColTile(g, x_n, gi * cg, (gi + 1) * cg, p0, p1, buffer, len);
        col = buffer;
        ld_col = len;
      }
      T* y_tile = y + (int64_t(ni) * shape.k + int64_t(gi) * kg) * out_pixels + p0;
      GemmSerial(false, false, kg, int(len), int(rows), w + int64_t(gi) * kg * rows, int(rows), col, int(ld_col),
                 false, y_tile, int(out_pixels));
      epilogue.Apply(gi * kg, kg, int(len), out_pixels, y_tile);
    }
  });
}

template <typename T>
void ConvBackwardData(const Conv3dShape& shape, const T* dy, const T* w, T* dx) {
  if constexpr (std::is_same_v<T, float>) {
    if (SlabAvailable()) {
      SlabConvBackwardData(shape, dy, w, Epilogue<float>(), dx);
      return;
    }
  }
  const ConvGeometry g(shape);
  const int groups = shape.groups;
  const int cg = shape.c / groups, kg = shape.k / groups;
  const int taps = g.Taps();
  const int64_t w_cols = int64_t(cg) * taps;
  const int64_t in_pixels = g.InPixels(), out_pixels = g.OutPixels();
  const int block = ChannelBlock(cg);
  const int blocks = (cg + block - 1) / block;
  ParallelFor(0, groups * blocks, 1, [&](int item_begin, int item_end) {
    for (int item = item_begin; item < item_end; ++item) {
      const int gi = item / blocks, bi = item % blocks;
      const int c0 = gi * cg + bi * block, c1 = std::min(gi * cg + cg, c0 + block);
      const int64_t rows = int64_t(c1 - c0) * taps;
      const int64_t tile = PixelTile<T>(rows, out_pixels);
      T* dcol = Scratch<T>(size_t(rows * tile));
      const T* w_block = w + int64_t(gi) * kg * w_cols + int64_t(c0 - gi * cg) * taps;
      for (int ni = 0; ni < shape.n; ++ni) {
        T* dx_n = dx + int64_t(ni) * shape.c * in_pixels;
        std::fill(dx_n + c0 * in_pixels, dx_n + c1 * in_pixels, T(0));
        const T* dy_g = dy + (int64_t(ni) * shape.k + int64_t(gi) * kg) * out_pixels;
        for (int64_t p0 = 0; p0 < out_pixels; p0 += tile) {
          const int64_t p1 = std::min(out_pixels, p0 + tile), len = p1 - p0;
          // dcol (rows x len) = W_block^T (rows x kg) * dy tile (kg x len).
          GemmSerial(true, false, int(rows), int(len), kg, w_block, int(w_cols), dy_g + p0, int(out_pixels), false,
                     dcol, int(len));
          Col2ImTileAdd(g, dcol, c0, c1, p0, p1, dx_n);
        }
      }
    }
  });
}

template <typename T>
void ConvBackwardWeight(const Conv3dShape& shape, const T* dy, const T* x, T* dw, T* dbias) {
  if constexpr (std::is_same_v<T, float>) {
    if (SlabAvailable()) {
      SlabConvBackwardWeight(shape, dy, x, dw);
      if (dbias) BiasGradient(shape.n, shape.k, int64_t(shape.out_d()) * shape.out_h() * shape.out_w(), dy, dbias);
      return;
    }
  }
  const ConvGeometry g(shape);
  const int groups = shape.groups;
  const int cg = shape.c / groups, kg = shape.k / groups;
  const int taps = g.Taps();
  const int64_t w_cols = int64_t(cg) * taps;
  const int64_t in_pixels = g.InPixels(), out_pixels = g.OutPixels();
  const bool pointwise = IsPointwise(g);
  const int block = ChannelBlock(cg);
  const int blocks = (cg + block - 1) / block;
  ParallelFor(0, groups * blocks, 1, [&](int item_begin, int item_end) {
    for (int item = item_begin; item < item_end; ++item) {
      const int gi = item / blocks, bi = item % blocks;
      const int c0 = gi * cg + bi * block, c1 = std::min(gi * cg + cg, c0 + block);
      const int64_t rows = int64_t(c1 - c0) * taps;
      const int64_t tile = PixelTile<T>(rows, out_pixels);
      T* dw_block = dw + int64_t(gi) * kg * w_cols + int64_t(c0 - gi * cg) * taps;
      for (int kk = 0; kk < kg; ++kk) std::fill(dw_block + kk * w_cols, dw_block + kk * w_cols + rows, T(0));
      T* col_buffer = pointwise ? nullptr : Scratch<T>(size_t(rows * tile));
      for (int ni = 0; ni < shape.n; ++ni) {
        const T* x_n = x + int64_t(ni) * shape.c * in_pixels;
        const T* dy_g = dy + (int64_t(ni) * shape.k + int64_t(gi) * kg) * out_pixels;
        for (int64_t p0 = 0; p0 < out_pixels; p0 += tile) {
          const int64_t p1 = std::min(out_pixels, p0 + tile), len = p1 - p0;
          const T* col = col_buffer;
          int64_t ld_col = len;
          if (pointwise) {
            col = x_n + c0 * in_pixels + p0;
            ld_col = in_pixels;
          } else {
            Im2ColTile(g, x_n, c0, c1, p0, p1, col_buffer, len);
          }
          // dw_block (kg x rows) += dy tile (kg x len) * col^T (len x rows).
          GemmSerial(false, true, kg, int(rows), int(len), dy_g + p0, int(out_pixels), col, int(ld_col), true,
                     dw_block, int(w_cols));
        }
      }
    }
  });
  if (dbias) BiasGradient(shape.n, shape.k, out_pixels, dy, dbias);
}

int64_t Im2ColWorkspaceBytes(const Conv3dShape& shape, ConvPass pass, int threads) {
  const ConvGeometry g(shape);
  const int groups = shape.groups, cg = shape.c / groups;
  const int64_t out_pixels = g.OutPixels();
  int64_t floats = 0, chunks = 1;
  if (pass == ConvPass::kForward) {
    if (IsPointwise(g)) return 0;  // x is read in place
    const int64_t rows = int64_t(cg) * g.Taps(), tile = PixelTile<float>(rows, out_pixels);
    floats = rows * tile;
    chunks = int64_t(shape.n) * groups * ((out_pixels + tile - 1) / tile);
  } else {
    if (pass == ConvPass::kBackwardWeight && IsPointwise(g)) return 0;
    const int block = ChannelBlock(cg);
    const int64_t rows = int64_t(block) * g.Taps();  // the first (largest) channel block
    floats = rows * PixelTile<float>(rows, out_pixels);
    chunks = int64_t(groups) * ((cg + block - 1) / block);
  }
  return std::min<int64_t>(std::max(1, threads), chunks) * floats * int64_t(sizeof(float));
}

template <typename T>
void BiasGradient(int n, int k, int64_t pixels, const T* dy, T* dbias) {
  // Each channel's sum runs over its pixels in order (double even for float: ~10^6 terms); eight
  // channels at a time so that eight independent add chains hide the add latency.
  if constexpr (std::is_same_v<T, float>) {
    if (UseAvx512Sgemm()) {
      BiasGradientAvx512(n, k, pixels, dy, dbias);
      return;
    }
  }
  constexpr int kLanes = 8;
  ParallelFor(0, k, kLanes, [&](int k_begin, int k_end) {
    for (int k0 = k_begin; k0 < k_end; k0 += kLanes) {
      const int lanes = std::min(kLanes, k_end - k0);
      double sum[kLanes] = {};
      for (int ni = 0; ni < n; ++ni) {
        const T* rows[kLanes];
        for (int j = 0; j < lanes; ++j) rows[j] = dy + (int64_t(ni) * k + k0 + j) * pixels;
        if (lanes == kLanes) {
          for (int64_t p = 0; p < pixels; ++p) {
            for (int j = 0; j < kLanes; ++j) sum[j] += rows[j][p];
          }
        } else {
          for (int j = 0; j < lanes; ++j) {
            for (int64_t p = 0; p < pixels; ++p) sum[j] += rows[j][p];
          }
        }
      }
      for (int j = 0; j < lanes; ++j) dbias[k0 + j] = T(sum[j]);
    }
  });
}

#define STEREO_NN_INSTANTIATE(T)                                                                     \
  template void ConvForward<T>(const Conv3dShape&, const T*, const T*, const Epilogue<T>&, T*);     \
  template void ConvBackwardData<T>(const Conv3dShape&, const T*, const T*, T*);                    \
  template void ConvBackwardWeight<T>(const Conv3dShape&, const T*, const T*, T*, T*);              \
  template void BiasGradient<T>(int, int, int64_t, const T*, T*);
STEREO_NN_INSTANTIATE(float)
STEREO_NN_INSTANTIATE(double)
#undef STEREO_NN_INSTANTIATE

}  // namespace internal
}  // namespace stereo::nn::kernels
