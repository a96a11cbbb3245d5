// Winner-takes-all. The left view scans each pixel's contiguous cost curve. The right view walks
// the same memory in the same order and keeps, per right pixel, the best value seen so far in a
// buffer indexed so that the D candidates of one left pixel are contiguous (q = k + W-1-x, i.e.
// xr = W-1-min_disparity-q): vector-friendly and one pass over the volume for both views.
#include "stereo/aggregation/wta.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <type_traits>
#include <vector>

#include "stereo/core/simd.h"
#ifdef STEREO_SIMD_X86
#include <immintrin.h>
#endif

#include "stereo/base/error.h"
#include "wta_avx512.h"
#include "wta_float_avx512.h"
#include "wta_row.h"
#include "stereo/base/parallel.h"
#include "stereo/core/simd.h"

namespace stereo::aggregation {

namespace {

constexpr int kRowGrain = 4;
using wta_internal::kChunkedMaxDisparities;

// Sub-pixel offset for costs (lower is better) around the winner.
double SubpixelOffset(Subpixel mode, double cm, double c0, double cp) {
  if (mode == Subpixel::kParabola) {
    const double denom = cm - 2.0 * c0 + cp;
    return denom > 0.0 ? (cm - cp) / (2.0 * denom) : 0.0;
  }
  if (mode == Subpixel::kEquiangular) {
    const double denom = std::max(cm - c0, cp - c0);
    return denom > 0.0 ? (cm - cp) / (2.0 * denom) : 0.0;
  }
  return 0.0;
}

// Unique when b * (100 + u) < s * 100 for the best value s farther than 1 from the winner.
template <typename Get>
bool IsUnique(int uniqueness, int lo, int hi, int best, double b, const Get& get) {
  if (uniqueness == 0) return true;
  bool any = false;
  double s = 0.0;
  for (int k = lo; k <= hi; ++k) {
    if (k >= best - 1 && k <= best + 1) continue;
    const double v = get(k);
    if (!any || v < s) s = v;
    any = true;
  }
  return !any || b * (100.0 + uniqueness) < s * 100.0;
}

// Value as a cost (negated for similarity volumes), as double.
template <typename T, bool kSimilarity>
inline double AsCost(T v) {
  return kSimilarity ? -static_cast<double>(v) : static_cast<double>(v);
}

// BestIndex for float curves: the extreme value first (8 lanes at a time), then its first index.
// NaN values lose to every number (wta.h); a curve of NaNs only gives `lo`.
#ifdef STEREO_SIMD_X86
// The extreme of curve[*k .. hi] and best_value, 8 lanes at a time; *k ends at the scalar tail.
template <bool kSimilarity>
STEREO_TARGET_AVX2 float ExtremeFloatAvx2(const float* curve, int* k_inout, int hi, float best_value) {
  int k = *k_inout;
  __m256 vbest = _mm256_set1_ps(best_value);
  for (; k + 8 <= hi + 1; k += 8) {
    const __m256 v = _mm256_loadu_ps(curve + k);
    // min/max_ps return the second operand when either is NaN: vbest stays.
    vbest = kSimilarity ? _mm256_max_ps(v, vbest) : _mm256_min_ps(v, vbest);
  }
  alignas(32) float lanes[8];
  _mm256_store_ps(lanes, vbest);
  for (float v : lanes) best_value = kSimilarity ? std::max(best_value, v) : std::min(best_value, v);
  *k_inout = k;
  return best_value;
}

// BestIndex for uint16 costs with at least 16 candidates: the minimum 16 lanes at a time, then
// its first index.
STEREO_TARGET_AVX2 int BestIndexU16Avx2(const uint16_t* curve, int lo, int hi) {
  __m256i vmin = _mm256_set1_epi16(-1);
  int k = lo;
  for (; k + 16 <= hi + 1; k += 16) {
    vmin = _mm256_min_epu16(vmin, _mm256_loadu_si256(reinterpret_cast<const __m256i*>(curve + k)));
  }
  const __m128i m8 = _mm_min_epu16(_mm256_castsi256_si128(vmin), _mm256_extracti128_si256(vmin, 1));
  uint16_t best = static_cast<uint16_t>(_mm_extract_epi16(_mm_minpos_epu16(m8), 0));
  for (int t = k; t <= hi; ++t) best = std::min(best, curve[t]);
  const __m256i vb = _mm256_set1_epi16(static_cast<short>(best));
  for (k = lo; k + 16 <= hi + 1; k += 16) {
    const __m256i eq = _mm256_cmpeq_epi16(vb, _mm256_loadu_si256(reinterpret_cast<const __m256i*>(curve + k)));
    const unsigned mask = static_cast<unsigned>(_mm256_movemask_epi8(eq));
    if (mask != 0) return k + __builtin_ctz(mask) / 2;
  }
  for (; k <= hi; ++k) {
    if (curve[k] == best) return k;
  }
  return lo;  // not reached: best is one of the values
}
#endif

template <bool kSimilarity>
int BestIndexFloat(const float* curve, int lo, int hi, [[maybe_unused]] bool simd) {
  int first = lo;  // the first number
  while (first <= hi && curve[first] != curve[first]) ++first;
  if (first > hi) return lo;
  float best_value = curve[first];
  int k = first;
#ifdef STEREO_SIMD_X86
  if (simd) best_value = ExtremeFloatAvx2<kSimilarity>(curve, &k, hi, best_value);
#endif
  for (; k <= hi; ++k) {
    const float v = curve[k];
    if (kSimilarity ? v > best_value : v < best_value) best_value = v;
  }
  for (k = first; k <= hi; ++k) {
    if (curve[k] == best_value) return k;
  }
  return first;  // not reached: best_value is one of the values
}

// Index of the best value in curve[lo..hi] (first one on ties).
// `simd`: the AVX2 forms may run (ActiveSimd, simd.h); same result either way.
template <typename T, bool kSimilarity>
inline int BestIndex(const T* curve, int lo, int hi, [[maybe_unused]] bool simd) {
#ifdef STEREO_SIMD_X86
  if constexpr (std::is_same_v<T, uint16_t> && !kSimilarity) {
    if (simd && hi - lo + 1 >= 16) return BestIndexU16Avx2(curve, lo, hi);
  }
#endif
  if constexpr (std::is_same_v<T, float>) return BestIndexFloat<kSimilarity>(curve, lo, hi, simd);
  int best = lo;
  for (int k = lo + 1; k <= hi; ++k) {
    if (kSimilarity ? curve[k] > curve[best] : curve[k] < curve[best]) best = k;
  }
  return best;
}

// Right view, one row: best[q], index[q] over the volume row in left-pixel order. Index type I is
// int32_t (kNoIndex = -1) in general and uint16_t (kNoIndex = 0xFFFF) for uint16 cost volumes
// with fewer than 65535 disparities, where the AVX2 loop then updates 16 indices per blend
// instead of 8 (measured: the right view's share of wta ~1.6x faster).
template <typename I>
constexpr I kNoIndex = static_cast<I>(-1);

#ifdef STEREO_SIMD_X86
// One pixel's update of RightRowBest for whole 16-lane (uint16) or 8-lane (float) blocks; returns
// where the scalar tail starts.
STEREO_TARGET_AVX2 int RightStepU16Avx2(const uint16_t* c, uint16_t* b, uint16_t* ix, int nd) {
  // Strictly smaller takes the new index: v < o exactly where min(v, o) != o.
  const __m256i lanes = _mm256_setr_epi16(0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15);
  int k = 0;
  for (; k + 16 <= nd; k += 16) {
    const __m256i v = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(c + k));
    const __m256i o = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(b + k));
    const __m256i m = _mm256_min_epu16(v, o);
    const __m256i kept = _mm256_cmpeq_epi16(m, o);
    _mm256_storeu_si256(reinterpret_cast<__m256i*>(b + k), m);
    const __m256i kv = _mm256_add_epi16(_mm256_set1_epi16(static_cast<short>(k)), lanes);
    __m256i* i0 = reinterpret_cast<__m256i*>(ix + k);
    _mm256_storeu_si256(i0, _mm256_blendv_epi8(kv, _mm256_loadu_si256(i0), kept));
  }
  return k;
}

