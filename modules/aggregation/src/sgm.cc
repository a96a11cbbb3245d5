// SGM: two sweeps (top-left -> bottom-right with the "forward" half of the directions, then the
// mirrored sweep with the other half), run concurrently on two workers. Each sweep keeps, per
// direction, the path costs of the last one or two rows (a ring of row buffers) and sums its
// directions per row; the two row sums are merged into the output by whichever sweep comes
// second (integer addition, so the order does not change the result).
#include "stereo/aggregation/sgm.h"

#include <algorithm>
#include <array>
#include <cfloat>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <mutex>
#include <vector>

#ifdef __AVX2__
#include <immintrin.h>
#endif

#include "stereo/core/error.h"
#include "stereo/core/parallel.h"

namespace stereo::aggregation {

bool SgmOptions::IsValid(std::string* error) const {
  if (num_paths != 4 && num_paths != 8 && num_paths != 16) {
    *error = "paths must be 4, 8 or 16, got " + std::to_string(num_paths);
    return false;
  }
  if (!(p1 >= 0.0f)) {
    *error = "p1 must be >= 0, got " + std::to_string(p1);
    return false;
  }
  if (!(p2 >= p1)) {
    *error = "p2 must be >= p1 (" + std::to_string(p1) + "), got " + std::to_string(p2);
    return false;
  }
  if (!(float_scale > 0.0f) || !std::isfinite(float_scale)) {
    *error = "float_scale must be a finite number > 0, got " + std::to_string(float_scale);
    return false;
  }
  return true;
}

namespace {

constexpr int kMaxPenalty = 30000;  // integer units; keeps every bound in sgm.h below 2^24
constexpr int kPad = 8;             // guard elements before and after each pixel's path costs

struct Direction {
  int di, dj;  // p - r = (i - di, j - dj) in sweep coordinates; di == 0 only for the horizontal
};

std::vector<Direction> ForwardDirections(int num_paths) {
  std::vector<Direction> dirs = {{0, 1}, {1, 0}};
  if (num_paths >= 8) dirs.insert(dirs.end(), {{1, 1}, {1, -1}});
  if (num_paths >= 16) dirs.insert(dirs.end(), {{1, 2}, {1, -2}, {2, 1}, {2, -1}});
  return dirs;
}

struct Problem {
  const CostVolume* in = nullptr;
  int width = 0, height = 0, nd = 0;
  int ndp = 0;     // nd rounded up to a multiple of 16
  int stride = 0;  // ndp + 2 * kPad
  float scale = 1.0f;
  uint32_t cmax = 0;
  uint32_t p1 = 0, p2 = 0;
  bool adaptive = false;
  std::array<uint32_t, 256> p2_table{};
  std::vector<uint8_t> gray;  // rounded gray image, only for adaptive P2
  std::vector<Direction> dirs;
};

// Largest computable integer cost (see sgm.h).
uint32_t MaxCost(const CostVolume& in, float scale) {
  if (in.type() == CostType::kU8) return 255;
  const int h = in.height();
  const size_t row = static_cast<size_t>(in.width()) * in.num_disparities();
  std::vector<uint32_t> row_max(h, 0);
  ParallelFor(0, h, 8, [&](int y0, int y1) {
    for (int y = y0; y < y1; ++y) {
      uint32_t m = 0;
      if (in.type() == CostType::kU16) {
        const uint16_t* p = in.pixel<uint16_t>(y, 0);
        for (size_t i = 0; i < row; ++i) {
          const uint32_t v = p[i];
          if (v != 65535u && v > m) m = v;
        }
      } else {
        const float* p = in.pixel<float>(y, 0);
        float fm = 0.0f;
        for (size_t i = 0; i < row; ++i) {
          const float v = p[i];
          if (v < FLT_MAX && v > fm) fm = v;  // NaN and FLT_MAX fail the test
        }
        m = static_cast<uint32_t>(std::min(65535.0f, std::nearbyint(fm * scale)));
      }
      row_max[y] = m;
    }
  });
  return *std::max_element(row_max.begin(), row_max.end());
}

template <typename T>
inline T ConvertCost(uint8_t v, const Problem&) { return v; }
template <typename T>
inline T ConvertCost(uint16_t v, const Problem& p) { return v == 65535u ? p.cmax : v; }
template <typename T>
inline T ConvertCost(float v, const Problem& p) {
  if (!(v < FLT_MAX)) return static_cast<T>(p.cmax);
  const float s = std::nearbyint(std::max(v, 0.0f) * p.scale);
  return s >= static_cast<float>(p.cmax) ? static_cast<T>(p.cmax) : static_cast<T>(s);
}

// Integer costs of image row y in sweep order (reversed when backward), padded lanes = max.
template <typename T, typename In>
void FillCostRowTyped(const Problem& p, int y, bool backward, T* row) {
  constexpr T kMax = std::numeric_limits<T>::max();
  for (int j = 0; j < p.width; ++j) {
    const int x = backward ? p.width - 1 - j : j;
    const In* src = p.in->pixel<In>(y, x);
    T* dst = row + static_cast<size_t>(j) * p.stride + kPad;
    int k = 0;
#ifdef __AVX2__
    if constexpr (std::is_same_v<T, uint16_t> && std::is_same_v<In, uint8_t>) {
      for (; k + 16 <= p.nd; k += 16) {
        const __m128i b = _mm_loadu_si128(reinterpret_cast<const __m128i*>(src + k));
        _mm256_storeu_si256(reinterpret_cast<__m256i*>(dst + k), _mm256_cvtepu8_epi16(b));
      }
    }
#endif
    for (; k < p.nd; ++k) dst[k] = ConvertCost<T>(src[k], p);
    for (; k < p.ndp; ++k) dst[k] = kMax;
  }
}

template <typename T>
void FillCostRow(const Problem& p, int y, bool backward, T* row) {
  switch (p.in->type()) {
    case CostType::kU8: FillCostRowTyped<T, uint8_t>(p, y, backward, row); break;
    case CostType::kU16: FillCostRowTyped<T, uint16_t>(p, y, backward, row); break;
    case CostType::kF32: FillCostRowTyped<T, float>(p, y, backward, row); break;
  }
}

// One step of the recursion for one pixel and direction; returns min_k L(p, k).
// lp/l/c/s point at disparity index 0; lp[-1] and lp[ndp] are guard elements holding the max.
template <typename PathT, typename SumT>
inline PathT UpdatePath(const PathT* c, const PathT* lp, PathT minp, uint32_t p1, uint32_t p2,
                        int ndp, bool first, PathT* l, SumT* s) {
  constexpr uint64_t kMax = std::numeric_limits<PathT>::max();
  uint64_t minl = kMax;
  const uint64_t jump = static_cast<uint64_t>(minp) + p2;
  for (int k = 0; k < ndp; ++k) {
    uint64_t m = std::min<uint64_t>(lp[k], std::min<uint64_t>(lp[k - 1], lp[k + 1]) + p1);
    m = std::min(m, jump) - minp;
    const PathT v = static_cast<PathT>(std::min<uint64_t>(c[k] + m, kMax));
    l[k] = v;
    minl = std::min<uint64_t>(minl, v);
    s[k] = first ? static_cast<SumT>(v) : static_cast<SumT>(s[k] + v);
  }
  return static_cast<PathT>(minl);
}

#ifdef __AVX2__
// AVX2 version for 16-bit path costs: 16 disparities per instruction. Saturating adds of P1 are
// exact where it matters: a saturated candidate is >= 65535 >= minp + p2, another candidate.
template <typename SumT>
inline uint16_t UpdatePath16(const uint16_t* c, const uint16_t* lp, uint16_t minp, uint32_t p1,
                             uint32_t p2, int ndp, bool first, uint16_t* l, SumT* s) {
  const __m256i vp1 = _mm256_set1_epi16(static_cast<short>(p1));
  const __m256i vjump = _mm256_set1_epi16(static_cast<short>(minp + p2));  // <= cmax + p2
  const __m256i vminp = _mm256_set1_epi16(static_cast<short>(minp));
  __m256i vmin = _mm256_set1_epi16(-1);
  for (int k = 0; k < ndp; k += 16) {
    const __m256i a = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(lp + k));
    const __m256i b = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(lp + k - 1));
    const __m256i e = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(lp + k + 1));
    __m256i m = _mm256_min_epu16(_mm256_adds_epu16(_mm256_min_epu16(b, e), vp1), a);
    m = _mm256_sub_epi16(_mm256_min_epu16(m, vjump), vminp);
    const __m256i v =
        _mm256_adds_epu16(_mm256_loadu_si256(reinterpret_cast<const __m256i*>(c + k)), m);
    _mm256_storeu_si256(reinterpret_cast<__m256i*>(l + k), v);
    vmin = _mm256_min_epu16(vmin, v);
    if constexpr (std::is_same_v<SumT, uint16_t>) {
      __m256i* sp = reinterpret_cast<__m256i*>(s + k);
      _mm256_storeu_si256(sp, first ? v : _mm256_add_epi16(_mm256_loadu_si256(sp), v));
    } else {
      __m256i* s0 = reinterpret_cast<__m256i*>(s + k);
      __m256i* s1 = reinterpret_cast<__m256i*>(s + k + 8);
      const __m256i lo = _mm256_cvtepu16_epi32(_mm256_castsi256_si128(v));
      const __m256i hi = _mm256_cvtepu16_epi32(_mm256_extracti128_si256(v, 1));
      _mm256_storeu_si256(s0, first ? lo : _mm256_add_epi32(_mm256_loadu_si256(s0), lo));
      _mm256_storeu_si256(s1, first ? hi : _mm256_add_epi32(_mm256_loadu_si256(s1), hi));
    }
  }
  const __m128i m8 = _mm_min_epu16(_mm256_castsi256_si128(vmin), _mm256_extracti128_si256(vmin, 1));
  return static_cast<uint16_t>(_mm_extract_epi16(_mm_minpos_epu16(m8), 0));
}
#endif

