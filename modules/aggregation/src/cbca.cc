// Cross-based aggregation, one disparity slice at a time. Every disparity is independent (its
// support regions depend on d only through the right image's arms), so all passes of a slice run
// on H x W scratch that stays in cache instead of on whole-volume temporaries:
//   the volume is read in blocks of kDisparityBlock disparities into a D-major copy (one strided
//   read per block, not per disparity), each slice is aggregated and written back into the block,
//   and the block is scattered into the output.
// One pass = two stages on a slice:
//   stage 1 sums every cell's own segment (horizontal or vertical) into float sums plus uint16
//           summed weights;
//   stage 2 sums those over the other direction's segment of the pixel and normalises.
// Segment sums are differences of prefix sums accumulated in double in a fixed order (x along
// rows, y down columns), so results do not depend on the thread count.
#include "stereo/aggregation/cbca.h"

#include <algorithm>
#include <cfloat>
#include <cstdint>
#include <vector>

#include "stereo/core/error.h"
#include "stereo/core/parallel.h"
#include "volume_access.h"

namespace stereo::aggregation {

bool CbcaOptions::IsValid(std::string* error) const {
  if (!arms().IsValid(error)) return false;
  if (iterations < 1 || iterations > 16) {
    *error = "iterations must be in 1..16, got " + std::to_string(iterations);
    return false;
  }
  return true;
}

CrossArmOptions CbcaOptions::arms() const {
  CrossArmOptions a;
  a.l1 = l1;
  a.l2 = l2;
  a.tau1 = tau1;
  a.tau2 = tau2;
  return a;
}

namespace {

// 16 floats = one cache line of a pixel's disparity vector.
constexpr int kDisparityBlock = 16;

// Per-worker scratch for one H x W slice.
struct SliceScratch {
  std::vector<float> value;        // current values (FLT_MAX where weight is 0)
  std::vector<uint8_t> weight;     // 0/1 weights of `value`
  std::vector<float> sum;          // stage-1 sums
  std::vector<uint16_t> count;     // stage-1 summed weights
  std::vector<int16_t> left, right, up, down;  // arms of this disparity (intersected)
  std::vector<double> prefix;      // row prefix (W + 1) or column prefix ((H + 1) x W)
  std::vector<int32_t> prefix_w;
  std::vector<int32_t> index_a, index_b;  // one row's segment bounds as prefix indices

