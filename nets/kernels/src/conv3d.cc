// Convolution kernels: tiled im2col + serial GEMM per parallel chunk.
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
#include "gemm_serial.h"
#include "im2col.h"
#include "sgemm_avx2.h"
#include "stereo/core/error.h"
#include "stereo/core/parallel.h"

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

// Float forward, stride 1: the input is copied once, zero-padded, so that every tap of output
// position q (flattened over a plane of the padded grid, od*Hp*Wp + oh*Wp + ow) reads input q +
// offset(c, tap): the GEMM reads its B rows straight from the padded input, no im2col. The
// positions with ow >= out_w (2*pad_w + ... per row) are computed and dropped.
constexpr int64_t kPaddedTilePixels = 768;

void ConvForwardPadded(const Conv3dShape& shape, const float* x, const float* w, const Epilogue<float>& epilogue,
                       float* y) {
  const ConvGeometry g(shape);
  const int groups = shape.groups;
  const int cg = shape.c / groups, kg = shape.k / groups;
  const int taps = g.Taps();
  const int64_t rows = int64_t(cg) * taps;
  const int dp = g.d + 2 * g.pad_d, hp = g.h + 2 * g.pad_h, wp = g.w + 2 * g.pad_w;
  const int64_t plane_p = int64_t(hp) * wp, volume_p = int64_t(dp) * plane_p;
  const int64_t in_pixels = g.InPixels(), out_plane = int64_t(g.oh) * g.ow, out_pixels = g.OutPixels();
  // Padded input, all images and channels (about the input's size; reused by every tile).
  std::vector<float> padded(size_t(int64_t(shape.n) * shape.c * volume_p), 0.0f);
  ParallelFor(0, shape.n * shape.c, 1, [&](int begin, int end) {
    for (int nc = begin; nc < end; ++nc) {
      const float* src = x + int64_t(nc) * in_pixels;
      float* dst = padded.data() + int64_t(nc) * volume_p;
      for (int z = 0; z < g.d; ++z) {
        for (int r = 0; r < g.h; ++r) {
          std::memcpy(dst + (z + g.pad_d) * plane_p + int64_t(r + g.pad_h) * wp + g.pad_w,
                      src + (int64_t(z) * g.h + r) * g.w, sizeof(float) * g.w);
        }
      }
    }
  });
  // B row of (channel in group, tap), relative to the group's first channel.
  std::vector<int64_t> offsets(static_cast<size_t>(rows));
  for (int c = 0; c < cg; ++c) {
    for (int kt = 0; kt < g.t; ++kt) {
      for (int kr = 0; kr < g.r; ++kr) {
        for (int ks = 0; ks < g.s; ++ks) {
          offsets[size_t((c * g.t + kt) * g.r + kr) * g.s + ks] =
              c * volume_p + kt * g.dil_d * plane_p + int64_t(kr) * g.dil_h * wp + ks * g.dil_w;
        }
      }
    }
  }
  const int64_t a_size = PackedASize(kg, int(rows));
  std::vector<float> a_packed(size_t(a_size * groups));
  for (int gi = 0; gi < groups; ++gi) {
    PackA(kg, int(rows), w + int64_t(gi) * kg * rows, rows, false, a_packed.data() + gi * a_size);
  }
  // Per output plane od, positions [0, plane_len) of the padded grid cover every valid output.
  const int64_t plane_len = int64_t(g.oh - 1) * wp + g.ow;
  const int64_t tile = std::min(plane_len, kPaddedTilePixels);
  const int64_t tiles = (plane_len + tile - 1) / tile;
  const int64_t items = int64_t(shape.n) * groups * g.od * tiles;
  if (items > INT32_MAX) throw InvalidArgument("conv forward: too many pixel tiles (" + std::to_string(items) + ")");
  ParallelFor(0, int(items), 1, [&](int item_begin, int item_end) {
    for (int item = item_begin; item < item_end; ++item) {
      const int64_t ti = item % tiles;
      const int od = int((item / tiles) % g.od);
      const int gi = int((item / (tiles * g.od)) % groups);
      const int ni = int(item / (tiles * g.od * groups));
      const int64_t q0 = ti * tile, q1 = std::min(plane_len, q0 + tile), len = q1 - q0;
      const float* base = padded.data() + (int64_t(ni) * shape.c + int64_t(gi) * cg) * volume_p + od * plane_p + q0;
      float* c_tile = Scratch<float>(size_t(kg * len));
      SgemmOffsetB(kg, int(len), int(rows), a_packed.data() + gi * a_size, base, offsets.data(), false, c_tile,
                   len);
      epilogue.Apply(gi * kg, kg, int(len), len, c_tile);
      // Scatter the valid positions (ow < out_w) of each padded row into y.
      float* y_plane = y + (int64_t(ni) * shape.k + int64_t(gi) * kg) * out_pixels + od * out_plane;
      for (int64_t q = q0; q < q1;) {
        const int oh = int(q / wp), ow = int(q % wp);
        const int64_t run_end = std::min(q1, int64_t(oh) * wp + wp);
        const int valid = int(std::max<int64_t>(0, std::min<int64_t>(run_end, int64_t(oh) * wp + g.ow) - q));
        if (valid > 0) {
          for (int kk = 0; kk < kg; ++kk) {
            std::memcpy(y_plane + kk * out_pixels + int64_t(oh) * g.ow + ow, c_tile + kk * len + (q - q0),
                        sizeof(float) * valid);
          }
        }
        q = run_end;
      }
    }
  });
}

// Float forward on AVX2+FMA: im2col straight into packed GEMM panels, weights packed once.
constexpr int64_t kPackedTileBytes = int64_t(1) << 21;