template <typename PathT, typename SumT>
inline PathT Update(const PathT* c, const PathT* lp, PathT minp, uint32_t p1, uint32_t p2, int ndp,
                    bool first, PathT* l, SumT* s) {
#ifdef __AVX2__
  if constexpr (std::is_same_v<PathT, uint16_t>) {
    return UpdatePath16<SumT>(c, lp, minp, p1, p2, ndp, first, l, s);
  }
#endif
  return UpdatePath<PathT, SumT>(c, lp, minp, p1, p2, ndp, first, l, s);
}

// Merges per-row partial sums of the two sweeps into the output volume.
class RowMerger {
 public:
  RowMerger(const Problem& p, CostVolume* out)
      : p_(p), out_(out), mutexes_(p.height), done_(p.height, 0) {}

  template <typename SumT>
  void Merge(int y, bool backward, const SumT* sums) {
    std::lock_guard<std::mutex> lock(mutexes_[y]);
    const bool add = done_[y] != 0;
    done_[y] = 1;
    for (int j = 0; j < p_.width; ++j) {
      const int x = backward ? p_.width - 1 - j : j;
      const SumT* src = sums + static_cast<size_t>(j) * p_.stride + kPad;
      if (out_->type() == CostType::kU16) {
        uint16_t* dst = out_->pixel<uint16_t>(y, x);
        if (add) {
          for (int k = 0; k < p_.nd; ++k) dst[k] = static_cast<uint16_t>(dst[k] + src[k]);
        } else if constexpr (std::is_same_v<SumT, uint16_t>) {
          std::memcpy(dst, src, sizeof(uint16_t) * p_.nd);
        } else {
          for (int k = 0; k < p_.nd; ++k) dst[k] = static_cast<uint16_t>(src[k]);
        }
      } else {
        float* dst = out_->pixel<float>(y, x);
        for (int k = 0; k < p_.nd; ++k) {
          dst[k] = add ? dst[k] + static_cast<float>(src[k]) : static_cast<float>(src[k]);
        }
      }
    }
  }