template <bool kSimilarity>
STEREO_TARGET_AVX2 int RightStepFloatAvx2(const float* c, float* b, int32_t* ix, int nd) {
  // 8 candidates per step; ordered comparisons are false for NaN, as in the scalar loop.
  const __m256i lanes = _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7);
  int k = 0;
  for (; k + 8 <= nd; k += 8) {
    const __m256 v = _mm256_loadu_ps(c + k);
    const __m256 o = _mm256_loadu_ps(b + k);
    const __m256 better = _mm256_cmp_ps(v, o, kSimilarity ? _CMP_GT_OQ : _CMP_LT_OQ);
    _mm256_storeu_ps(b + k, _mm256_blendv_ps(o, v, better));
    const __m256 kv = _mm256_castsi256_ps(_mm256_add_epi32(_mm256_set1_epi32(k), lanes));
    float* i0 = reinterpret_cast<float*>(ix + k);
    _mm256_storeu_ps(i0, _mm256_blendv_ps(_mm256_loadu_ps(i0), kv, better));
  }
  return k;
}
#endif

template <typename T, bool kSimilarity, typename I>
void RightRowBest(const T* row, int width, int nd, size_t stride, std::vector<T>* best,
                  std::vector<I>* index, [[maybe_unused]] bool simd) {
  const int span = width + nd - 1;
  // Start beyond every number (infinity for float), so that even the worst value improves on it.
  constexpr T kStart = std::numeric_limits<T>::has_infinity
                           ? (kSimilarity ? -std::numeric_limits<T>::infinity() : std::numeric_limits<T>::infinity())
                           : (kSimilarity ? std::numeric_limits<T>::lowest() : std::numeric_limits<T>::max());
  best->assign(span, kStart);
  index->assign(span, kNoIndex<I>);
  T* bv = best->data();
  I* bi = index->data();
  for (int x = 0; x < width; ++x) {
    const T* c = row + static_cast<size_t>(x) * stride;
    T* b = bv + (width - 1 - x);
    I* ix = bi + (width - 1 - x);
    int k = 0;
#ifdef STEREO_SIMD_X86
    if constexpr (std::is_same_v<T, uint16_t> && !kSimilarity && std::is_same_v<I, uint16_t>) {
      if (simd) k = RightStepU16Avx2(c, b, ix, nd);
    } else if constexpr (std::is_same_v<T, float> && std::is_same_v<I, int32_t>) {
      if (simd) k = RightStepFloatAvx2<kSimilarity>(c, b, ix, nd);
    }
#endif
    for (; k < nd; ++k) {
      if (kSimilarity ? c[k] > b[k] : c[k] < b[k]) {
        b[k] = c[k];
        ix[k] = static_cast<I>(k);
      }
    }
  }
}