  SliceScratch(int w, int h)
      : value(static_cast<size_t>(w) * h), weight(value.size()), sum(value.size()),
        count(value.size()), left(value.size()), right(value.size()), up(value.size()),
        down(value.size()), prefix(static_cast<size_t>(w) * (h + 1)), prefix_w(prefix.size()),
        index_a(w), index_b(w) {}
};

// Arms of slice k: the left image's arm, intersected with the right image's arm at x - d when
// enabled and inside the image.
void SliceArms(const CrossArms& la, const CrossArms& ra, bool use_right, int w, int h, int d,
               SliceScratch* s) {
  const cv::Mat* lm[4] = {&la.left, &la.right, &la.up, &la.down};
  const cv::Mat* rm[4] = {&ra.left, &ra.right, &ra.up, &ra.down};
  int16_t* dst[4] = {s->left.data(), s->right.data(), s->up.data(), s->down.data()};
  // Columns x with 0 <= x - d < w take the intersection.
  const int xb = std::clamp(d, 0, w), xe = std::clamp(w + d, 0, w);
  for (int a = 0; a < 4; ++a) {
    for (int y = 0; y < h; ++y) {
      const int16_t* l = lm[a]->ptr<int16_t>(y);
      int16_t* o = dst[a] + static_cast<size_t>(y) * w;
      std::copy(l, l + w, o);
      if (!use_right) continue;
      const int16_t* r = rm[a]->ptr<int16_t>(y);
      for (int x = xb; x < xe; ++x) o[x] = std::min(o[x], r[x - d]);
    }
  }
}

// Writes one row of segment results from prefix differences at [a, b): stage 1 stores sums and
// counts, stage 2 (normalise) means (FLT_MAX for empty) and 0/1 weights. `stride` scales the
// prefix indices (1 along a row, W down a column).
void WriteSegments(int n, const double* __restrict prefix, const int32_t* __restrict prefix_w,
                   const int32_t* __restrict a, const int32_t* __restrict b, bool normalise,
                   float* __restrict out, uint16_t* __restrict out_count, float* __restrict mean,
                   uint8_t* __restrict mean_weight) {
  if (normalise) {
    for (int i = 0; i < n; ++i) {
      // Branch-free so that the loop vectorises: divide by max(c, 1), then select.
      const double sum = prefix[b[i]] - prefix[a[i]];
      const int32_t c = prefix_w[b[i]] - prefix_w[a[i]];
      const float q = static_cast<float>(sum / static_cast<double>(std::max(c, 1)));
      mean[i] = c > 0 ? q : FLT_MAX;
      mean_weight[i] = static_cast<uint8_t>(c > 0);
    }
  } else {
    for (int i = 0; i < n; ++i) {
      out[i] = static_cast<float>(prefix[b[i]] - prefix[a[i]]);
      out_count[i] = static_cast<uint16_t>(prefix_w[b[i]] - prefix_w[a[i]]);
    }
  }
}

// Horizontal segment sums of (src, src_w) over each pixel's [x - left, x + right].
template <typename W>
void Horizontal(int w, int h, const float* __restrict src, const W* __restrict src_w,
                SliceScratch* s, bool normalise) {
  double* __restrict prefix = s->prefix.data();
  int32_t* __restrict prefix_w = s->prefix_w.data();
  int32_t* __restrict a = s->index_a.data();
  int32_t* __restrict b = s->index_b.data();
  for (int y = 0; y < h; ++y) {
    const size_t row = static_cast<size_t>(y) * w;
    // Running sums in registers: reloading prefix[x] would put a store-to-load round trip on
    // the dependency chain of every element.
    double run = 0.0;
    int32_t run_w = 0;
    prefix[0] = 0.0;
    prefix_w[0] = 0;
    for (int x = 0; x < w; ++x) {
      const int wt = src_w[row + x];
      run += wt ? static_cast<double>(src[row + x]) : 0.0;
      run_w += wt;
      prefix[x + 1] = run;
      prefix_w[x + 1] = run_w;
    }
    const int16_t* __restrict al = s->left.data() + row;
    const int16_t* __restrict ar = s->right.data() + row;
    for (int x = 0; x < w; ++x) {
      a[x] = x - al[x];
      b[x] = x + ar[x] + 1;
    }
    WriteSegments(w, prefix, prefix_w, a, b, normalise, s->sum.data() + row, s->count.data() + row,
                  s->value.data() + row, s->weight.data() + row);
  }
}

// The same over each pixel's vertical segment [y - up, y + down], via column prefix sums built
// row by row.
template <typename W>
void Vertical(int w, int h, const float* __restrict src, const W* __restrict src_w,
              SliceScratch* s, bool normalise) {
  double* __restrict prefix = s->prefix.data();
  int32_t* __restrict prefix_w = s->prefix_w.data();
  int32_t* __restrict a = s->index_a.data();
  int32_t* __restrict b = s->index_b.data();
  std::fill(prefix, prefix + w, 0.0);
  std::fill(prefix_w, prefix_w + w, 0);
  for (int y = 0; y < h; ++y) {
    const size_t row = static_cast<size_t>(y) * w;
    const double* __restrict p0 = prefix + row;
    double* __restrict p1 = prefix + row + w;
    const int32_t* __restrict q0 = prefix_w + row;
    int32_t* __restrict q1 = prefix_w + row + w;
    const float* __restrict v = src + row;
    const W* __restrict vw = src_w + row;
    for (int x = 0; x < w; ++x) {
      p1[x] = p0[x] + (vw[x] ? static_cast<double>(v[x]) : 0.0);
      q1[x] = q0[x] + vw[x];
    }
  }
  for (int y = 0; y < h; ++y) {
    const size_t row = static_cast<size_t>(y) * w;
    const int16_t* __restrict au = s->up.data() + row;
    const int16_t* __restrict ad = s->down.data() + row;
    for (int x = 0; x < w; ++x) {
      a[x] = (y - au[x]) * w + x;
      b[x] = (y + ad[x] + 1) * w + x;
    }
    WriteSegments(w, prefix, prefix_w, a, b, normalise, s->sum.data() + row, s->count.data() + row,
                  s->value.data() + row, s->weight.data() + row);
  }
}

}  // namespace

void AggregateCbca(const Context& context, const CostVolume& in, const Image& left,
                   const Image& right, const CbcaOptions& options, CostVolume* out) {
  std::string error;
  if (!options.IsValid(&error)) throw InvalidArgument("cbca: " + error);
  if (in.empty()) throw InvalidArgument("cbca: the input cost volume is empty");
  if (out == &in) throw InvalidArgument("cbca: the output volume must not be the input volume");
  const int w = in.width(), h = in.height(), nd = in.num_disparities();
  if (left.width() != w || left.height() != h ||
      (options.use_right && (right.width() != w || right.height() != h))) {
    throw InvalidArgument("cbca: the images must have the volume's size " + std::to_string(w) +
                          "x" + std::to_string(h));
  }
  if (2 * options.l1 + 1 > 65535) throw InvalidArgument("cbca: l1 too large");
  const size_t pixels = static_cast<size_t>(w) * h;
  const int num_blocks = (nd + kDisparityBlock - 1) / kDisparityBlock;
  // Per worker: the block copy, the slice scratch (values, weights, sums, counts, 4 arms) and
  // the column prefix sums.
  const size_t per_worker = pixels * (kDisparityBlock * sizeof(float) + 4 + 1 + 4 + 2 + 4 * 2) +
                            static_cast<size_t>(w) * (h + 1) * (sizeof(double) + sizeof(int32_t));
  const size_t workers = static_cast<size_t>(std::min(NumThreads(), num_blocks));
  CheckMemoryBudget(context, pixels * nd * sizeof(float) + workers * per_worker,
                    "cbca output " + std::to_string(w) + "x" + std::to_string(h) + "x" +
                        std::to_string(nd) + " float32 plus per-thread slice scratch");
  CrossArms left_arms = ComputeCrossArms(left, options.arms());
  CrossArms right_arms;
  if (options.use_right) right_arms = ComputeCrossArms(right, options.arms());
  const int dmin = in.min_disparity();
  const bool similarity = in.polarity() == Polarity::kSimilarity;

  out->Reset(w, h, dmin, nd, CostType::kF32, in.polarity());
  float* dst = out->data<float>();
  internal::DispatchType(in, [&](auto tag) {
    using T = decltype(tag);
    const T* src = in.data<T>();
    const T worst = static_cast<T>(in.WorstValue());
    ParallelFor(0, num_blocks, 1, [&](int b0, int b1) {
      SliceScratch s(w, h);
      std::vector<float> block(pixels * kDisparityBlock);
      std::vector<uint8_t> block_w(block.size());
      for (int blk = b0; blk < b1; ++blk) {
        const int k0 = blk * kDisparityBlock, nk = std::min(nd, k0 + kDisparityBlock) - k0;
        // Gather: block[j][p] = volume(p, k0 + j); non-computable cells weigh 0.
        for (size_t p = 0; p < pixels; ++p) {
          const T* cell = src + p * nd + k0;
          for (int j = 0; j < nk; ++j) {
            const bool ok = internal::Computable(cell[j], worst);
            block[j * pixels + p] = ok ? static_cast<float>(cell[j]) : FLT_MAX;
            block_w[j * pixels + p] = ok;
          }
        }
        for (int j = 0; j < nk; ++j) {
          SliceArms(left_arms, right_arms, options.use_right, w, h, dmin + k0 + j, &s);
          std::copy(block.begin() + j * pixels, block.begin() + (j + 1) * pixels, s.value.begin());
          std::copy(block_w.begin() + j * pixels, block_w.begin() + (j + 1) * pixels, s.weight.begin());
          for (int it = 0; it < options.iterations; ++it) {
            // Stage 1 adds values of weight 0/1; stage 2 adds stage-1 sums and their counts, so
            // the quotient is the mean over all computable cells of the cross-shaped support.
            if (it % 2 == 0) {
              Horizontal(w, h, s.value.data(), s.weight.data(), &s, false);
              Vertical(w, h, s.sum.data(), s.count.data(), &s, true);
            } else {
              Vertical(w, h, s.value.data(), s.weight.data(), &s, false);
              Horizontal(w, h, s.sum.data(), s.count.data(), &s, true);
            }
          }
          float* slice = block.data() + j * pixels;
          for (size_t p = 0; p < pixels; ++p) {
            // FLT_MAX marks empty supports; the float similarity worst value is lowest().
            slice[p] = similarity && !s.weight[p] ? -FLT_MAX : s.value[p];
          }
        }
        for (size_t p = 0; p < pixels; ++p) {
          float* cell = dst + p * nd + k0;
          for (int j = 0; j < nk; ++j) cell[j] = block[j * pixels + p];
        }
      }
    });
  });
}

void CbcaStage::Run(const Context& context, StereoFrame* frame) const {
  std::lock_guard<std::mutex> lock(mutex_);
  AggregateCbca(context, frame->cost, frame->left, frame->right, options_, &scratch_);
  std::swap(frame->cost, scratch_);
}

}  // namespace stereo::aggregation