 private:
  const Problem& p_;
  CostVolume* out_;
  std::vector<std::mutex> mutexes_;
  std::vector<uint8_t> done_;
};

template <typename PathT, typename SumT>
void Sweep(const Problem& p, bool backward, RowMerger* merger) {
  constexpr PathT kMax = std::numeric_limits<PathT>::max();
  const size_t row_elems = static_cast<size_t>(p.width) * p.stride;
  const int num_dirs = static_cast<int>(p.dirs.size());
  std::vector<PathT> cost_row(row_elems, kMax);
  std::vector<SumT> sum_row(row_elems, 0);
  // Per direction: ring of (di + 1) rows of path costs and minima (horizontal: 2 pixels).
  std::vector<std::vector<PathT>> rings(num_dirs);
  std::vector<std::vector<PathT>> ring_mins(num_dirs);
  for (int t = 0; t < num_dirs; ++t) {
    const int slots = p.dirs[t].di + 1;
    rings[t].assign(p.dirs[t].di == 0 ? 2 * p.stride : slots * row_elems, kMax);
    ring_mins[t].assign(p.dirs[t].di == 0 ? 2 : static_cast<size_t>(slots) * p.width, 0);
  }
  std::vector<PathT> zero(p.stride, kMax);  // L before a path starts: 0, guards max
  std::fill(zero.begin() + kPad, zero.begin() + kPad + p.ndp, PathT{0});
  const PathT* zero_costs = zero.data() + kPad;

  auto gray_at = [&](int i, int j) {
    const int y = backward ? p.height - 1 - i : i, x = backward ? p.width - 1 - j : j;
    return static_cast<int>(p.gray[static_cast<size_t>(y) * p.width + x]);
  };

  for (int i = 0; i < p.height; ++i) {
    const int y = backward ? p.height - 1 - i : i;
    FillCostRow<PathT>(p, y, backward, cost_row.data());
    for (int j = 0; j < p.width; ++j) {
      const PathT* c = cost_row.data() + static_cast<size_t>(j) * p.stride + kPad;
      SumT* s = sum_row.data() + static_cast<size_t>(j) * p.stride + kPad;
      for (int t = 0; t < num_dirs; ++t) {
        const Direction& r = p.dirs[t];
        const int pi = i - r.di, pj = j - r.dj;
        const bool starts = pi < 0 || pj < 0 || pj >= p.width;
        const PathT* lp;
        PathT minp;
        PathT* l;
        PathT* minl;
        if (r.di == 0) {
          lp = starts ? zero_costs : rings[t].data() + (pj & 1) * p.stride + kPad;
          minp = starts ? PathT{0} : ring_mins[t][pj & 1];
          l = rings[t].data() + (j & 1) * p.stride + kPad;
          minl = &ring_mins[t][j & 1];
        } else {
          const int slots = r.di + 1;
          const size_t prev_row = static_cast<size_t>(starts ? 0 : pi % slots);
          lp = starts ? zero_costs
                      : rings[t].data() + prev_row * row_elems + static_cast<size_t>(pj) * p.stride + kPad;
          minp = starts ? PathT{0} : ring_mins[t][prev_row * p.width + pj];
          const size_t cur_row = static_cast<size_t>(i % slots);
          l = rings[t].data() + cur_row * row_elems + static_cast<size_t>(j) * p.stride + kPad;
          minl = &ring_mins[t][cur_row * p.width + j];
        }
        uint32_t p2 = p.p2;
        if (p.adaptive && !starts) p2 = p.p2_table[std::abs(gray_at(i, j) - gray_at(pi, pj))];
        *minl = Update<PathT, SumT>(c, lp, minp, p.p1, p2, p.ndp, t == 0, l, s);
      }
    }
    merger->Merge<SumT>(y, backward, sum_row.data());
  }
}

