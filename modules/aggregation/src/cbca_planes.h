// Private to cbca: the short-arm form of the aggregation (l1 <= kPlanesMaxArm), one disparity
// plane at a time on fixed-point cells (cbca.h states the rounding).
//
// Cells are uint32 words: (1 << 24) + q for a computable cost, q = round((v - offset) * scale)
// in [0, 65535], and 0 for a non-computable one. A segment sum of such words is the count in the
// top byte and the cost sum in the low 24 bits: with arms <= 7 a support holds at most 15 x 15 =
// 225 cells, so neither field overflows and one uint32 subtraction of two wrapped prefix sums
// gives both exactly, in any order, on any path.
//
// The planes live in cbca's private scratch as [k][y][x] (rows padded to a multiple of 16, so
// are the plane heights). Horizontal segments run along a plane's rows with 16 consecutive x per
// vector; vertical ones along its columns, read into a strip of 16 column-lines by 16 x 16
// transposes and written back the same way. Along a line the two ends of a cell's segment lie
// within 8 cells before and 23 after the start of its block of 16, so with the prefix sums of
// three consecutive blocks in registers each end is one two-table permute (no gather).
#pragma once

#include <cfloat>
#include <cstddef>
#include <cstdint>
#include <vector>

#include "stereo/aggregation/cbca.h"

