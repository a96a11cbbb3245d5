// Census and center-symmetric Census transforms (bit-packed, replicate border).
#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include <opencv2/core.hpp>
#include "stereo/base/simd_kernel.h"
#include "stereo/core/simd.h"
#ifdef STEREO_SIMD_X86
#include <immintrin.h>
#endif

#include "stereo/support/cost_common.h"
#include "stereo/census/census_costs.h"
#include "stereo/base/error.h"
#include "stereo/base/parallel.h"
#include "stereo/core/simd.h"

STEREO_IGNORE_GCC105593_BEGIN

#include "census_window_avx512.h"

namespace stereo::census {
namespace {

void CheckCensusWindow(int w, int h, const std::string& what) {
  if (w < 1 || h < 1 || w > kMaxCensusWindow || h > kMaxCensusWindow || w % 2 == 0 || h % 2 == 0 ||
      w * h == 1) {
    throw InvalidArgument(what + ": window must be odd, 1..9 on each side and not 1x1, got " +
                          std::to_string(w) + "x" + std::to_string(h));
  }
}

// One comparison of the transform: bit `bit` of a pixel is (I(p + a) < I(p + b)).
struct BitPair {
  int ax, ay, bx, by;
};

// Bits [first, last) of pixels [x0, x1) of one row, one pixel at a time (tails, non-AVX2 builds).
// `a` / `b` are the per-bit offsets (in floats) from the pixel in the padded image.
void TransformScalar(const float* centre, const std::vector<long>& a, const std::vector<long>& b,
                     int x0, int x1, int num_words, uint64_t* const* dst) {
  const int num_bits = static_cast<int>(a.size());
  for (int x = x0; x < x1; ++x) {
    const float* p = centre + x;
    for (int w = 0; w < num_words; ++w) {
      uint64_t word = 0;
      const int end = std::min(num_bits, 64 * (w + 1));
      for (int i = 64 * w; i < end; ++i) word |= static_cast<uint64_t>(p[a[i]] < p[b[i]]) << (i % 64);
      dst[w][x] = word;
    }
  }
}

#ifdef STEREO_SIMD_X86
// Eight pixels at a time. Bits are shifted in from the top: acc = 2 * acc - mask adds a 1 where
// the comparison holds (mask = -1), so walking the bits of a 32-bit part from last to first
// leaves bit i at position i % 32 with two cheap ops per comparison. The 32-bit parts (bits 0-31,
// 32-63, 64-79) are then interleaved into the 64-bit words of the eight pixels. When every
// comparison is against the centre (plain Census) the centre stays in a register.
template <bool kCentreOnly>
STEREO_TARGET_AVX2 int TransformAvx2(const float* centre, const std::vector<long>& a, const std::vector<long>& b,
                  int width, int num_words, uint64_t* const* dst) {
  const int num_bits = static_cast<int>(a.size());
  int x = 0;
  for (; x + 8 <= width; x += 8) {
    const float* p = centre + x;
    const __m256 c = _mm256_loadu_ps(p);
    __m256i acc[3] = {_mm256_setzero_si256(), _mm256_setzero_si256(), _mm256_setzero_si256()};
    for (int part = 0; part * 32 < num_bits; ++part) {
      __m256i sum = _mm256_setzero_si256();
#pragma GCC unroll 4
      for (int i = std::min(num_bits, 32 * (part + 1)) - 1; i >= 32 * part; --i) {
        const __m256 va = _mm256_loadu_ps(p + a[i]);
        const __m256 vb = kCentreOnly ? c : _mm256_loadu_ps(p + b[i]);
        const __m256i mask = _mm256_castps_si256(_mm256_cmp_ps(va, vb, _CMP_LT_OQ));
        sum = _mm256_sub_epi32(_mm256_add_epi32(sum, sum), mask);
      }
      acc[part] = sum;
    }
    // Word 0 = acc0 | acc1 << 32: unpack gives pixels {0,1,4,5} and {2,3,6,7}.
    const __m256i lo = _mm256_unpacklo_epi32(acc[0], acc[1]);
    const __m256i hi = _mm256_unpackhi_epi32(acc[0], acc[1]);
    _mm256_storeu_si256(reinterpret_cast<__m256i*>(dst[0] + x), _mm256_permute2x128_si256(lo, hi, 0x20));
    _mm256_storeu_si256(reinterpret_cast<__m256i*>(dst[0] + x + 4), _mm256_permute2x128_si256(lo, hi, 0x31));
    if (num_words == 2) {
      _mm256_storeu_si256(reinterpret_cast<__m256i*>(dst[1] + x),
                          _mm256_cvtepu32_epi64(_mm256_castsi256_si128(acc[2])));
      _mm256_storeu_si256(reinterpret_cast<__m256i*>(dst[1] + x + 4),
                          _mm256_cvtepu32_epi64(_mm256_extracti128_si256(acc[2], 1)));
    }
  }
  return x;
}
#endif

#ifdef STEREO_SIMD_X86
// TransformAvx2 with 16 pixels per register: the comparison lands in a mask register and a
// masked add puts its bit in (acc = 2 * acc, + 1 where it holds), the same bits.
template <bool kCentreOnly>
STEREO_TARGET_AVX512 int TransformAvx512(const float* centre, const std::vector<long>& a, const std::vector<long>& b,
                                         int width, int num_words, uint64_t* const* dst) {
  const int num_bits = static_cast<int>(a.size());
  const __m512i one = _mm512_set1_epi32(1);
  // unpacklo/hi_epi32 leave pixel pairs {0,1}, {4,5}, .. and {2,3}, {6,7}, ..: back in order.
  const __m512i order0 = _mm512_setr_epi64(0, 1, 8, 9, 2, 3, 10, 11);
  const __m512i order1 = _mm512_setr_epi64(4, 5, 12, 13, 6, 7, 14, 15);
  int x = 0;
  for (; x + 16 <= width; x += 16) {
    const float* p = centre + x;
    const __m512 c = _mm512_loadu_ps(p);
    __m512i acc[3] = {_mm512_setzero_si512(), _mm512_setzero_si512(), _mm512_setzero_si512()};
    for (int part = 0; part * 32 < num_bits; ++part) {
      __m512i sum = _mm512_setzero_si512();
#pragma GCC unroll 4
      for (int i = std::min(num_bits, 32 * (part + 1)) - 1; i >= 32 * part; --i) {
        const __m512 va = _mm512_loadu_ps(p + a[i]);
        const __m512 vb = kCentreOnly ? c : _mm512_loadu_ps(p + b[i]);
        const __mmask16 holds = _mm512_cmp_ps_mask(va, vb, _CMP_LT_OQ);
        sum = _mm512_add_epi32(sum, sum);
        sum = _mm512_mask_add_epi32(sum, holds, sum, one);
      }
      acc[part] = sum;
    }
    const __m512i lo = _mm512_unpacklo_epi32(acc[0], acc[1]);
    const __m512i hi = _mm512_unpackhi_epi32(acc[0], acc[1]);
    _mm512_storeu_si512(dst[0] + x, _mm512_permutex2var_epi64(lo, order0, hi));
    _mm512_storeu_si512(dst[0] + x + 8, _mm512_permutex2var_epi64(lo, order1, hi));
    if (num_words == 2) {
      _mm512_storeu_si512(dst[1] + x, _mm512_cvtepu32_epi64(_mm512_castsi512_si256(acc[2])));
      _mm512_storeu_si512(dst[1] + x + 8, _mm512_cvtepu32_epi64(_mm512_extracti64x4_epi64(acc[2], 1)));
    }
  }
  return x;
}
#endif

// How the rows of one image are padded and compared (the same for every range of rows).
struct TransformSetup {
  int ry = 0;
  int left_pad = 0, cols = 0;  // a padded row: left_pad copies of pixel 0, the row, copies of its last pixel up to cols
  int num_words = 1;
  std::vector<long> a, b;      // the pairs' offsets in the padded rows (row stride cols)
  bool centre_only = true, use_avx2 = false, use_avx512 = false;
#ifdef STEREO_SIMD_X86
  WindowKernel window_kernel = nullptr;  // plain Census windows it is compiled for, on AVX-512
#endif
};

TransformSetup MakeSetup(int width, int w, int h, const std::vector<BitPair>& pairs, bool window_order) {
  TransformSetup s;
  s.ry = h / 2;
  s.num_words = (static_cast<int>(pairs.size()) + 63) / 64;
  s.use_avx2 = static_cast<int>(ActiveSimd()) >= static_cast<int>(SimdLevel::kAvx2);
  s.use_avx512 = ActiveSimd() == SimdLevel::kAvx512;
  for (const BitPair& p : pairs) s.centre_only = s.centre_only && p.bx == 0 && p.by == 0;
  s.left_pad = w / 2;
  s.cols = width + 2 * (w / 2);
#ifdef STEREO_SIMD_X86
  s.window_kernel = s.use_avx512 && window_order ? WindowKernelFor(w, h) : nullptr;
  if (s.window_kernel != nullptr) {
    // kAlignedPad columns each side, rows a multiple of 64 bytes (pixel 0 aligned in each).
    s.left_pad = kAlignedPad;
    s.cols = (width + 15) / 16 * 16 + 2 * kAlignedPad;
  }
#else
  (void)window_order;
#endif
  for (const BitPair& p : pairs) {
    s.a.push_back(static_cast<long>(p.ay) * s.cols + p.ax);
    s.b.push_back(static_cast<long>(p.by) * s.cols + p.bx);
  }
  return s;
}

// Rows [y0, y1) of `out` (already shaped) through a replicate-padded copy of gray rows
// [y0 - ry, y1 + ry), 64-byte aligned.
void TransformRows(const cv::Mat& gray, const TransformSetup& s, int y0, int y1, CensusDescriptors* out) {
  const int width = gray.cols, rows = y1 - y0 + 2 * s.ry;
  // Kept per thread and only grown: a block's copy is ~0.1-0.3 MB, which glibc may map afresh on
  // every call (1500x1000, one thread: ~2,500 page faults per frame, ~+30 % time, before).
  thread_local std::vector<float> storage;
  if (storage.size() < static_cast<size_t>(rows) * s.cols + 16) storage.resize(static_cast<size_t>(rows) * s.cols + 16);
  float* const padded = storage.data() + (16 - reinterpret_cast<uintptr_t>(storage.data()) % 64 / 4) % 16;
  for (int r = 0; r < rows; ++r) {
    const float* src = gray.ptr<float>(std::clamp(y0 - s.ry + r, 0, gray.rows - 1));
    float* dst = padded + static_cast<size_t>(r) * s.cols;
    std::fill(dst, dst + s.left_pad, src[0]);
    std::copy(src, src + width, dst + s.left_pad);
    std::fill(dst + s.left_pad + width, dst + s.cols, src[width - 1]);
  }
  for (int y = y0; y < y1; ++y) {
    const float* centre = padded + static_cast<size_t>(y - y0 + s.ry) * s.cols + s.left_pad;
    uint64_t* dst[2] = {out->row(0, y), out->row(out->num_words - 1, y)};
    int done = 0;
#ifdef STEREO_SIMD_X86
    if (s.window_kernel != nullptr) {
      done = s.window_kernel(centre, s.cols, width, dst);
    } else if (s.use_avx512) {
      done = s.centre_only ? TransformAvx512<true>(centre, s.a, s.b, width, out->num_words, dst)
                           : TransformAvx512<false>(centre, s.a, s.b, width, out->num_words, dst);
    } else if (s.use_avx2) {
      done = s.centre_only ? TransformAvx2<true>(centre, s.a, s.b, width, out->num_words, dst)
                           : TransformAvx2<false>(centre, s.a, s.b, width, out->num_words, dst);
    }
#endif
    TransformScalar(centre, s.a, s.b, done, width, out->num_words, dst);
  }
}

void Shape(const cv::Mat& gray, const std::vector<BitPair>& pairs, CensusDescriptors* out) {
  out->width = gray.cols;
  out->height = gray.rows;
  out->num_bits = static_cast<int>(pairs.size());
  out->num_words = (out->num_bits + 63) / 64;
  out->bits.resize(static_cast<size_t>(out->num_words) * out->width * out->height);
}

// Rows per padded block of a whole-image transform (each block copies 2 * ry rows more).
constexpr int kBlockRows = 16;

// The whole image, in parallel blocks of rows.
void Transform(const cv::Mat& gray, int w, int h, const std::vector<BitPair>& pairs, bool window_order,
               CensusDescriptors* out) {
  Shape(gray, pairs, out);
  const TransformSetup setup = MakeSetup(gray.cols, w, h, pairs, window_order);
  ParallelFor(0, out->height, kBlockRows, [&](int y0, int y1) { TransformRows(gray, setup, y0, y1, out); });
}

// The neighbours of plain Census, row-major over the window without the centre.
std::vector<BitPair> CensusPairs(int window_w, int window_h) {
  std::vector<BitPair> pairs;
  for (int dy = -window_h / 2; dy <= window_h / 2; ++dy) {
    for (int dx = -window_w / 2; dx <= window_w / 2; ++dx) {
      if (dx != 0 || dy != 0) pairs.push_back({dx, dy, 0, 0});
    }
  }
  return pairs;
}

cv::Mat CheckedGray(const cv::Mat& gray, int w, int h, const std::string& what) {
  CheckCensusWindow(w, h, what);
  if (gray.empty() || gray.type() != CV_32FC1) {
    throw InvalidArgument(what + ": expected a non-empty CV_32FC1 gray image");
  }
  if (gray.cols < w || gray.rows < h) {
    throw InvalidArgument(what + ": image of " + std::to_string(gray.cols) + "x" +
                          std::to_string(gray.rows) + " is smaller than the " + std::to_string(w) +
                          "x" + std::to_string(h) + " window");
  }
  return gray;
}

}  // namespace

void CensusTransform(const Context& context, const cv::Mat& gray, int window_w, int window_h,
                     CensusDescriptors* out) {
  const cv::Mat g = CheckedGray(gray, window_w, window_h, "census transform");
  const std::vector<BitPair> pairs = CensusPairs(window_w, window_h);
  CheckMemoryBudget(context, pairs.size() > 64 ? 16 * g.total() : 8 * g.total(), "census descriptors");
  Transform(g, window_w, window_h, pairs, /*window_order=*/true, out);
}

void ShapeCensusDescriptors(const Context& context, const cv::Mat& gray, int window_w, int window_h,
                            CensusDescriptors* out) {
  const cv::Mat g = CheckedGray(gray, window_w, window_h, "census transform");
  const std::vector<BitPair> pairs = CensusPairs(window_w, window_h);
  CheckMemoryBudget(context, pairs.size() > 64 ? 16 * g.total() : 8 * g.total(), "census descriptors");
  Shape(g, pairs, out);
}

void CensusTransformRows(const cv::Mat& gray, int window_w, int window_h, int y0, int y1, CensusDescriptors* out) {
  const std::vector<BitPair> pairs = CensusPairs(window_w, window_h);
  TransformRows(gray, MakeSetup(gray.cols, window_w, window_h, pairs, /*window_order=*/true), y0, y1, out);
}

void CenterSymmetricCensusTransform(const Context& context, const cv::Mat& gray, int window_w,
                                    int window_h, CensusDescriptors* out) {
  const cv::Mat g = CheckedGray(gray, window_w, window_h, "cs_census transform");
  std::vector<BitPair> pairs;
  const int half = (window_w * window_h - 1) / 2;
  for (int i = 0; i < half; ++i) {
    const int dx = i % window_w - window_w / 2, dy = i / window_w - window_h / 2;
    pairs.push_back({dx, dy, -dx, -dy});
  }
  CheckMemoryBudget(context, 8 * g.total(), "cs_census descriptors");
  Transform(g, window_w, window_h, pairs, /*window_order=*/false, out);
}

bool WindowIsNotSinglePixel(int window_w, int window_h, std::string* error) {
  if (window_w * window_h != 1) return true;
  if (error != nullptr) *error = "window must be odd, 1..9 on each side and not 1x1, got 1x1 (options w, h)";
  return false;
}

bool CensusOptions::IsValid(std::string* error) const {
  return Schema().Check(*this, error) && WindowIsNotSinglePixel(window_w, window_h, error);
}

bool CsCensusOptions::IsValid(std::string* error) const {
  return Schema().Check(*this, error) && WindowIsNotSinglePixel(window_w, window_h, error);
}

}  // namespace stereo::census

STEREO_IGNORE_GCC105593_END