template <typename PathT, typename SumT>
void RunSweeps(const Problem& p, RowMerger* merger) {
  ParallelFor(0, 2, 1, [&](int b, int e) {
    for (int s = b; s < e; ++s) Sweep<PathT, SumT>(p, s == 1, merger);
  });
}

#ifdef __AVX2__
// Costs of pixel (y, x) as uint16 with padded lanes = max, for the fused sweep.
inline void LoadPixelCosts16(const Problem& p, int y, int x, uint16_t* c) {
  int k = 0;
  switch (p.in->type()) {
    case CostType::kU8: {
      const uint8_t* src = p.in->pixel<uint8_t>(y, x);
      for (; k + 16 <= p.nd; k += 16) {
        const __m128i b = _mm_loadu_si128(reinterpret_cast<const __m128i*>(src + k));
        _mm256_store_si256(reinterpret_cast<__m256i*>(c + k), _mm256_cvtepu8_epi16(b));
      }
      for (; k < p.nd; ++k) c[k] = src[k];
      break;
    }
    case CostType::kU16: {
      const uint16_t* src = p.in->pixel<uint16_t>(y, x);
      for (; k < p.nd; ++k) c[k] = ConvertCost<uint16_t>(src[k], p);
      break;
    }
    case CostType::kF32: {
      const float* src = p.in->pixel<float>(y, x);
      for (; k < p.nd; ++k) c[k] = ConvertCost<uint16_t>(src[k], p);
      break;
    }
  }
  for (; k < p.ndp; ++k) c[k] = 0xFFFF;
}

