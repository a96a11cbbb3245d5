// cbca's short-arm form (cbca_planes.h): the order of the passes over the disparity planes.
//
// Pass 1 reads the volume row by row, quantises all its disparities into plane rows and sums
// their horizontal segments. Then each plane on its own runs the remaining stages (stage 2 of an
// iteration fused with stage 1 of the next along the same lines, rows or column strips, in
// place), so that it stays in cache from stage to stage, and leaves its float means in place of
// its words; a last pass writes the planes back into the H x W x D volume. Every line and plane
// is one task fixed by the sizes, so the result does not depend on the thread count.
// The line kernels read prefixed lines (cbca_planes.h): pass 1's quantised rows, the column
// strips' lines and, written back by the column passes, the rows of the row passes all come
// prefixed out of their transposes.
#include "cbca_planes.h"

#include <algorithm>
#include <cfloat>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <new>
#include <string>

#if defined(__linux__)
#include <sys/mman.h>
#endif

#include "stereo/base/parallel.h"
#include "stereo/core/simd.h"

namespace stereo::aggregation::cbca_planes {
namespace {

int RoundUp16(int n) { return (n + 15) / 16 * 16; }

// The geometry of one frame's planes and arm words.
struct Layout {
  int w = 0, h = 0, wp = 0, hp = 0, nd = 0, dmin = 0;
  int far_offset = 0;    // far arms of cell x at disparity d: index far_offset + x - d
  int far_count = 0;     // far rows (horizontal) or columns (vertical) entries
  size_t plane = 0;      // hp * wp
  const uint16_t* FarRow(const PlaneBuffers& b, int y, int d) const {
    return &b.far_h[static_cast<size_t>(y) * far_count + far_offset - d];
  }
  const uint16_t* FarColumn(const PlaneBuffers& b, int x, int d) const {
    return &b.far_v[static_cast<size_t>(far_offset + x - d) * hp];
  }
};

// Arm pairs of one image row: out[x] = hi | lo << 8 for x < w.
inline void ArmPairsOfRow(const cv::Mat& lo, const cv::Mat& hi, int y, int w, uint16_t* out) {
  const int16_t* l = lo.ptr<int16_t>(y);
  const int16_t* r = hi.ptr<int16_t>(y);
  for (int x = 0; x < w; ++x) out[x] = static_cast<uint16_t>(r[x] | (l[x] << 8));
}

void BuildArms(const CrossArms& la, const CrossArms* ra, const Layout& g, PlaneBuffers* b) {
  b->near_h.resize(static_cast<size_t>(g.hp) * g.wp);
  b->near_v.resize(static_cast<size_t>(g.wp) * g.hp);
  b->far_h.resize(static_cast<size_t>(g.h) * g.far_count);
  b->far_v.resize(static_cast<size_t>(g.far_count) * g.hp);
  uint16_t* near_h = b->near_h.data();
  uint16_t* near_v = b->near_v.data();
  uint16_t* far_h = b->far_h.data();
  uint16_t* far_v = b->far_v.data();
  // Padding arm pairs are 0, far ones outside the right image kNoArmPair. The row arrays are
  // written once, row by row in parallel below, padding included (filling them whole first and
  // reading the Mats through at<>() cost ~40 % of this function); the transposed ones are filled
  // whole first, then their image entries are written.
  std::fill(near_v, near_v + b->near_v.size(), uint16_t{0});
  std::fill(far_v, far_v + b->far_v.size(), kNoArmPair);
  std::fill(near_h + static_cast<size_t>(g.h) * g.wp, near_h + b->near_h.size(), uint16_t{0});
  // Rows in parallel: each row writes its own entries of every array.
  ParallelFor(0, g.h, 16, [&](int y0, int y1) {
    for (int y = y0; y < y1; ++y) {
      uint16_t* nh = near_h + static_cast<size_t>(y) * g.wp;
      ArmPairsOfRow(la.left, la.right, y, g.w, nh);
      std::fill(nh + g.w, nh + g.wp, uint16_t{0});
      uint16_t* fh = far_h + static_cast<size_t>(y) * g.far_count;
      std::fill(fh, fh + g.far_count, kNoArmPair);
      if (ra != nullptr) ArmPairsOfRow(ra->left, ra->right, y, g.w, fh + g.far_offset);
      const int16_t* up = la.up.ptr<int16_t>(y);
      const int16_t* down = la.down.ptr<int16_t>(y);
      for (int x = 0; x < g.w; ++x) {
        near_v[static_cast<size_t>(x) * g.hp + y] = static_cast<uint16_t>(down[x] | (up[x] << 8));
      }
      if (ra == nullptr) continue;
      const int16_t* rup = ra->up.ptr<int16_t>(y);
      const int16_t* rdown = ra->down.ptr<int16_t>(y);
      uint16_t* fv = far_v + static_cast<size_t>(g.far_offset) * g.hp + y;
      for (int x = 0; x < g.w; ++x) {
        fv[static_cast<size_t>(x) * g.hp] = static_cast<uint16_t>(rdown[x] | (rup[x] << 8));
      }
    }
  });
}

// q = round((v - offset) * scale) with scale = 2^s, the largest power of two that maps the
// computable range [vmin, vmax] (in double: it may exceed FLT_MAX) into [0, kQuantMax].
Quant QuantOfRange(float vmin, float vmax) {
  Quant quant;
  if (vmin > vmax) return quant;  // nothing computable
  quant.offset = std::min(0.0f, vmin);
  const double range = static_cast<double>(vmax) - quant.offset;  // <= 2 FLT_MAX < 2^129
  int s = 0;
  if (range > 0.0) {
    int e = 0;
    std::frexp(range, &e);
    s = 16 - e;
    while (std::ldexp(range, s) > kQuantMax) --s;
  }
  s = std::clamp(s, -120, 100);  // 2^s and 2^-s stay normal floats
  quant.scale = std::ldexp(1.0f, s);
  quant.inv_scale = std::ldexp(1.0f, -s);
  quant.offset_scaled = quant.offset * quant.scale;
  quant.scale_first = s <= 0;
  return quant;
}

// A first guess at the frame's quantisation, for a stage's first frame (later frames try the
// previous one): the range of every kGuessRowStride-th volume row. Pass 1 folds the exact range
// and runs again where it gives another quantisation, so the guess only saves time: an eighth
// of a full scan (which cost ~10 ms of a KITTI frame's ~140), and a cost range is nearly always
// in the same power-of-two bucket on a sample of rows as on all of them.
constexpr int kGuessRowStride = 8;
Quant GuessQuant(const PlaneKernels& k, const CostVolume& volume) {
  const float* v = volume.data<float>();
  const size_t row = static_cast<size_t>(volume.width()) * volume.num_disparities();
  const int samples = (volume.height() + kGuessRowStride - 1) / kGuessRowStride;
  std::vector<float> lo(samples), hi(samples);
  ParallelFor(0, samples, 4, [&](int i0, int i1) {
    for (int i = i0; i < i1; ++i) {
      k.value_range(v + static_cast<size_t>(i) * kGuessRowStride * row, row, &lo[i], &hi[i]);
    }
  });
  return QuantOfRange(*std::min_element(lo.begin(), lo.end()), *std::max_element(hi.begin(), hi.end()));
}

bool SameQuant(const Quant& a, const Quant& b) {
  return a.offset == b.offset && a.scale == b.scale && a.inv_scale == b.inv_scale &&
         a.offset_scaled == b.offset_scaled && a.scale_first == b.scale_first;
}

struct Scratch {
  std::vector<uint32_t> rows, lines, row_sums;
  std::vector<float> means;
};
Scratch& ThreadScratch() {
  static thread_local Scratch s;
  return s;
}

}  // namespace

PlaneStorage::~PlaneStorage() { std::free(data_); }

uint32_t* PlaneStorage::Reserve(size_t words) {
  constexpr size_t kHugePage = size_t{2} << 20;
  const size_t bytes = (std::max<size_t>(words, 1) * sizeof(uint32_t) + kHugePage - 1) / kHugePage * kHugePage;
  if (bytes <= bytes_) return static_cast<uint32_t*>(data_);
  std::free(data_);
  data_ = std::aligned_alloc(kHugePage, bytes);
  bytes_ = data_ != nullptr ? bytes : 0;
  if (data_ == nullptr) throw std::bad_alloc();
#if defined(__linux__) && defined(MADV_HUGEPAGE)
  madvise(data_, bytes, MADV_HUGEPAGE);  // advice only, before the first touch
#endif
  return static_cast<uint32_t*>(data_);
}

void AggregateShortArms(const Context& context, const CrossArms& la, const CrossArms* ra,
                        const CbcaOptions& options, CostVolume* volume, PlaneBuffers* b) {
  const SimdLevel simd = ActiveSimd();
  const PlaneKernels* widest = simd == SimdLevel::kAvx512 ? Avx512PlaneKernels()
                               : simd == SimdLevel::kAvx2 ? Avx2PlaneKernels()
                                                          : nullptr;
  const PlaneKernels& k = widest != nullptr ? *widest : ScalarPlaneKernels();
  // The previous frame's quantisation where there is one, else a guess from a sample of rows
  // (pass 1 checks either, below).
  Quant quant = b->has_last_quant ? b->last_quant : GuessQuant(k, *volume);
  Layout g;
  g.w = volume->width();
  g.h = volume->height();
  g.nd = volume->num_disparities();
  g.dmin = volume->min_disparity();
  g.wp = RoundUp16(g.w);
  g.hp = RoundUp16(g.h);
  g.plane = static_cast<size_t>(g.hp) * g.wp;
  const int dmax = g.dmin + g.nd - 1;
  g.far_offset = std::max(0, dmax);
  g.far_count = g.far_offset + std::max(0, -g.dmin) + g.wp;  // x - d over x < wp, every d
  const size_t arm_words = 2 * g.plane + static_cast<size_t>(g.h + g.hp) * g.far_count;
  const size_t row_scratch = static_cast<size_t>(NumThreads()) * g.nd * g.wp * sizeof(uint32_t);
  CheckMemoryBudget(context, g.plane * g.nd * sizeof(uint32_t) + arm_words * sizeof(uint16_t) + row_scratch,
                    "cbca planes " + std::to_string(g.nd) + "x" + std::to_string(g.hp) + "x" +
                        std::to_string(g.wp) + " uint32 plus arm words and per-thread rows");
  BuildArms(la, ra, g, b);
  // Aligned planes (rows too: wp is a multiple of 16), so that pass 1 can stream them.
  uint32_t* planes = b->planes.Reserve(g.plane * g.nd);
  float* cells = volume->data<float>();
  const size_t cell_row = static_cast<size_t>(g.w) * g.nd;
  auto plane_row = [&](int kk, int y) { return planes + kk * g.plane + static_cast<size_t>(y) * g.wp; };
  int passes_done = 0;
  auto done = [&] {
    ++passes_done;
    if (context.progress) context.progress(static_cast<double>(passes_done) / (options.iterations + 1));
  };

  // Pass 1: quantise and sum the horizontal segments; the padding rows of every plane are 0.
  // It also finds the volume's range: if that range gives another quantisation than the one
  // tried, pass 1 runs again with that one, so the words never depend on the previous frame.
  std::vector<float> row_lo(g.h, FLT_MAX), row_hi(g.h, -FLT_MAX);
  auto pass1 = [&] {
    ParallelFor(0, g.h, 2, [&](int y0, int y1) {
      Scratch& s = ThreadScratch();
      s.rows.resize(static_cast<size_t>(g.nd) * g.wp);
      for (int y = y0; y < y1; ++y) {
        k.quantize_row(cells + y * cell_row, g.nd, g.w, quant, s.rows.data(), g.wp, &row_lo[y], &row_hi[y]);
        for (int kk = 0; kk < g.nd; ++kk) {
          k.line_sums(&s.rows[kk * static_cast<size_t>(g.wp)], &b->near_h[static_cast<size_t>(y) * g.wp],
                      g.FarRow(*b, y, g.dmin + kk), g.wp, plane_row(kk, y));
        }
      }
    });
  };
  pass1();
  float vmin = FLT_MAX, vmax = -FLT_MAX;
  for (int y = 0; y < g.h; ++y) {
    vmin = std::min(vmin, row_lo[y]);
    vmax = std::max(vmax, row_hi[y]);
  }
  const Quant exact = QuantOfRange(vmin, vmax);
  if (!SameQuant(exact, quant)) {
    quant = exact;
    pass1();
  }
  b->last_quant = quant;
  b->has_last_quant = true;
  if (g.hp > g.h) {
    for (int kk = 0; kk < g.nd; ++kk) std::fill(plane_row(kk, g.h), plane_row(kk, g.hp), 0u);
  }
  done();

  // Passes 2 .. iterations + 1 one plane at a time, so that a plane stays in cache from pass to
  // pass; the last one leaves the plane's float means in place of its words.
  const float empty = volume->polarity() == Polarity::kSimilarity ? -FLT_MAX : FLT_MAX;
  auto rows = [&](int kk, bool final) {
    for (int y = 0; y < g.h; ++y) {
      uint32_t* row = plane_row(kk, y);
      const uint16_t* near = &b->near_h[static_cast<size_t>(y) * g.wp];
      const uint16_t* far = g.FarRow(*b, y, g.dmin + kk);
      if (!final) {
        k.line_fused(row, near, far, g.wp, row);
      } else {
        k.line_means(row, near, far, g.wp, quant, empty, reinterpret_cast<float*>(row));
      }
    }
  };
  // A column pass writes prefixed rows (the next pass is always a row pass), their sums carried
  // from strip to strip in s.row_sums; the final one writes float means.
  auto columns = [&](int kk, bool final, Scratch& s) {
    std::fill(s.row_sums.begin(), s.row_sums.end(), 0u);
    for (int x0 = 0; x0 < g.wp; x0 += 16) {
      uint32_t* strip = planes + kk * g.plane + x0;
      k.strip_to_lines(strip, g.wp, g.hp, s.lines.data(), g.hp);
      for (int c = 0; c < 16; ++c) {
        uint32_t* line = &s.lines[c * static_cast<size_t>(g.hp)];
        const uint16_t* near = &b->near_v[static_cast<size_t>(x0 + c) * g.hp];
        const uint16_t* far = g.FarColumn(*b, x0 + c, g.dmin + kk);
        if (!final) k.line_fused(line, near, far, g.hp, line);
        else k.line_means(line, near, far, g.hp, quant, empty, &s.means[c * static_cast<size_t>(g.hp)]);
      }
      const uint32_t* out = s.lines.data();
      if (final) out = reinterpret_cast<const uint32_t*>(s.means.data());  // float bits
      k.lines_to_strip(out, g.hp, g.hp, strip, g.wp, final ? nullptr : s.row_sums.data());
    }
  };
  const int last = options.iterations - 1;
  ParallelFor(0, g.nd, 1, [&](int k0, int k1) {
    Scratch& s = ThreadScratch();
    s.lines.resize(16 * static_cast<size_t>(g.hp));
    s.row_sums.resize(g.hp);
    s.means.resize(16 * static_cast<size_t>(g.hp));  // a column pass's 16 lines of means
    for (int kk = k0; kk < k1; ++kk) {
      // Stage 2 of iteration t and stage 1 of t + 1 along columns for even t (horizontal-first
      // iterations end vertically), along rows for odd t.
      for (int t = 0; t < last; ++t) {
        if (t % 2 == 0) columns(kk, false, s); else rows(kk, false);
      }
      if (last % 2 == 0) columns(kk, true, s); else rows(kk, true);
    }
  });
  for (int t = 0; t < options.iterations - 1; ++t) done();
  // The planes' float means back into the volume.
  ParallelFor(0, g.h, 2, [&](int y0, int y1) {
    for (int y = y0; y < y1; ++y) {
      k.rows_to_cells(reinterpret_cast<const float*>(plane_row(0, y)), g.plane, g.w, g.nd,
                      cells + y * cell_row);
    }
  });
  done();
}

}  // namespace stereo::aggregation::cbca_planes
