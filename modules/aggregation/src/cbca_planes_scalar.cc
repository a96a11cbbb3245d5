// The scalar forms of cbca's plane kernels (cbca_planes.h): the definition every other path
// reproduces bit for bit, and the path of CPUs without AVX-512.
#include <algorithm>
#include <cfloat>
#include <cmath>
#include <cstring>
#include <vector>

#include "cbca_planes.h"

namespace stereo::aggregation::cbca_planes {
namespace {

// Inclusive prefix sums of one line, shifted by one: prefix[i] = in[0] + ... + in[i - 1] (wrapping);
// of a prefixed line (cbca_planes.h), which holds them unshifted, a shifted copy.
std::vector<uint32_t>& Prefix(const uint32_t* in, int len, int which, bool prefixed = false) {
  static thread_local std::vector<uint32_t> prefix[2];
  std::vector<uint32_t>& p = prefix[which];
  p.resize(static_cast<size_t>(len) + 1);
  p[0] = 0;
  for (int i = 0; i < len; ++i) p[i + 1] = prefixed ? in[i] : p[i] + in[i];
  return p;
}

inline uint32_t MinPair(uint16_t a, uint16_t b) {
  return std::min(a & 0xffu, b & 0xffu) | (std::min(a >> 8, b >> 8) << 8);
}

// Sum over cell i's segment [i - lo, i + hi].
inline uint32_t SegmentSum(const std::vector<uint32_t>& p, int i, uint32_t arms) {
  return p[i + (arms & 0xffu) + 1] - p[i - (arms >> 8)];
}

inline uint32_t Requantize(uint32_t total) {
  const uint32_t count = total >> 24;
  if (count == 0) return 0;
  const float mean = static_cast<float>(total & kSumMask) / static_cast<float>(count);
  return kOne + static_cast<uint32_t>(std::lrint(mean));
}

void LineSums(const uint32_t* in, const uint16_t* near, const uint16_t* far, int len, uint32_t* out) {
  const std::vector<uint32_t>& p = Prefix(in, len, 0, true);
  for (int i = 0; i < len; ++i) out[i] = SegmentSum(p, i, MinPair(near[i], far[i]));
}

void LineFused(const uint32_t* in, const uint16_t* near, const uint16_t* far, int len, uint32_t* out) {
  static thread_local std::vector<uint32_t> cells;
  cells.resize(len);
  const std::vector<uint32_t>& p = Prefix(in, len, 0, true);
  for (int i = 0; i < len; ++i) cells[i] = Requantize(SegmentSum(p, i, MinPair(near[i], far[i])));
  const std::vector<uint32_t>& q = Prefix(cells.data(), len, 1);
  for (int i = 0; i < len; ++i) out[i] = SegmentSum(q, i, MinPair(near[i], far[i]));
}

void LineMeans(const uint32_t* in, const uint16_t* near, const uint16_t* far, int len, Quant quant,
               float empty, float* out) {
  const std::vector<uint32_t>& p = Prefix(in, len, 0, true);
  for (int i = 0; i < len; ++i) {
    const uint32_t total = SegmentSum(p, i, MinPair(near[i], far[i]));
    const uint32_t count = total >> 24;
    if (count == 0) {
      out[i] = empty;
      continue;
    }
    const float mean = static_cast<float>(total & kSumMask) / static_cast<float>(count);
    out[i] = (mean + quant.offset_scaled) * quant.inv_scale;  // exact product: a power of 2
  }
}

inline uint32_t CellWord(float v, Quant quant) {
  if (!(v < FLT_MAX && v > -FLT_MAX)) return 0;
  const float t = quant.scale_first ? v * quant.scale - quant.offset_scaled : (v - quant.offset) * quant.scale;
  const long q = std::lrint(t);
  return kOne + static_cast<uint32_t>(std::clamp<long>(q, 0, kQuantMax));
}

void QuantizeRow(const float* cells, int nd, int w, Quant quant, uint32_t* rows, size_t row_stride,
                 float* lo, float* hi) {
  ExtendComputableRange(cells, static_cast<size_t>(w) * nd, lo, hi);
  const int wp = (w + 15) / 16 * 16;
  for (int k = 0; k < nd; ++k) {
    uint32_t* row = rows + k * row_stride;
    uint32_t sum = 0;  // prefixed: the padding words (0) keep the last sum
    for (int x = 0; x < w; ++x) row[x] = sum += CellWord(cells[static_cast<size_t>(x) * nd + k], quant);
    std::fill(row + w, row + wp, sum);
  }
}

void RowsToCells(const float* rows, size_t row_stride, int w, int nd, float* cells) {
  for (int x = 0; x < w; ++x)
    for (int k = 0; k < nd; ++k) {
      std::memcpy(&cells[static_cast<size_t>(x) * nd + k], &rows[k * row_stride + x], sizeof(float));
    }
}

void StripToLines(const uint32_t* strip, size_t strip_stride, int rows, uint32_t* lines,
                  size_t line_stride) {
  for (int c = 0; c < 16; ++c) {
    uint32_t sum = 0;
    for (int r = 0; r < rows; ++r) lines[c * line_stride + r] = sum += strip[r * strip_stride + c];
  }
}

// memcpy: the final vertical pass keeps float bits in the word planes.

void LinesToStrip(const uint32_t* lines, size_t line_stride, int rows, uint32_t* strip,
                  size_t strip_stride, uint32_t* row_sums) {
  for (int r = 0; r < rows; ++r)
    for (int c = 0; c < 16; ++c) {
      uint32_t v;
      std::memcpy(&v, &lines[c * line_stride + r], sizeof(uint32_t));
      if (row_sums != nullptr) v = row_sums[r] += v;
      strip[r * strip_stride + c] = v;
    }
}

void ValueRange(const float* v, size_t n, float* lo, float* hi) {
  *lo = FLT_MAX;
  *hi = -FLT_MAX;
  ExtendComputableRange(v, n, lo, hi);
}

}  // namespace

const PlaneKernels& ScalarPlaneKernels() {
  static const PlaneKernels kernels{LineSums,   LineFused,    LineMeans,    QuantizeRow,
                                    RowsToCells, StripToLines, LinesToStrip, ValueRange};
  return kernels;
}

}  // namespace stereo::aggregation::cbca_planes