#ifdef STEREO_SIMD_X86
// Right view of a uint16 cost row, by output chunk: for 16 consecutive q the candidates of pixel x
// are the 16 contiguous values at k0 = q0 - (W-1-x) of its curve, so a register keeps the running
// minimum and index over all x and nothing is stored until the chunk is done (the per-pixel update
// of RightRowBest re-loads what the previous pixel just stored, misaligned by one element, which
// stalls store forwarding). Same result: x ascending visits each q's k ascending and only a strict
// improvement takes the index. `data`, `data_end`: the whole volume, for the edge reads.
STEREO_TARGET_AVX2 void RightRowBestChunked16(const uint16_t* row, const uint16_t* data, const uint16_t* data_end,
                           int width, int nd, size_t stride, std::vector<uint16_t>* index) {
  const int span = width + nd - 1;
  const int chunks = (span + 15) / 16;
  index->resize(static_cast<size_t>(chunks) * 16);
  const __m256i lanes = _mm256_setr_epi16(0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15);
  const __m256i ones = _mm256_set1_epi16(1);
  const __m256i below = _mm256_set1_epi16(-1);
  const __m256i vnd = _mm256_set1_epi16(static_cast<short>(nd));
  for (int chunk = 0; chunk < chunks; ++chunk) {
    const int q0 = 16 * chunk;
    const RightChunk c = RightChunkPixels(width, nd, q0, 16);  // wta_avx512.h
    __m256i vmin = _mm256_set1_epi16(-1);
    __m256i vidx = _mm256_set1_epi16(-1);  // kNoIndex
    int k0 = c.k0;
    __m256i kv = _mm256_add_epi16(_mm256_set1_epi16(static_cast<short>(k0)), lanes);
    for (int x = c.x_begin; x <= c.x_end; ++x, ++k0, kv = _mm256_add_epi16(kv, ones)) {
      const uint16_t* src = row + static_cast<size_t>(x) * stride + k0;
      __m256i v;
      if (k0 >= 0 && k0 + 16 <= nd) {
        v = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(src));
      } else {
        // Lanes with k outside [0, nd) read a neighbour's curve or nothing: forced to the
        // maximum, which never strictly improves.
        if (src >= data && src + 16 <= data_end) {
          v = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(src));
        } else {
          alignas(32) uint16_t tmp[16];
          for (int i = 0; i < 16; ++i) {
            const int k = k0 + i;
            tmp[i] = k >= 0 && k < nd ? row[static_cast<size_t>(x) * stride + k] : uint16_t{0xFFFF};
          }
          v = _mm256_load_si256(reinterpret_cast<const __m256i*>(tmp));
        }
        const __m256i valid = _mm256_and_si256(_mm256_cmpgt_epi16(kv, below), _mm256_cmpgt_epi16(vnd, kv));
        v = _mm256_or_si256(v, _mm256_xor_si256(valid, below));
      }
      const __m256i m = _mm256_min_epu16(v, vmin);
      const __m256i kept = _mm256_cmpeq_epi16(m, vmin);
      vidx = _mm256_blendv_epi8(kv, vidx, kept);
      vmin = m;
    }
    _mm256_storeu_si256(reinterpret_cast<__m256i*>(index->data() + q0), vidx);
  }
}
#endif

