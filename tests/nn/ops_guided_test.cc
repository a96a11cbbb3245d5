// GA-Net's guided aggregation ops (SGA, LGA, L1 normalisation): the fast forward against naive
// references written straight from ../shared/ganet_reference.md on odd sizes, float64 gradient
// checks (exact backward, all four directions), the official backward rule against its stated
// formula, thread-count independence and bad-input errors.
#include <cmath>
#include <functional>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "stereo/base/error.h"
#include "stereo/base/parallel.h"
#include "stereo/nn/autograd.h"
#include "stereo/nn/grad_check.h"
#include "stereo/nn/ops.h"
#include "stereo/nn/ops_guided.h"

namespace stereo::nn {
namespace {

using Inputs = std::vector<Tensor>;

Tensor R(const Shape& shape, uint64_t seed, double lo = -1.0, double hi = 1.0) {
  Rng rng(seed);
  return Tensor::Rand(shape, lo, hi, &rng, DType::kF64).set_requires_grad(true);
}

void ExpectGrad(const std::function<Tensor(const Inputs&)>& f, const Inputs& in, double tol = 1e-6) {
  SetNumThreads(1);
  GradCheckOptions o;
  o.abs_tolerance = tol;
  o.rel_tolerance = tol;
  const GradCheckResult r = CheckGradients(f, in, o);
  EXPECT_TRUE(r.ok) << r.message << " (checked " << r.checked << ", skipped " << r.skipped << ")";
  EXPECT_GT(r.checked, 0);
}

// ---- Naive SGA: the spec's formulas on the N x C x D x H x W layout, one scalar at a time ----
struct Vol {
  int64_t n, c, d, h, w;
  int64_t At(int64_t bn, int64_t ch, int64_t dd, int64_t y, int64_t x) const {
    return (((bn * c + ch) * d + dd) * h + y) * w + x;
  }
  // Weight w_k of direction r for channel ch at (y, x), in the [r][c][k] channel layout.
  int64_t Tap(int64_t bn, int r, int64_t ch, int k, int64_t y, int64_t x) const {
    return ((bn * 20 * c + r * 5 * c + ch * 5 + k) * h + y) * w + x;
  }
};

// Predecessor of (y, x) along direction r, or false for the first pixel of its scan line.
bool Prev(int r, int64_t y, int64_t x, const Vol& v, int64_t* qy, int64_t* qx) {
  *qy = y + (r == 0 ? -1 : r == 1 ? 1 : 0);
  *qx = x + (r == 2 ? -1 : r == 3 ? 1 : 0);
  return *qy >= 0 && *qy < v.h && *qx >= 0 && *qx < v.w;
}

// Visits the pixels of direction r in its scan order.
void ScanOrder(int r, const Vol& v, const std::function<void(int64_t, int64_t)>& f) {
  for (int64_t i = 0; i < v.h; ++i) {
    for (int64_t j = 0; j < v.w; ++j) {
      const int64_t y = r == 1 ? v.h - 1 - i : i, x = r == 3 ? v.w - 1 - j : j;
      f(y, x);
    }
  }
}

struct NaiveSga {
  std::vector<double> out, gx, gw;
};

// Forward, and for a probe g the backward by the spec's reverse recursion (exact or official).
NaiveSga NaiveSgaRun(const Tensor& xt, const Tensor& wt, const Tensor& gt, bool exact) {
  const Vol v{xt.size(0), xt.size(1), xt.size(2), xt.size(3), xt.size(4)};
  const std::vector<double> C = xt.ToDoubleVector(), Wt = wt.ToDoubleVector(), G = gt.ToDoubleVector();
  NaiveSga res;
  res.out.assign(C.size(), 0.0);
  res.gx.assign(C.size(), 0.0);
  res.gw.assign(Wt.size(), 0.0);
  std::vector<std::vector<double>> A(4, std::vector<double>(C.size()));
  auto argmax = [&](const std::vector<double>& a, int64_t bn, int64_t ch, int64_t y, int64_t x) {
    int64_t k = 0;
    for (int64_t d = 1; d < v.d; ++d) if (a[v.At(bn, ch, k, y, x)] < a[v.At(bn, ch, d, y, x)]) k = d;
    return k;
  };
  for (int64_t bn = 0; bn < v.n; ++bn) {
    for (int64_t ch = 0; ch < v.c; ++ch) {
      for (int r = 0; r < 4; ++r) {
        std::vector<double>& a = A[r];
        ScanOrder(r, v, [&](int64_t y, int64_t x) {
          auto w = [&](int k) { return Wt[v.Tap(bn, r, ch, k, y, x)]; };
          int64_t qy, qx;
          const bool has_q = Prev(r, y, x, v, &qy, &qx);
          const int64_t kq = has_q ? argmax(a, bn, ch, qy, qx) : 0;
          for (int64_t d = 0; d < v.d; ++d) {
            const double c = C[v.At(bn, ch, d, y, x)];
            if (!has_q) {
              a[v.At(bn, ch, d, y, x)] = c * w(0) + c * w(1) + c * w(2) + c * w(3) + c * w(4);
              continue;
            }
            const double a1 = a[v.At(bn, ch, d, qy, qx)];
            const double a2 = d >= 1 ? a[v.At(bn, ch, d - 1, qy, qx)] : c;
            const double a3 = d + 1 < v.d ? a[v.At(bn, ch, d + 1, qy, qx)] : c;
            const double am = a[v.At(bn, ch, kq, qy, qx)];
            a[v.At(bn, ch, d, y, x)] = c * w(0) + a1 * w(1) + a2 * w(2) + a3 * w(3) + am * w(4);
          }
        });
      }
    }
  }
  // Combine: max over directions, ties to the earlier one.
  std::vector<int> mask(C.size(), 0);
  for (size_t i = 0; i < C.size(); ++i) {
    double best = A[0][i];
    for (int r = 1; r < 4; ++r) {
      if (best < A[r][i]) {
        best = A[r][i];
        mask[i] = r;
      }
    }
    res.out[i] = best;
  }
  // Backward: T(p) = G_r(p) + what the successor s passes back, weights taken at s.
  for (int64_t bn = 0; bn < v.n; ++bn) {
    for (int64_t ch = 0; ch < v.c; ++ch) {
      for (int r = 0; r < 4; ++r) {
        const std::vector<double>& a = A[r];
        std::vector<double> T(C.size(), 0.0);
        std::vector<std::pair<int64_t, int64_t>> order;
        ScanOrder(r, v, [&](int64_t y, int64_t x) { order.push_back({y, x}); });
        for (auto it = order.rbegin(); it != order.rend(); ++it) {
          const int64_t y = it->first, x = it->second;
          const int64_t sy = y - (r == 0 ? -1 : r == 1 ? 1 : 0), sx = x - (r == 2 ? -1 : r == 3 ? 1 : 0);
          const bool has_s = sy >= 0 && sy < v.h && sx >= 0 && sx < v.w;
          const int64_t kp = argmax(a, bn, ch, y, x);
          double total = 0.0;
          if (has_s) for (int64_t d = 0; d < v.d; ++d) total += T[v.At(bn, ch, d, sy, sx)];
          for (int64_t d = 0; d < v.d; ++d) {
            double t = mask[v.At(bn, ch, d, y, x)] == r ? G[v.At(bn, ch, d, y, x)] : 0.0;
            if (has_s) {
              auto ws = [&](int k) { return Wt[v.Tap(bn, r, ch, k, sy, sx)]; };
              t += ws(1) * T[v.At(bn, ch, d, sy, sx)];
              if (d + 1 < v.d) t += ws(2) * T[v.At(bn, ch, d + 1, sy, sx)];
              if (d >= 1) t += ws(3) * T[v.At(bn, ch, d - 1, sy, sx)];
              if (d == kp) t += ws(4) * total;
            }
            T[v.At(bn, ch, d, y, x)] = t;
          }
          auto w = [&](int k) { return Wt[v.Tap(bn, r, ch, k, y, x)]; };
          int64_t qy, qx;
          const bool has_q = Prev(r, y, x, v, &qy, &qx);
          for (int64_t d = 0; d < v.d; ++d) {
            const double t = T[v.At(bn, ch, d, y, x)], c = C[v.At(bn, ch, d, y, x)];
            double coef;
            if (has_q || !exact) {
              coef = w(0) + (d == 0 ? w(2) : 0.0) + (d == v.d - 1 ? w(3) : 0.0);
            } else {
              coef = w(0) + w(1) + w(2) + w(3) + w(4);
            }
            res.gx[v.At(bn, ch, d, y, x)] += t * coef;
            res.gw[v.Tap(bn, r, ch, 0, y, x)] += t * c;
            if (has_q) {
              res.gw[v.Tap(bn, r, ch, 1, y, x)] += t * a[v.At(bn, ch, d, qy, qx)];
              res.gw[v.Tap(bn, r, ch, 2, y, x)] += t * (d >= 1 ? a[v.At(bn, ch, d - 1, qy, qx)] : c);
              res.gw[v.Tap(bn, r, ch, 3, y, x)] += t * (d + 1 < v.d ? a[v.At(bn, ch, d + 1, qy, qx)] : c);
              res.gw[v.Tap(bn, r, ch, 4, y, x)] += t * a[v.At(bn, ch, argmax(a, bn, ch, qy, qx), qy, qx)];
            } else if (exact) {
              for (int k = 1; k < 5; ++k) res.gw[v.Tap(bn, r, ch, k, y, x)] += t * c;
            }
          }
        }
      }
    }
  }
  return res;
}

double MaxAbsDiff(const Tensor& a, const std::vector<double>& b) {
  EXPECT_EQ(a.numel(), static_cast<int64_t>(b.size()));
  double m = 0.0;
  for (int64_t i = 0; i < a.numel(); ++i) m = std::max(m, std::fabs(a.Get(i) - b[static_cast<size_t>(i)]));
  return m;
}

// Weights that make direction `dominant` win everywhere (positive taps summing to one, the
// others scaled down), for a positive cost; -1 keeps them all random.
Tensor SgaWeights(int64_t n, int64_t c, int64_t h, int64_t w, uint64_t seed, int dominant) {
  Tensor raw = R({n, 20 * c, h, w}, seed, dominant < 0 ? -1.0 : 0.05, 1.0);
  if (dominant < 0) return raw;
  std::vector<double> v = raw.ToDoubleVector();
  const int64_t plane = h * w;
  for (int64_t i = 0; i < raw.numel(); ++i) {
    const int64_t ch = (i / plane) % (20 * c);
    if (ch / (5 * c) != dominant) v[static_cast<size_t>(i)] *= 0.02;
  }
  return Tensor::FromVector(v, raw.shape()).set_requires_grad(true);
}

TEST(Sga, ForwardMatchesNaiveReferenceOnOddSizes) {
  const Tensor x = R({2, 3, 7, 5, 9}, 1);
  const Tensor w = SgaWeights(2, 3, 5, 9, 2, -1);
  NoGradGuard guard;
  const NaiveSga ref = NaiveSgaRun(x, w, Tensor::Zeros(x.shape(), DType::kF64), true);
  EXPECT_LE(MaxAbsDiff(Sga(x, w), ref.out), 1e-12);
  // One disparity, one-pixel lines.
  const Tensor x1 = R({1, 2, 1, 1, 4}, 3), w1 = SgaWeights(1, 2, 1, 4, 4, -1);
  EXPECT_LE(MaxAbsDiff(Sga(x1, w1), NaiveSgaRun(x1, w1, Tensor::Zeros(x1.shape(), DType::kF64), true).out), 1e-12);
  // float32 agrees with float64 to rounding.
  EXPECT_LE(MaxAbsDiff(Sga(x.To(DType::kF32), w.To(DType::kF32)), ref.out), 1e-4);
}

TEST(Sga, ExactGradientMatchesFiniteDifferencesInEveryDirection) {
  // Each direction in turn wins the max everywhere, then all mixed; odd shapes.
  for (int dominant = -1; dominant < 4; ++dominant) {
    SCOPED_TRACE("dominant direction " + std::to_string(dominant));
    const Tensor x = R({1, 2, 5, 3, 5}, 10 + dominant, dominant < 0 ? -1.0 : 0.5, 1.5);
    const Tensor w = SgaWeights(1, 2, 3, 5, 20 + dominant, dominant);
    ExpectGrad([](const Inputs& v) { return Sga(v[0], v[1]); }, {x, w});
  }
  // Disparity edge cases: D = 1 and D = 2.
  ExpectGrad([](const Inputs& v) { return Sga(v[0], v[1]); }, {R({1, 1, 1, 3, 4}, 30), SgaWeights(1, 1, 3, 4, 31, -1)});
  ExpectGrad([](const Inputs& v) { return Sga(v[0], v[1]); }, {R({2, 1, 2, 4, 3}, 32), SgaWeights(2, 1, 4, 3, 33, -1)});
}

TEST(Sga, BothBackwardRulesMatchTheStatedFormulas) {
  SetNumThreads(1);
  const Tensor x = R({2, 2, 6, 4, 5}, 40);
  const Tensor w = SgaWeights(2, 2, 4, 5, 41, -1);
  const Tensor probe = R({2, 2, 6, 4, 5}, 42).Detach();
  for (const bool exact : {true, false}) {
    SCOPED_TRACE(exact ? "exact" : "official");
    Tensor xl = x.Detach().Clone().set_requires_grad(true), wl = w.Detach().Clone().set_requires_grad(true);
    SgaOptions o;
    o.backward = exact ? SgaBackward::kExact : SgaBackward::kOfficial;
    Dot(Sga(xl, wl, o), probe).Backward();
    const NaiveSga ref = NaiveSgaRun(x, w, probe, exact);
    EXPECT_LE(MaxAbsDiff(xl.grad(), ref.gx), 1e-11);
    EXPECT_LE(MaxAbsDiff(wl.grad(), ref.gw), 1e-11);
  }
}

TEST(Sga, OfficialRuleDiffersFromTheExactOneOnlyOnTheFirstLineOfEachScan) {
  SetNumThreads(1);
  const int64_t h = 5, w = 6;
  const Tensor x = R({1, 2, 4, h, w}, 50);
  const Tensor wt = SgaWeights(1, 2, h, w, 51, -1);
  const Tensor probe = R({1, 2, 4, h, w}, 52).Detach();
  Tensor grads[2][2];
  for (int mode = 0; mode < 2; ++mode) {
    Tensor xl = x.Detach().Clone().set_requires_grad(true), wl = wt.Detach().Clone().set_requires_grad(true);
    SgaOptions o;
    o.backward = mode == 0 ? SgaBackward::kExact : SgaBackward::kOfficial;
    Dot(Sga(xl, wl, o), probe).Backward();
    grads[mode][0] = xl.grad();
    grads[mode][1] = wl.grad();
  }
  for (int which = 0; which < 2; ++which) {
    double interior = 0.0, border = 0.0;
    for (int64_t i = 0; i < grads[0][which].numel(); ++i) {
      const int64_t y = (i / w) % h, xx = i % w;
      const double diff = std::fabs(grads[0][which].Get(i) - grads[1][which].Get(i));
      const bool on_border = y == 0 || y == h - 1 || xx == 0 || xx == w - 1;
      (on_border ? border : interior) = std::max(on_border ? border : interior, diff);
    }
    EXPECT_EQ(interior, 0.0) << (which == 0 ? "dx" : "dweights");
    EXPECT_GT(border, 1e-3) << (which == 0 ? "dx" : "dweights");
  }
  // And the official rule is not the exact derivative: a gradient check must catch it.
  SetNumThreads(1);
  SgaOptions official;
  official.backward = SgaBackward::kOfficial;
  const GradCheckResult r = CheckGradients([&](const Inputs& v) { return Sga(v[0], v[1], official); }, {x, wt});
  EXPECT_FALSE(r.ok);
}

TEST(Sga, ThreadCountIndependent) {
  const Tensor x = R({1, 5, 9, 13, 11}, 60).Detach().To(DType::kF32);
  const Tensor w = SgaWeights(1, 5, 13, 11, 61, -1).Detach().To(DType::kF32);
  const Tensor probe = R({1, 5, 9, 13, 11}, 62).Detach().To(DType::kF32);
  std::vector<std::vector<double>> runs;
  for (int threads : {1, 2, 3}) {
    SetNumThreads(threads);
    Tensor xl = x.Clone().set_requires_grad(true), wl = w.Clone().set_requires_grad(true);
    Tensor out = Sga(xl, wl);
    Dot(out, probe).Backward();
    std::vector<double> all = out.ToDoubleVector();
    for (const Tensor& g : {xl.grad(), wl.grad()}) {
      const std::vector<double> v = g.ToDoubleVector();
      all.insert(all.end(), v.begin(), v.end());
    }
    runs.push_back(all);
  }
  SetNumThreads(0);
  EXPECT_EQ(runs[0], runs[1]);
  EXPECT_EQ(runs[0], runs[2]);
}

TEST(Sga, BadInputsThrowNamingTheShapes) {
  const Tensor x = Tensor::Zeros({1, 2, 3, 4, 5});
  try {
    Sga(x, Tensor::Zeros({1, 39, 4, 5}));
    FAIL() << "no exception";
  } catch (const InvalidArgument& e) {
    EXPECT_NE(std::string(e.what()).find("[1, 40, 4, 5]"), std::string::npos) << e.what();
  }
  EXPECT_THROW(Sga(Tensor::Zeros({2, 3, 4, 5}), Tensor::Zeros({2, 60, 4, 5})), InvalidArgument);
  EXPECT_THROW(Sga(x, Tensor::Zeros({1, 40, 4, 5}, DType::kF64)), InvalidArgument);
}

// ---- LGA --------------------------------------------------------------------------------------
std::vector<double> NaiveLga(const Tensor& xt, const Tensor& ft) {
  const int64_t n = xt.size(0), dn = xt.size(1), h = xt.size(2), w = xt.size(3);
  const std::vector<double> X = xt.ToDoubleVector(), F = ft.ToDoubleVector();
  auto xi = [&](int64_t b, int64_t d, int64_t y, int64_t x) { return ((b * dn + d) * h + y) * w + x; };
  std::vector<double> out(X.size(), 0.0);
  for (int64_t b = 0; b < n; ++b)
    for (int64_t d = 0; d < dn; ++d)
      for (int64_t y = 0; y < h; ++y)
        for (int64_t x = 0; x < w; ++x) {
          double acc = 0.0;
          for (int dd = -1; dd <= 1; ++dd)
            for (int i = -2; i <= 2; ++i)
              for (int j = -2; j <= 2; ++j) {
                const int o = 25 * (dd + 1) + 5 * (i + 2) + (j + 2);
                const bool in = d + dd >= 0 && d + dd < dn && y + i >= 0 && y + i < h && x + j >= 0 && x + j < w;
                const double v = in ? X[xi(b, d + dd, y + i, x + j)] : X[xi(b, d, y, x)];
                acc += F[((b * 75 + o) * h + y) * w + x] * v;
              }
          out[xi(b, d, y, x)] = acc;
        }
  return out;
}

TEST(Lga, ForwardMatchesNaiveReferenceOnOddSizes) {
  NoGradGuard guard;
  for (const Shape& s : {Shape{2, 7, 9, 11}, Shape{1, 1, 3, 2}, Shape{1, 3, 1, 7}}) {
    SCOPED_TRACE(ShapeString(s));
    const Tensor x = R(s, 70), f = R({s[0], 75, s[2], s[3]}, 71);
    EXPECT_LE(MaxAbsDiff(Lga(x, f), NaiveLga(x, f)), 1e-12);
    EXPECT_LE(MaxAbsDiff(Lga(x.To(DType::kF32), f.To(DType::kF32)), NaiveLga(x, f)), 1e-4);
  }
}

TEST(Lga, GradientMatchesFiniteDifferences) {
  ExpectGrad([](const Inputs& v) { return Lga(v[0], v[1]); }, {R({1, 4, 5, 7}, 80), R({1, 75, 5, 7}, 81)});
  // Narrower than the window, one disparity.
  ExpectGrad([](const Inputs& v) { return Lga(v[0], v[1]); }, {R({2, 1, 3, 2}, 82), R({2, 75, 3, 2}, 83)});
  // GA-Net's LGA2: two passes with the same (L1-normalised) filters.
  ExpectGrad([](const Inputs& v) {
    const Tensor f = L1Normalize(v[1], 1);
    return Lga(Lga(v[0], f), f);
  }, {R({1, 3, 4, 6}, 84), R({1, 75, 4, 6}, 85)});
}

TEST(Lga, ThreadCountIndependentAndChecksShapes) {
  const Tensor x = R({1, 9, 13, 17}, 90).Detach().To(DType::kF32);
  const Tensor f = R({1, 75, 13, 17}, 91).Detach().To(DType::kF32);
  const Tensor probe = R({1, 9, 13, 17}, 92).Detach().To(DType::kF32);
  std::vector<std::vector<double>> runs;
  for (int threads : {1, 3}) {
    SetNumThreads(threads);
    Tensor xl = x.Clone().set_requires_grad(true), fl = f.Clone().set_requires_grad(true);
    Tensor out = Lga(xl, fl);
    Dot(out, probe).Backward();
    std::vector<double> all = out.ToDoubleVector();
    for (const Tensor& g : {xl.grad(), fl.grad()}) {
      const std::vector<double> v = g.ToDoubleVector();
      all.insert(all.end(), v.begin(), v.end());
    }
    runs.push_back(all);
  }
  SetNumThreads(0);
  EXPECT_EQ(runs[0], runs[1]);
  EXPECT_THROW(Lga(x, Tensor::Zeros({1, 74, 13, 17})), InvalidArgument);
}

TEST(L1Normalize, MatchesFormulaAndGradient) {
  const Tensor x = R({2, 5, 3}, 100);
  const Tensor y = L1Normalize(x, 1);
  for (int64_t b = 0; b < 2; ++b)
    for (int64_t i = 0; i < 3; ++i) {
      double s = 0.0;
      for (int64_t k = 0; k < 5; ++k) s += std::fabs(x.Get((b * 5 + k) * 3 + i));
      for (int64_t k = 0; k < 5; ++k) EXPECT_NEAR(y.Get((b * 5 + k) * 3 + i), x.Get((b * 5 + k) * 3 + i) / s, 1e-15);
    }
  ExpectGrad([](const Inputs& v) { return L1Normalize(v[0], 1); }, {R({2, 5, 3}, 101)});
  ExpectGrad([](const Inputs& v) { return L1Normalize(v[0], -1); }, {R({3, 4}, 102)});
  // Below eps the denominator is the constant eps.
  ExpectGrad([](const Inputs& v) { return L1Normalize(v[0], 0, 10.0); }, {R({4, 3}, 103)});
}

}  // namespace
}  // namespace stereo::nn
