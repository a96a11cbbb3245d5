// Scalar SGM sweeps, written to follow the recursion of sgm.h closely: per sweep and row, the
// integer cost row, then every pixel's directions one after another, then the row's direction
// sums merged into the output (RowMerger). Used for uint32 path costs, for builds without AVX2
// and for more than 1024 disparities.
#include <algorithm>
#include <cfloat>
#include <cmath>
#include <cstring>
#include <limits>
#include <mutex>
#include <type_traits>

#include "sgm_internal.h"
#include "stereo/base/parallel.h"

namespace stereo::aggregation::sgm_internal {

std::vector<Direction> ForwardDirections(int num_paths) {
  const int n = num_paths >= 16 ? 8 : num_paths >= 8 ? 4 : 2;
  return std::vector<Direction>(kForwardDirectionOrder, kForwardDirectionOrder + n);
}

// Cmax of sgm.h: the declared bound when there is one, else the largest computable cost.
uint32_t MaxCost(const CostVolume& in, float scale) {
  const double bound = in.cost_bound();
  if (bound > 0.0) {
    const double units = in.type() == CostType::kF32 ? std::nearbyint(bound * scale) : std::floor(bound);
    const double type_max = in.type() == CostType::kU8 ? 255.0 : 65535.0;
    return static_cast<uint32_t>(std::min(units, type_max));
  }
  const int h = in.height();
  const size_t row = static_cast<size_t>(in.width()) * in.num_disparities();
  std::vector<uint32_t> row_max(h, 0);
  ParallelFor(0, h, 8, [&](int y0, int y1) {
    for (int y = y0; y < y1; ++y) {
      uint32_t m = 0;
      if (in.type() == CostType::kU8) {
        const uint8_t* p = in.pixel<uint8_t>(y, 0);
        uint8_t m8 = 0;
        for (size_t i = 0; i < row; ++i) {
          const uint8_t v = p[i];
          m8 = std::max<uint8_t>(m8, v == 255 ? 0 : v);
        }
        m = m8;
      } else if (in.type() == CostType::kU16) {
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

namespace {

// Integer costs of image row y in sweep order (reversed when backward), padded lanes = max.
template <typename T, typename In>
void FillCostRowTyped(const Problem& p, int y, bool backward, T* row) {
  constexpr T kMax = std::numeric_limits<T>::max();
  for (int j = 0; j < p.width; ++j) {
    const int x = backward ? p.width - 1 - j : j;
    const In* src = p.in->pixel<In>(y, x);
    T* dst = row + static_cast<size_t>(j) * p.stride + kPad;
    int k = 0;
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
inline PathT Update(const PathT* c, const PathT* lp, PathT minp, uint32_t p1, uint32_t p2,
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
    if (i > 0) RowSwept(p);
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
  RowSwept(p);
}

template <typename PathT, typename SumT>
void RunSweeps(const Problem& p, RowMerger* merger) {
  ParallelFor(0, 2, 1, [&](int b, int e) {
    for (int s = b; s < e; ++s) Sweep<PathT, SumT>(p, s == 1, merger);
  });
}

}  // namespace

void RunScalarSweeps(const Problem& p, bool path16, CostVolume* out) {
  RowMerger merger(p, out);
  if (path16 && out->type() == CostType::kU16) {
    RunSweeps<uint16_t, uint16_t>(p, &merger);
  } else if (path16) {
    RunSweeps<uint16_t, uint32_t>(p, &merger);
  } else {
    RunSweeps<uint32_t, uint32_t>(p, &merger);
  }
}

}  // namespace stereo::aggregation::sgm_internal