#ifdef STEREO_SIMD_X86
// The AVX2 rows' sub-pixel fits (no uniqueness): the scalar loops below record each pixel's fit as
// integers, kd = dmin + k, num = cm - cp and twice = 2 * denom where the fit applies (else 0 and 1:
// an offset of +0.0, the loop's `offset = 0.0`), valid = 0 where the pixel has no candidate; then
// FinishSubpixelAvx2 does the loop's double division 4 pixels at a time and rounds kd + offset to
// float once, as the loop does: the same bits, without a call and a division per pixel (KITTI
// D = 128 under STEREO_SIMD=avx2: SubpixelOffset and its division were ~1/4 of the WTA rows).
struct SubpixelFits {
  std::vector<int32_t> kd, num, twice, valid;
  void Resize(int width) {
    for (auto* v : {&kd, &num, &twice, &valid}) {
      if (v->size() < static_cast<size_t>(width)) v->resize(width);
    }
  }
  void Invalid(int x) { kd[x] = 0, num[x] = 0, twice[x] = 1, valid[x] = 0; }
  // Costs at k - 1, k and k + 1 (read only when `inside`: lo < k < hi).
  template <typename Get>
  void Fit(int x, int kd_x, bool inside, bool parabola, const Get& get, int k) {
    kd[x] = kd_x, num[x] = 0, twice[x] = 1, valid[x] = -1;
    if (!inside) return;
    const int32_t cm = static_cast<int32_t>(get(k - 1)), c0 = static_cast<int32_t>(get(k)),
                  cp = static_cast<int32_t>(get(k + 1));
    const int32_t den = parabola ? cm - 2 * c0 + cp : std::max(cm - c0, cp - c0);
    if (den > 0) num[x] = cm - cp, twice[x] = 2 * den;
  }
};

// v[x .. x + 3] as doubles. A function, not a lambda in FinishSubpixelAvx2: a lambda does not take
// its enclosing function's target, so a portable build (no AVX baseline) could not inline the
// intrinsic into it.
STEREO_TARGET_AVX2 inline __m256d LoadAsDoubles(const std::vector<int32_t>& v, int x) {
  return _mm256_cvtepi32_pd(_mm_loadu_si128(reinterpret_cast<const __m128i*>(v.data() + x)));
}

STEREO_TARGET_AVX2 void FinishSubpixelAvx2(const SubpixelFits& f, int width, float* out) {
  const __m128 invalid = _mm_set1_ps(DisparityMap::kInvalid);
  int x = 0;
  for (; x + 4 <= width; x += 4) {
    const __m256d offset = _mm256_div_pd(LoadAsDoubles(f.num, x), LoadAsDoubles(f.twice, x));
    const __m128 value = _mm256_cvtpd_ps(_mm256_add_pd(LoadAsDoubles(f.kd, x), offset));
    const __m128 valid = _mm_castsi128_ps(_mm_loadu_si128(reinterpret_cast<const __m128i*>(f.valid.data() + x)));
    _mm_storeu_ps(out + x, _mm_blendv_ps(invalid, value, valid));
  }
  for (; x < width; ++x) {
    out[x] = f.valid[x] ? static_cast<float>(f.kd[x] + static_cast<double>(f.num[x]) / f.twice[x])
                        : DisparityMap::kInvalid;
  }
}
#endif