// The same recursion as Sweep(), for uint16 path costs, with all directions of one pixel done
// together per 16-disparity chunk: the cost chunk is loaded once, the direction sum stays in a
// register and goes straight to the output row, which the sweep holds locked while it works on
// it (the other sweep, arriving second, adds to it).
template <int kDirs, typename SumT>
void FusedSweep16(const Problem& p, bool backward, CostVolume* out, std::vector<std::mutex>* locks,
                  std::vector<uint8_t>* done) {
  const size_t row_elems = static_cast<size_t>(p.width) * p.stride;
  std::vector<std::vector<uint16_t>> rings(kDirs);
  std::vector<std::vector<uint16_t>> ring_mins(kDirs);
  for (int t = 0; t < kDirs; ++t) {
    const int slots = p.dirs[t].di + 1;
    rings[t].assign(p.dirs[t].di == 0 ? 2 * p.stride : slots * row_elems, 0xFFFF);
    ring_mins[t].assign(p.dirs[t].di == 0 ? 2 : static_cast<size_t>(slots) * p.width, 0);
  }
  std::vector<uint16_t> zero(p.stride, 0xFFFF);
  std::fill(zero.begin() + kPad, zero.begin() + kPad + p.ndp, uint16_t{0});
  alignas(32) uint16_t c[1024 + 16];
  alignas(32) SumT sums[1024 + 16];
  const bool direct = std::is_same_v<SumT, uint16_t> && p.nd % 16 == 0;
  const bool direct_u8 = p.in->type() == CostType::kU8 && p.nd % 16 == 0;

  for (int i = 0; i < p.height; ++i) {
    const int y = backward ? p.height - 1 - i : i;
    std::lock_guard<std::mutex> lock((*locks)[y]);
    const bool add = (*done)[y] != 0;
    (*done)[y] = 1;
    // Streamed stores are weakly ordered: fence them before the row lock is released.
    struct Fence { ~Fence() { _mm_sfence(); } } fence;
    // Row pointers of every direction's ring for this row (no divisions in the pixel loop).
    uint16_t* prev_row[kDirs];
    uint16_t* cur_row[kDirs];
    uint16_t* prev_mins[kDirs];
    uint16_t* cur_mins[kDirs];
    bool row_starts[kDirs];
    for (int t = 0; t < kDirs; ++t) {
      const Direction& r = p.dirs[t];
      if (r.di == 0) continue;
      const int slots = r.di + 1;
      row_starts[t] = i - r.di < 0;
      const size_t prev_slot = static_cast<size_t>(row_starts[t] ? 0 : (i - r.di) % slots);
      const size_t cur_slot = static_cast<size_t>(i % slots);
      prev_row[t] = rings[t].data() + prev_slot * row_elems + kPad;
      cur_row[t] = rings[t].data() + cur_slot * row_elems + kPad;
      prev_mins[t] = ring_mins[t].data() + prev_slot * p.width;
      cur_mins[t] = ring_mins[t].data() + cur_slot * p.width;
    }
    for (int j = 0; j < p.width; ++j) {
      const int x = backward ? p.width - 1 - j : j;
      // uint8 volumes with whole chunks are widened in the chunk loop, others staged in c.
      const uint8_t* c8 = direct_u8 ? p.in->pixel<uint8_t>(y, x) : nullptr;
      if (!direct_u8) LoadPixelCosts16(p, y, x, c);
      const uint16_t* lp[kDirs];
      uint16_t* l[kDirs];
      uint16_t* minl[kDirs];
      __m256i vjump[kDirs], vminp[kDirs], vmin[kDirs];
      const __m256i vp1 = _mm256_set1_epi16(static_cast<short>(p.p1));
#pragma GCC unroll 8
      for (int t = 0; t < kDirs; ++t) {
        const Direction& r = p.dirs[t];
        const int pi = i - r.di, pj = j - r.dj;
        uint16_t minp;
        bool starts;
        if (r.di == 0) {
          starts = pj < 0;
          lp[t] = starts ? zero.data() + kPad : rings[t].data() + (pj & 1) * p.stride + kPad;
          minp = starts ? 0 : ring_mins[t][pj & 1];
          l[t] = rings[t].data() + (j & 1) * p.stride + kPad;
          minl[t] = &ring_mins[t][j & 1];
        } else {
          starts = row_starts[t] || pj < 0 || pj >= p.width;
          lp[t] = starts ? zero.data() + kPad : prev_row[t] + static_cast<size_t>(pj) * p.stride;
          minp = starts ? 0 : prev_mins[t][pj];
          l[t] = cur_row[t] + static_cast<size_t>(j) * p.stride;
          minl[t] = &cur_mins[t][j];
        }
        uint32_t p2 = p.p2;
        if (p.adaptive && !starts) {
          const int yp = backward ? p.height - 1 - pi : pi, xp = backward ? p.width - 1 - pj : pj;
          p2 = p.p2_table[std::abs(static_cast<int>(p.gray[static_cast<size_t>(y) * p.width + x]) -
                                   static_cast<int>(p.gray[static_cast<size_t>(yp) * p.width + xp]))];
        }
        vjump[t] = _mm256_set1_epi16(static_cast<short>(minp + p2));
        vminp[t] = _mm256_set1_epi16(static_cast<short>(minp));
        vmin[t] = _mm256_set1_epi16(-1);
      }
      uint16_t* dst16 = direct ? out->pixel<uint16_t>(y, x) : nullptr;
      for (int k = 0; k < p.ndp; k += 16) {
        const __m256i cv =
            direct_u8 ? _mm256_cvtepu8_epi16(_mm_loadu_si128(reinterpret_cast<const __m128i*>(c8 + k)))
                      : _mm256_load_si256(reinterpret_cast<const __m256i*>(c + k));
        __m256i sum = _mm256_setzero_si256();
        __m256i sum_lo = _mm256_setzero_si256(), sum_hi = _mm256_setzero_si256();
#pragma GCC unroll 8
        for (int t = 0; t < kDirs; ++t) {
          const __m256i a = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(lp[t] + k));
          const __m256i b = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(lp[t] + k - 1));
          const __m256i e = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(lp[t] + k + 1));
          __m256i m = _mm256_min_epu16(_mm256_adds_epu16(_mm256_min_epu16(b, e), vp1), a);
          m = _mm256_sub_epi16(_mm256_min_epu16(m, vjump[t]), vminp[t]);
          const __m256i v = _mm256_adds_epu16(cv, m);
          _mm256_storeu_si256(reinterpret_cast<__m256i*>(l[t] + k), v);
          vmin[t] = _mm256_min_epu16(vmin[t], v);
          if constexpr (std::is_same_v<SumT, uint16_t>) {
            sum = _mm256_add_epi16(sum, v);
          } else {
            sum_lo = _mm256_add_epi32(sum_lo, _mm256_cvtepu16_epi32(_mm256_castsi256_si128(v)));
            sum_hi = _mm256_add_epi32(sum_hi, _mm256_cvtepu16_epi32(_mm256_extracti128_si256(v, 1)));
          }
        }
        if constexpr (std::is_same_v<SumT, uint16_t>) {
          if (direct) {
            // dst16 + k is 32-byte aligned (64-byte aligned volume, nd % 16 == 0). The first
            // sweep's row is not read again soon: stream it past the cache (no read-for-ownership).
            __m256i* o = reinterpret_cast<__m256i*>(dst16 + k);
            if (add) {
              _mm256_store_si256(o, _mm256_add_epi16(_mm256_load_si256(o), sum));
            } else {
              _mm256_stream_si256(o, sum);
            }
          } else {
            _mm256_store_si256(reinterpret_cast<__m256i*>(sums + k), sum);
          }
        } else {
          _mm256_store_si256(reinterpret_cast<__m256i*>(sums + k), sum_lo);
          _mm256_store_si256(reinterpret_cast<__m256i*>(sums + k + 8), sum_hi);
        }
      }
