// Scanline optimisation: horizontal directions per row (parallel over rows), vertical ones per
// block of columns (parallel over blocks), each direction's path costs kept for one pixel (rows)
// or one row of the block (columns). Additions into the output happen in a fixed order
// (left->right + right->left, + top->bottom, + bottom->top, * 1/4) for any thread count.
#include "stereo/aggregation/scanline.h"

#include <algorithm>
#include <cfloat>
#include <cmath>
#include <cstdint>
#include <limits>
#include <vector>

#include "stereo/core/error.h"
#include "stereo/core/parallel.h"
#include "volume_access.h"

namespace stereo::aggregation {

bool ScanlineOptions::IsValid(std::string* error) const {
  if (!(pi1 >= 0.0f) || !std::isfinite(pi1)) {
    *error = "pi1 must be a finite number >= 0, got " + std::to_string(pi1);
    return false;
  }
  if (!(pi2 >= pi1) || !std::isfinite(pi2)) {
    *error = "pi2 must be >= pi1 (" + std::to_string(pi1) + "), got " + std::to_string(pi2);
    return false;
  }
  if (!(tau > 0.0f)) {
    *error = "tau must be > 0, got " + std::to_string(tau);
    return false;
  }
  return true;
}

namespace {

constexpr int kRowGrain = 4;
constexpr int kColumnBlock = 16;

// Max channel difference between (y0, x0) and (y1, x1).
float ColourDiff(const cv::Mat& m, int y0, int x0, int y1, int x1) {
  const int c = m.channels();
  const float* a = m.ptr<float>(y0) + x0 * c;
  const float* b = m.ptr<float>(y1) + x1 * c;
  float d = std::fabs(a[0] - b[0]);
  for (int i = 1; i < c; ++i) d = std::max(d, std::fabs(a[i] - b[i]));
  return d;
}

// Colour edges: ex(y, x) = 1 when the max channel difference of (y, x) to its left neighbour is
// >= tau, ey(y, x) the same to its upper neighbour; 0 in the first column / row. A step along
// r = (0, +-1) or (+-1, 0) between p and p - r looks up the pixel of the pair that lies to the
// right / below.
struct EdgeFlags {
  int w = 0;
  std::vector<uint8_t> ex, ey;  // H x W
  EdgeFlags(const cv::Mat& m, float tau)
      : w(m.cols), ex(static_cast<size_t>(m.rows) * m.cols, 0), ey(ex.size(), 0) {
    for (int y = 0; y < m.rows; ++y)
      for (int x = 0; x < m.cols; ++x) {
        const size_t i = static_cast<size_t>(y) * w + x;
        if (x > 0) ex[i] = ColourDiff(m, y, x, y, x - 1) >= tau;
        if (y > 0) ey[i] = ColourDiff(m, y, x, y - 1, x) >= tau;
      }
  }
};

struct Context2 {
  const float* cost = nullptr;  // W x H x D floats, non-computable cells already replaced
  const EdgeFlags* left = nullptr;
  const EdgeFlags* right = nullptr;
  int w = 0, h = 0, nd = 0, dmin = 0;
  float p1[3] = {}, p2[3] = {};  // penalties for 0, 1 or 2 colour edges (pi / 1, 4, 10)
};

// Per-worker buffers of one step.
struct StepScratch {
  std::vector<float> p1, p2;
  explicit StepScratch(int nd) : p1(nd), p2(nd) {}
};

// Minimum of n floats; eight independent lanes so the loop vectorises (min is exact, so the
// order does not matter).
float MinOf(const float* v, int n) {
  float lanes[8];
  int k = 0;
  if (n >= 8) {
    for (int i = 0; i < 8; ++i) lanes[i] = v[i];
    for (k = 8; k + 8 <= n; k += 8)
      for (int i = 0; i < 8; ++i) lanes[i] = std::min(lanes[i], v[k + i]);
  } else {
    for (int i = 0; i < 8; ++i) lanes[i] = v[0];
  }
  float m = lanes[0];
  for (int i = 1; i < 8; ++i) m = std::min(m, lanes[i]);
  for (; k < n; ++k) m = std::min(m, v[k]);
  return m;
}

// One step of the recursion at p = (y, x) coming from q = p - r = (qy, qx); writes l (D values).
// lq and l point at element 0 of buffers padded with +inf at [-1] and [nd], so the +-1 neighbours
// need no bounds tests (min with +inf is a no-op).
void Step(const Context2& c, int y, int x, int qy, int qx, const float* __restrict lq,
          float* __restrict l,
          StepScratch* s) {
  const float* cp = c.cost + (static_cast<size_t>(y) * c.w + x) * c.nd;
  const float minq = MinOf(lq, c.nd);
  // The right-image pair of disparity index k is (x - dmin - k, qx - dmin - k); its edge flag is
  // at column hi - dmin - k of row `er`, defined when both pixels are inside the image.
  const uint8_t* er;
  int d1, hi, lo;
  if (qy == y) {
    hi = std::max(x, qx);
    lo = std::min(x, qx);
    d1 = c.left->ex[static_cast<size_t>(y) * c.w + hi];
    er = c.right->ex.data() + static_cast<size_t>(y) * c.w;
  } else {
    hi = lo = x;
    const int ye = std::max(y, qy);
    d1 = c.left->ey[static_cast<size_t>(ye) * c.w + x];
    er = c.right->ey.data() + static_cast<size_t>(ye) * c.w;
  }
  // k with lo - dmin - k >= 0 and hi - dmin - k < w.
  const int kb = std::clamp(hi - c.dmin - c.w + 1, 0, c.nd);
  const int ke = std::clamp(lo - c.dmin + 1, kb, c.nd);
  float* __restrict p1 = s->p1.data();
  float* __restrict p2 = s->p2.data();
  for (int k = 0; k < kb; ++k) {
    p1[k] = c.p1[d1];
    p2[k] = c.p2[d1];
  }
  const int e0 = hi - c.dmin;
  for (int k = kb; k < ke; ++k) {
    const int n = d1 + er[e0 - k];
    p1[k] = c.p1[n];
    p2[k] = c.p2[n];
  }
  for (int k = ke; k < c.nd; ++k) {
    p1[k] = c.p1[d1];
    p2[k] = c.p2[d1];
  }
  for (int k = 0; k < c.nd; ++k) {
    float m = lq[k];
    m = std::min(m, lq[k - 1] + p1[k]);
    m = std::min(m, lq[k + 1] + p1[k]);
    m = std::min(m, minq + p2[k]);
    l[k] = cp[k] + m - minq;
  }
}

// A path buffer of nd values padded with +inf on both sides; Data() is element 0.
struct PathBuffer {
  std::vector<float> v;
  explicit PathBuffer(int nd) : v(nd + 2, std::numeric_limits<float>::infinity()) {}
  float* Data() { return v.data() + 1; }
};

}  // namespace

void AggregateScanline(const Context& context, const CostVolume& in, const Image& left,
                       const Image& right, const ScanlineOptions& options, CostVolume* out) {
  std::string error;
  if (!options.IsValid(&error)) throw InvalidArgument("scanline: " + error);
  if (in.empty()) throw InvalidArgument("scanline: the input cost volume is empty");
  if (in.polarity() != Polarity::kCost) {
    throw InvalidArgument("scanline: needs a cost volume (lower is better), got a similarity volume");
  }
  if (out == &in) throw InvalidArgument("scanline: the output volume must not be the input volume");
  const int w = in.width(), h = in.height(), nd = in.num_disparities();
  if (left.width() != w || left.height() != h || right.width() != w || right.height() != h ||
      left.channels() != right.channels()) {
    throw InvalidArgument("scanline: the images must have the volume's size " + std::to_string(w) +
                          "x" + std::to_string(h) + " and the same channel count");
  }
  const size_t cells = in.num_elements();
  CheckMemoryBudget(context, cells * sizeof(float) * 2,
                    "scanline float volumes " + std::to_string(w) + "x" + std::to_string(h) + "x" +
                        std::to_string(nd));
  // Float costs with non-computable cells replaced by the largest computable cost.
  std::vector<float> cost(cells);
  float cmax = 0.0f;
  internal::DispatchType(in, [&](auto tag) {
    using T = decltype(tag);
    const T* src = in.data<T>();
    const T worst = static_cast<T>(in.WorstValue());
    for (size_t i = 0; i < cells; ++i) {
      if (internal::Computable(src[i], worst)) cmax = std::max(cmax, static_cast<float>(src[i]));
    }
    for (size_t i = 0; i < cells; ++i) {
      cost[i] = internal::Computable(src[i], worst) ? static_cast<float>(src[i]) : cmax;
    }
  });
  Context2 c;
  c.cost = cost.data();
  const EdgeFlags left_edges(left.pixels, options.tau), right_edges(right.pixels, options.tau);
  c.left = &left_edges;
  c.right = &right_edges;
  c.w = w;
  c.h = h;
  c.nd = nd;
  c.dmin = in.min_disparity();
  const float divisors[3] = {1.0f, 4.0f, 10.0f};  // Mei et al.: no edge, one edge, both edges
  for (int i = 0; i < 3; ++i) {
    c.p1[i] = options.pi1 / divisors[i];
    c.p2[i] = options.pi2 / divisors[i];
  }
  out->Reset(w, h, in.min_disparity(), nd, CostType::kF32, Polarity::kCost);
  float* o = out->data<float>();
  auto at = [&](int y, int x) { return (static_cast<size_t>(y) * w + x) * nd; };

  ParallelFor(0, h, kRowGrain, [&](int y0, int y1) {
    PathBuffer pa(nd), pb(nd);
    StepScratch scratch(nd);
    for (int y = y0; y < y1; ++y) {
      float* a = pa.Data();
      float* b = pb.Data();
      for (int x = 0; x < w; ++x) {  // left -> right
        if (x == 0) {
          std::copy(c.cost + at(y, 0), c.cost + at(y, 0) + nd, a);
        } else {
          Step(c, y, x, y, x - 1, a, b, &scratch);
          std::swap(a, b);
        }
        std::copy(a, a + nd, o + at(y, x));
      }
      for (int x = w - 1; x >= 0; --x) {  // right -> left
        if (x == w - 1) {
          std::copy(c.cost + at(y, x), c.cost + at(y, x) + nd, a);
        } else {
          Step(c, y, x, y, x + 1, a, b, &scratch);
          std::swap(a, b);
        }
        float* dst = o + at(y, x);
        for (int k = 0; k < nd; ++k) dst[k] += a[k];
      }
    }
  });
  const int num_blocks = (w + kColumnBlock - 1) / kColumnBlock;
  ParallelFor(0, num_blocks, 1, [&](int b0, int b1) {
    // One padded path buffer pair per column of the block.
    std::vector<PathBuffer> pa(kColumnBlock, PathBuffer(nd)), pb(kColumnBlock, PathBuffer(nd));
    StepScratch scratch(nd);
    for (int block = b0; block < b1; ++block) {
      const int x0 = block * kColumnBlock, x1 = std::min(w, x0 + kColumnBlock);
      for (int pass = 0; pass < 2; ++pass) {  // top -> bottom, then bottom -> top
        for (int i = 0; i < h; ++i) {
          const int y = pass == 0 ? i : h - 1 - i, qy = pass == 0 ? y - 1 : y + 1;
          for (int x = x0; x < x1; ++x) {
            float* la = pa[x - x0].Data();
            if (i == 0) {
              std::copy(c.cost + at(y, x), c.cost + at(y, x) + nd, la);
            } else {
              Step(c, y, x, qy, x, la, pb[x - x0].Data(), &scratch);
              std::swap(pa[x - x0], pb[x - x0]);
              la = pa[x - x0].Data();
            }
            float* dst = o + at(y, x);
            if (pass == 0) {
              for (int k = 0; k < nd; ++k) dst[k] += la[k];
            } else {
              for (int k = 0; k < nd; ++k) dst[k] = (dst[k] + la[k]) * 0.25f;
            }
          }
        }
      }
    }
  });
}

void ScanlineStage::Run(const Context& context, StereoFrame* frame) const {
  std::lock_guard<std::mutex> lock(mutex_);
  AggregateScanline(context, frame->cost, frame->left, frame->right, options_, &scratch_);
  std::swap(frame->cost, scratch_);
}

}  // namespace stereo::aggregation