// One row of the volume (W x nd values, disparity innermost): left disparities to out, and the
// right view to rout when it is not null. `data`, `data_end`: readable memory around `row` (the
// whole volume, or just the row), for the vector edge reads of the right view.
template <typename T, bool kSimilarity, typename I>
void WtaRow(const T* row, [[maybe_unused]] const T* data, [[maybe_unused]] const T* data_end,
            int width, int nd, size_t stride, int dmin, const WtaOptions& options, float* out, float* rout,
            std::vector<T>* best, std::vector<I>* index_buffer) {
  std::vector<I>& index = *index_buffer;
  static const bool simd = static_cast<int>(ActiveSimd()) >= static_cast<int>(SimdLevel::kAvx2);
  [[maybe_unused]] static const bool avx512 = ActiveSimd() == SimdLevel::kAvx512;
  // uint16 costs without uniqueness or sub-pixel fit: the winner's index is the disparity (the
  // loops below skip the checks' bookkeeping, ~20 scalar instructions per pixel and view).
  [[maybe_unused]] const bool plain =
      std::is_same_v<T, uint16_t> && options.uniqueness == 0 && options.subpixel == Subpixel::kNone;
  // AVX-512, uint16 costs: the whole row's winners first (wta_avx512.h), then the loop below.
  [[maybe_unused]] const uint16_t* left_best = nullptr;
#ifdef STEREO_SIMD_X86
  if constexpr (std::is_same_v<T, uint16_t> && !kSimilarity) {
    if (avx512 && nd < 0xFFFF) {
      thread_local std::vector<uint16_t> winners;
      if (winners.size() < static_cast<size_t>(width)) winners.resize(width);
      LeftRowBestU16Avx512(row, width, nd, stride, dmin, winners.data());
      left_best = winners.data();
    }
  }
#endif
#ifdef STEREO_SIMD_X86
  // AVX-512, float costs, both views: the left winners and the right indices from one read.
  [[maybe_unused]] const int32_t* left_float = nullptr;
  if constexpr (std::is_same_v<T, float> && std::is_same_v<I, int32_t>) {
    if (avx512 && rout != nullptr) {
      thread_local std::vector<int32_t> winners;
      if (winners.size() < static_cast<size_t>(width)) winners.resize(width);
      BothViewsFloatAvx512<kSimilarity>(row, width, nd, stride, dmin, winners.data(), &index);
      left_float = winners.data();
    }
  }
#endif
  // AVX-512, uint16, a sub-pixel fit and no uniqueness: the offsets 16 pixels at a time.
  [[maybe_unused]] const bool parabola = options.subpixel == Subpixel::kParabola;
#ifdef STEREO_SIMD_X86
  const bool vector_fit = options.uniqueness == 0 && options.subpixel != Subpixel::kNone &&
                          SubpixelRowFits(width, nd, stride);
#else
  const bool vector_fit = false;
#endif
#ifdef STEREO_SIMD_X86
  if (left_best != nullptr && vector_fit) {
    LeftRowSubpixelU16Avx512(reinterpret_cast<const uint16_t*>(row), width, nd, stride, dmin, parabola, left_best,
                             out);
  }
  const bool vector_plain = left_best != nullptr && plain;  // the winners are the disparities
  if (vector_plain) LeftRowPlainU16Avx512(width, nd, dmin, left_best, out);
#else
  const bool vector_plain = false;
#endif
  // AVX2, uint16 costs, a sub-pixel fit and no uniqueness: the fits recorded, finished 4 at a time.
  [[maybe_unused]] const bool avx2_fit =
      std::is_same_v<T, uint16_t> && !kSimilarity && simd && !avx512 && vector_fit;
#ifdef STEREO_SIMD_X86
  thread_local SubpixelFits fits;
  if (avx2_fit) fits.Resize(width);
#endif
  for (int x = (left_best != nullptr && vector_fit) || vector_plain ? width : 0; x < width; ++x) {
    // Disparities whose match x - d lies inside the right image.
    const int lo = std::max(0, x - width + 1 - dmin), hi = std::min(nd - 1, x - dmin);
    if (lo > hi) {
#ifdef STEREO_SIMD_X86
      if (avx2_fit) fits.Invalid(x);
#endif
      out[x] = DisparityMap::kInvalid;
      continue;
    }
    const T* curve = row + static_cast<size_t>(x) * stride;
    int k;
#ifdef STEREO_SIMD_X86
    if constexpr (std::is_same_v<T, uint16_t> && !kSimilarity) {
      k = left_best != nullptr ? left_best[x] : BestIndex<T, kSimilarity>(curve, lo, hi, simd);
    } else if constexpr (std::is_same_v<T, float>) {
      k = left_float != nullptr ? left_float[x]
          : avx512              ? BestIndexFloatAvx512<kSimilarity>(curve, lo, hi)
                                : BestIndex<T, kSimilarity>(curve, lo, hi, simd);
    } else {
      k = BestIndex<T, kSimilarity>(curve, lo, hi, simd);
    }
#else
    k = BestIndex<T, kSimilarity>(curve, lo, hi, simd);
#endif
    if constexpr (std::is_same_v<T, uint16_t>) {
      if (plain) {
        out[x] = static_cast<float>(dmin + k);
        continue;
      }
    }
#ifdef STEREO_SIMD_X86
    if (avx2_fit) {
      fits.Fit(x, dmin + k, k > lo && k < hi, parabola, [&](int t) { return curve[t]; }, k);
      continue;
    }
#endif
    const auto get = [&](int t) { return AsCost<T, kSimilarity>(curve[t]); };
    if (!IsUnique(options.uniqueness, lo, hi, k, get(k), get)) {
      out[x] = DisparityMap::kInvalid;
      continue;
    }
    double offset = 0.0;
    if (options.subpixel != Subpixel::kNone && k > lo && k < hi) {
      offset = SubpixelOffset(options.subpixel, get(k - 1), get(k), get(k + 1));
    }
    out[x] = static_cast<float>(dmin + k + offset);
  }
#ifdef STEREO_SIMD_X86
  if (avx2_fit) FinishSubpixelAvx2(fits, width, out);
#endif
  if (rout == nullptr) return;
#ifdef STEREO_SIMD_X86
  if constexpr (std::is_same_v<T, uint16_t> && !kSimilarity && std::is_same_v<I, uint16_t>) {
    if (avx512 && nd < kChunkedMaxDisparities) {
      RightRowBestChunked32(row, width, nd, stride, &index);
      if (plain) {
        RightRowPlainU16Avx512(width, nd, dmin, index.data(), static_cast<int>(index.size()), rout);
        return;
      }
      if (vector_fit) {
        RightRowSubpixelU16Avx512(row, width, nd, stride, dmin, parabola, index.data(), static_cast<int>(index.size()),
                                  rout);
        return;
      }
    } else if (simd && nd < kChunkedMaxDisparities) {
      RightRowBestChunked16(row, data, data_end, width, nd, stride, &index);
    } else {
      RightRowBest<T, kSimilarity, I>(row, width, nd, stride, best, &index, simd);
    }
  } else if constexpr (std::is_same_v<T, float> && std::is_same_v<I, int32_t>) {
    if (left_float == nullptr) {  // else BothViewsFloatAvx512 filled index
      RightRowBest<T, kSimilarity, I>(row, width, nd, stride, best, &index, simd);
    }
  } else {
    RightRowBest<T, kSimilarity, I>(row, width, nd, stride, best, &index, simd);
  }
#else
  RightRowBest<T, kSimilarity, I>(row, width, nd, stride, best, &index, simd);
#endif
  for (int xr = 0; xr < width; ++xr) {
    const int q = width - 1 - dmin - xr;  // see the file comment
    // Candidates: d with xr + d inside the image.
    const int lo = std::max(0, -xr - dmin), hi = std::min(nd - 1, width - 1 - xr - dmin);
    if (lo > hi) {
#ifdef STEREO_SIMD_X86
      if (avx2_fit) fits.Invalid(xr);
#endif
      rout[xr] = DisparityMap::kInvalid;
      continue;
    }
    // No strict improvement over the initial extreme value: all candidates tie, take lo.
    const int k = index[q] == kNoIndex<I> ? lo : static_cast<int>(index[q]);
    if constexpr (std::is_same_v<T, uint16_t>) {
      if (plain) {
        rout[xr] = static_cast<float>(dmin + k);
        continue;
      }
    }
#ifdef STEREO_SIMD_X86
    if (avx2_fit) {
      const auto cost = [&](int t) { return row[static_cast<size_t>(xr + dmin + t) * stride + t]; };
      fits.Fit(xr, dmin + k, k > lo && k < hi, parabola, cost, k);
      continue;
    }
#endif
    const auto get = [&](int t) {
      return AsCost<T, kSimilarity>(row[static_cast<size_t>(xr + dmin + t) * stride + t]);
    };
    if (!IsUnique(options.uniqueness, lo, hi, k, get(k), get)) {
      rout[xr] = DisparityMap::kInvalid;
      continue;
    }
    double offset = 0.0;
    if (options.subpixel != Subpixel::kNone && k > lo && k < hi) {
      offset = SubpixelOffset(options.subpixel, get(k - 1), get(k), get(k + 1));
    }
    rout[xr] = static_cast<float>(dmin + k + offset);
  }
#ifdef STEREO_SIMD_X86
  if (avx2_fit) FinishSubpixelAvx2(fits, width, rout);
#endif
}