namespace stereo::aggregation::cbca_planes {

constexpr int kPlanesMaxArm = 7;   // arms above this take the double prefix-sum path
constexpr uint32_t kOne = 1u << 24;  // the count unit of a cell word
constexpr uint32_t kSumMask = kOne - 1;
constexpr uint32_t kQuantMax = 65535;  // 225 * 65535 < 2^24
// A cell's arms as one 16-bit word: hi (right / down) in the low byte, lo (left / up) in the high
// byte; the arms of a pixel outside the right image are kNoArmPair, which never wins a min.
constexpr uint16_t kNoArmPair = 0x7f7f;

// The quantisation of one frame, scale = 2^s: q = round((v - offset) * scale) and
// mean = m * inv_scale + offset, evaluated so that no intermediate overflows whatever the range
// (any finite costs): q from v * scale - offset_scaled where s <= 0, the output as
// (m + offset_scaled) * inv_scale. Scaling by a power of two commutes with rounding, so these
// are the same floats as the plain formulas wherever those do not overflow or underflow.
struct Quant {
  float offset = 0.0f, scale = 1.0f, inv_scale = 1.0f, offset_scaled = 0.0f;
  bool scale_first = false;  // s <= 0
};

// One line of `len` cells (a multiple of 16). near[i] is cell i's own arm pair, far[i] the right
// image's arm pair seen at cell i for this plane; a cell's segment is [i - lo, i + hi] with
// lo = min(near.lo, far.lo), hi = min(near.hi, far.hi), and must stay inside the line (arms are
// clipped to the image and padding cells have zero arms). in and out may be the same line.
// The line kernels read "prefixed" lines, which hold the inclusive prefix sums of their cells
// (in[i] = cells 0 .. i, wrapping) instead of the cells: the layout changes below produce them
// for one add per vector, which saves the line kernels an in-register scan. They write cells.
struct PlaneKernels {
  // Stage 1: out[i] = sum of the cells over i's segment.
  void (*line_sums)(const uint32_t* in, const uint16_t* near, const uint16_t* far, int len,
                    uint32_t* out);
  // Stage 2 of a pass then stage 1 of the next along the same line: the segment totals of `in`
  // become cells again (kOne + lrint(sum / count), or 0 where the count is 0), whose segment
  // sums are written to out.
  void (*line_fused)(const uint32_t* in, const uint16_t* near, const uint16_t* far, int len,
                     uint32_t* out);
  // The last stage 2: out[i] = float(sum) / float(count) * inv_scale + offset, or `empty`. out
  // may be `in` itself (the means' float bits in place of the words: the row passes do that).
  void (*line_means)(const uint32_t* in, const uint16_t* near, const uint16_t* far, int len,
                     Quant quant, float empty, float* out);
  // Quantises the w cells of one volume row (cells of nd floats) into nd prefixed rows
  // (rows + k * row_stride; the words are padded with 0 up to a multiple of 16), and folds the
  // row's computable values into [*lo, *hi] (value_range's definition) from the same read.
  void (*quantize_row)(const float* cells, int nd, int w, Quant quant, uint32_t* rows,
                       size_t row_stride, float* lo, float* hi);
  // The inverse layout change: nd rows of w floats into the w cells of one volume row.
  void (*rows_to_cells)(const float* rows, size_t row_stride, int w, int nd, float* cells);
  // Prefixed lines of the strip's columns: lines[c * line_stride + r] = the sum of
  // strip[i * strip_stride + c] over i <= r, for c < 16, r < rows (a multiple of 16).
  void (*strip_to_lines)(const uint32_t* strip, size_t strip_stride, int rows, uint32_t* lines,
                         size_t line_stride);
  // The inverse layout change, strip[r * strip_stride + c] = lines[c * line_stride + r] where
  // row_sums is null (float bits), else prefixed rows for strips written left to right: row r
  // gets row_sums[r] plus its sums over columns 0 .. c, and row_sums[r] ends as its last sum.
  void (*lines_to_strip)(const uint32_t* lines, size_t line_stride, int rows, uint32_t* strip,
                         size_t strip_stride, uint32_t* row_sums);
  // Minimum and maximum of the computable values among n (|v| < FLT_MAX; NaN is not).
  void (*value_range)(const float* v, size_t n, float* lo, float* hi);
};

// Folds the computable values among v[0, n) into [*lo, *hi] (value_range's definition): the
// scalar form, and the tail of the vector forms after their lanes are reduced.
inline void ExtendComputableRange(const float* v, size_t n, float* lo, float* hi) {
  float a = *lo, b = *hi;
  for (size_t i = 0; i < n; ++i) {
    if (v[i] < FLT_MAX && v[i] > -FLT_MAX) {
      a = v[i] < a ? v[i] : a;
      b = v[i] > b ? v[i] : b;
    }
  }
  *lo = a;
  *hi = b;
}

const PlaneKernels& ScalarPlaneKernels();
// Null when the build has no x86 SIMD paths; use only when ActiveSimd() allows them.
const PlaneKernels* Avx512PlaneKernels();
const PlaneKernels* Avx2PlaneKernels();

// Storage of the planes: 2 MiB aligned and advised for transparent huge pages, and not zeroed
// (pass 1 writes every word before it is read). The column passes step a plane row (~5 KB)
// apart at every access and the volume passes hop between planes, so with 4 KiB pages nearly
// each of those accesses would miss the first-level TLB.
class PlaneStorage {
 public:
  PlaneStorage() = default;
  PlaneStorage(const PlaneStorage&) = delete;
  PlaneStorage& operator=(const PlaneStorage&) = delete;
  ~PlaneStorage();
  // At least `words` words, keeping the contents of neither the old buffer nor the new one.
  uint32_t* Reserve(size_t words);

 private:
  void* data_ = nullptr;
  size_t bytes_ = 0;
};

// The planes and the arm words, kept by the stage between frames.
struct PlaneBuffers {
  PlaneStorage planes;                 // nd x Hp x Wp cell words
  // The previous frame's quantisation, which pass 1 tries first: a frame whose range gives the
  // same one needs no separate scan of the volume for its range.
  Quant last_quant;
  bool has_last_quant = false;
  std::vector<uint16_t> near_h, far_h;  // Hp x Wp; H x far_stride (the right image's rows)
  std::vector<uint16_t> near_v, far_v;  // Wp x Hp; far columns x Hp (the right image's columns)
};

// Aggregates the float32 volume in place; for options.l1 <= kPlanesMaxArm. right_arms is null
// when the right image is not used.
void AggregateShortArms(const Context& context, const CrossArms& left_arms,
                        const CrossArms* right_arms, const CbcaOptions& options,
                        CostVolume* volume, PlaneBuffers* buffers);

}  // namespace stereo::aggregation::cbca_planes