#pragma GCC unroll 8
      for (int t = 0; t < kDirs; ++t) {
        const __m128i m8 = _mm_min_epu16(_mm256_castsi256_si128(vmin[t]), _mm256_extracti128_si256(vmin[t], 1));
        *minl[t] = static_cast<uint16_t>(_mm_extract_epi16(_mm_minpos_epu16(m8), 0));
      }
      if (direct) continue;
      if (out->type() == CostType::kU16) {
        uint16_t* dst = out->pixel<uint16_t>(y, x);
        for (int k = 0; k < p.nd; ++k) dst[k] = static_cast<uint16_t>((add ? dst[k] : 0) + sums[k]);
      } else {
        float* dst = out->pixel<float>(y, x);
        for (int k = 0; k < p.nd; ++k) {
          dst[k] = add ? dst[k] + static_cast<float>(sums[k]) : static_cast<float>(sums[k]);
        }
      }
    }
  }
}

template <typename SumT>
void RunFusedSweeps(const Problem& p, CostVolume* out) {
  std::vector<std::mutex> locks(p.height);
  std::vector<uint8_t> done(p.height, 0);
  ParallelFor(0, 2, 1, [&](int b, int e) {
    for (int s = b; s < e; ++s) {
      const bool backward = s == 1;
      switch (p.dirs.size()) {
        case 2: FusedSweep16<2, SumT>(p, backward, out, &locks, &done); break;
        case 4: FusedSweep16<4, SumT>(p, backward, out, &locks, &done); break;
        default: FusedSweep16<8, SumT>(p, backward, out, &locks, &done); break;
      }
    }
  });
}
#endif

}  // namespace