template <typename T, bool kSimilarity, typename I>
void WtaTyped(const CostVolume& cost, const WtaOptions& options, DisparityMap* left,
              DisparityMap* right) {
  const int width = cost.width(), height = cost.height(), nd = cost.num_disparities();
  const int dmin = cost.min_disparity();
  const T* data = cost.data<T>();
  const T* data_end = data + cost.num_elements();
  ParallelFor(0, height, kRowGrain, [&](int y0, int y1) {
    std::vector<T> best;
    std::vector<I> index;
    for (int y = y0; y < y1; ++y) {
      // Plain pointer arithmetic: the typed accessors check the type on every call.
      const T* row = data + static_cast<size_t>(y) * width * nd;
      WtaRow<T, kSimilarity, I>(row, data, data_end, width, nd, nd, dmin, options,
                                left->values.ptr<float>(y),
                                right == nullptr ? nullptr : right->values.ptr<float>(y), &best, &index);
    }
  });
}

template <typename T>
void WtaDispatch(const CostVolume& cost, const WtaOptions& options, DisparityMap* left,
                 DisparityMap* right) {
  if (cost.polarity() == Polarity::kCost) {
    if (std::is_same_v<T, uint16_t> && cost.num_disparities() < 65535) {
      WtaTyped<T, false, uint16_t>(cost, options, left, right);
    } else {
      WtaTyped<T, false, int32_t>(cost, options, left, right);
    }
  } else {
    WtaTyped<T, true, int32_t>(cost, options, left, right);
  }
}

}  // namespace