void ConvForwardPacked(const Conv3dShape& shape, const float* x, const float* w, const Epilogue<float>& epilogue,
                       float* y) {
  const ConvGeometry g(shape);
  const int groups = shape.groups;
  const int cg = shape.c / groups, kg = shape.k / groups;
  const int64_t rows = int64_t(cg) * g.Taps();
  const int64_t in_pixels = g.InPixels(), out_pixels = g.OutPixels();
  int64_t tile = kPackedTileBytes / (rows * int64_t(sizeof(float)));
  tile = std::min(out_pixels, std::max<int64_t>(kTileQuantum, tile / kTileQuantum * kTileQuantum));
  const int64_t tiles = (out_pixels + tile - 1) / tile;
  const int64_t items = int64_t(shape.n) * groups * tiles;
  if (items > INT32_MAX) throw InvalidArgument("conv forward: too many pixel tiles (" + std::to_string(items) + ")");
  const int64_t a_size = PackedASize(kg, int(rows));
  std::vector<float> a_packed(size_t(a_size * groups));
  for (int gi = 0; gi < groups; ++gi) {
    PackA(kg, int(rows), w + int64_t(gi) * kg * rows, rows, false, a_packed.data() + gi * a_size);
  }
  ParallelFor(0, int(items), 1, [&](int item_begin, int item_end) {
    for (int item = item_begin; item < item_end; ++item) {
      const int64_t ti = item % tiles;
      const int gi = int((item / tiles) % groups);
      const int ni = int(item / (tiles * groups));
      const int64_t p0 = ti * tile, p1 = std::min(out_pixels, p0 + tile), len = p1 - p0;
      const float* x_n = x + int64_t(ni) * shape.c * in_pixels;
      // Row stride padded off multiples of 4 KB so the 24-wide column blocks of consecutive rows do
      // not all fall into the same L1 sets.
      const int64_t ld_col = (len + 15) / 16 * 16 + 16;
      float* col = Scratch<float>(size_t(rows * ld_col));
      Im2ColTile(g, x_n, gi * cg, (gi + 1) * cg, p0, p1, col, ld_col);
      float* y_tile = y + (int64_t(ni) * shape.k + int64_t(gi) * kg) * out_pixels + p0;
      SgemmRowMajorB(kg, int(len), int(rows), a_packed.data() + gi * a_size, col, ld_col, false, y_tile,
                     out_pixels);
      epilogue.Apply(gi * kg, kg, int(len), out_pixels, y_tile);
    }
  });
}

// dcol (rows x len) = W_block^T (rows x kg) * dy tile (kg x len): the AVX2 kernel for float when
// W_block^T was packed, else Eigen.
template <typename T>
void DcolGemm(const std::vector<float>& a_packed, int rows, int len, int kg, const T* w_block, int64_t w_cols,
              const T* dy, int64_t ld_dy, T* dcol) {
  if constexpr (std::is_same_v<T, float>) {
    if (!a_packed.empty()) {
      SgemmRowMajorB(rows, len, kg, a_packed.data(), dy, ld_dy, false, dcol, len);
      return;
    }
  }
  GemmSerial(true, false, rows, len, kg, w_block, int(w_cols), dy, int(ld_dy), false, dcol, len);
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
    if (HasAvx2Fma()) {
      if (shape.stride_d == 1 && shape.stride_h == 1 && shape.stride_w == 1) {
        ConvForwardPadded(shape, x, w, epilogue, y);
      } else {
        ConvForwardPacked(shape, x, w, epilogue, y);
      }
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
      // Float on AVX2: W_block^T packed once per chunk for the register-blocked kernel.
      std::vector<float> a_packed;
      if constexpr (std::is_same_v<T, float>) {
        if (HasAvx2Fma()) {
          a_packed.resize(size_t(PackedASize(int(rows), kg)));
          PackA(int(rows), kg, w_block, w_cols, true, a_packed.data());
        }
      }
      for (int ni = 0; ni < shape.n; ++ni) {
        T* dx_n = dx + int64_t(ni) * shape.c * in_pixels;
        std::fill(dx_n + c0 * in_pixels, dx_n + c1 * in_pixels, T(0));
        const T* dy_g = dy + (int64_t(ni) * shape.k + int64_t(gi) * kg) * out_pixels;
        for (int64_t p0 = 0; p0 < out_pixels; p0 += tile) {
          const int64_t p1 = std::min(out_pixels, p0 + tile), len = p1 - p0;
          // dcol (rows x len) = W_block^T (rows x kg) * dy tile (kg x len).
          DcolGemm(a_packed, int(rows), int(len), kg, w_block, w_cols, dy_g + p0, out_pixels, dcol);
          Col2ImTileAdd(g, dcol, c0, c1, p0, p1, dx_n);
        }
      }
    }
  });
}

template <typename T>
void ConvBackwardWeight(const Conv3dShape& shape, const T* dy, const T* x, T* dw, T* dbias) {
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

template <typename T>
void BiasGradient(int n, int k, int64_t pixels, const T* dy, T* dbias) {
  ParallelFor(0, k, 1, [&](int k_begin, int k_end) {
    for (int kk = k_begin; kk < k_end; ++kk) {
      double sum = 0.0;  // double even for float: sums over ~10^6 pixels
      for (int ni = 0; ni < n; ++ni) {
        const T* row = dy + (int64_t(ni) * k + kk) * pixels;
        for (int64_t p = 0; p < pixels; ++p) sum += row[p];
      }
      dbias[kk] = T(sum);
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