void AggregateSgm(const Context& context, const CostVolume& in, const Image& left,
                  const SgmOptions& options, CostVolume* out) {
  std::string error;
  if (!options.IsValid(&error)) throw InvalidArgument("sgm: " + error);
  if (in.empty()) throw InvalidArgument("sgm: the input cost volume is empty");
  if (in.polarity() != Polarity::kCost) {
    throw InvalidArgument("sgm: needs a cost volume (lower is better), got a similarity volume; "
                          "SGM's penalties are only meaningful for costs");
  }
  if (out == &in) throw InvalidArgument("sgm: the output volume must not be the input volume");
  Problem p;
  p.in = &in;
  p.width = in.width();
  p.height = in.height();
  p.nd = in.num_disparities();
  p.ndp = (p.nd + 15) / 16 * 16;
  p.stride = p.ndp + 2 * kPad;
  p.dirs = ForwardDirections(options.num_paths);
  const float unit = in.type() == CostType::kF32 ? options.float_scale : 1.0f;
  p.scale = options.float_scale;
  const double p1 = std::nearbyint(static_cast<double>(options.p1) * unit);
  const double p2 = std::nearbyint(static_cast<double>(options.p2) * unit);
  if (p2 > kMaxPenalty) {
    throw InvalidArgument("sgm: p2 = " + std::to_string(options.p2) + " gives " +
                          std::to_string(p2) + " integer cost units; at most " +
                          std::to_string(kMaxPenalty) + " are supported (lower p2 or float_scale)");
  }
  p.p1 = static_cast<uint32_t>(p1);
  p.p2 = static_cast<uint32_t>(p2);
  p.adaptive = options.adaptive_p2;
  if (p.adaptive) {
    if (left.empty() || left.width() != p.width || left.height() != p.height) {
      throw InvalidArgument("sgm: adaptive_p2 needs the left image of the volume's size " +
                            std::to_string(p.width) + "x" + std::to_string(p.height));
    }
    for (int g = 0; g < 256; ++g) p.p2_table[g] = std::max(p.p1, p.p2 / static_cast<uint32_t>(g + 1));
    cv::Mat gray = left.Gray();
    p.gray.resize(static_cast<size_t>(p.width) * p.height);
    for (int y = 0; y < p.height; ++y) {
      const float* row = gray.ptr<float>(y);
      for (int x = 0; x < p.width; ++x) {
        p.gray[static_cast<size_t>(y) * p.width + x] =
            static_cast<uint8_t>(std::clamp(std::nearbyint(row[x]), 0.0f, 255.0f));
      }
    }
  }
  p.cmax = MaxCost(in, p.scale);

  const uint64_t path_bound = static_cast<uint64_t>(p.cmax) + p.p2;
  const bool path16 = path_bound <= 65535u;
  const bool out16 = path_bound * options.num_paths <= 65535u;
  const CostType out_type = out16 ? CostType::kU16 : CostType::kF32;
  const size_t scratch = 2 * static_cast<size_t>(p.width) * p.stride * (path16 ? 2 : 4) * 16;
  CheckMemoryBudget(context, in.num_elements() * CostTypeSize(out_type) + scratch,
                    "sgm output volume " + std::to_string(p.width) + "x" + std::to_string(p.height) +
                        "x" + std::to_string(p.nd) + " " + CostTypeName(out_type) + " + path buffers");
  out->Reset(p.width, p.height, in.min_disparity(), p.nd, out_type, Polarity::kCost);
#ifdef __AVX2__
  if (path16 && p.ndp <= 1024) {
    if (out16) {
      RunFusedSweeps<uint16_t>(p, out);
    } else {
      RunFusedSweeps<uint32_t>(p, out);
    }
    return;
  }
#endif
  RowMerger merger(p, out);
  if (path16 && out16) {
    RunSweeps<uint16_t, uint16_t>(p, &merger);
  } else if (path16) {
    RunSweeps<uint16_t, uint32_t>(p, &merger);
  } else {
    RunSweeps<uint32_t, uint32_t>(p, &merger);
  }
}

void SgmStage::Run(const Context& context, StereoFrame* frame) const {
  CostVolume out;
  AggregateSgm(context, frame->cost, frame->left, options_, &out);
  frame->cost = std::move(out);
}

}  // namespace stereo::aggregation