namespace wta_internal {

void WtaRowU16(const uint16_t* row, int width, int nd, int stride, int dmin, const WtaOptions& options,
               float* left, float* right, RowScratch* scratch) {
  const uint16_t* end = row + static_cast<size_t>(width) * stride;
  if (nd < 65535) {
    WtaRow<uint16_t, false, uint16_t>(row, row, end, width, nd, stride, dmin,
                                      options, left, right, &scratch->best, &scratch->index16);
  } else {
    WtaRow<uint16_t, false, int32_t>(row, row, end, width, nd, stride, dmin,
                                     options, left, right, &scratch->best, &scratch->index32);
  }
}

}  // namespace wta_internal

void ComputeWta(const Context&, const CostVolume& cost, const WtaOptions& options,
                DisparityMap* left, DisparityMap* right) {
  ThrowIfInvalid(options, "wta");
  if (cost.empty()) throw InvalidArgument("wta: the cost volume is empty (run a cost stage first)");
  if (left->values.rows != cost.height() || left->values.cols != cost.width() ||
      left->values.type() != CV_32FC1) {
    *left = DisparityMap(cost.width(), cost.height());
  }
  left->confidence.release();
  if (right != nullptr) {
    if (right->values.rows != cost.height() || right->values.cols != cost.width() ||
        right->values.type() != CV_32FC1) {
      *right = DisparityMap(cost.width(), cost.height());
    }
    right->confidence.release();
  }
  switch (cost.type()) {
    case CostType::kU8: WtaDispatch<uint8_t>(cost, options, left, right); break;
    case CostType::kU16: WtaDispatch<uint16_t>(cost, options, left, right); break;
    case CostType::kF32: WtaDispatch<float>(cost, options, left, right); break;
  }
}

void WtaStage::Run(const Context& context, StereoFrame* frame) const {
  ComputeWta(context, frame->cost, options_, &frame->disparity,
             options_.right ? &frame->disparity_right : nullptr);
}

}  // namespace stereo::aggregation
