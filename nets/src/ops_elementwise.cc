// Elementwise arithmetic with broadcasting and activations, each with its backward rule.
#include <algorithm>
#include <cmath>
#include <type_traits>

#include "op_util.h"
#include "simd_math.h"
#include "stereo/nn/ops.h"
#include "elementwise_simd.h"
#include "streaming_store.h"
#include "tensor_impl.h"

namespace stereo::nn {
namespace {
using detail::AddFn;
using detail::BroadcastStrides;
using detail::DivFn;
using detail::DispatchFloat;
using detail::MulFn;
using detail::NoVector;
using detail::SubFn;
using detail::kElementwiseGrain;
using detail::SumToShape;

Shape BroadcastShape(const Tensor& a, const Tensor& b, const char* op) {
  const Shape& sa = a.shape();
  const Shape& sb = b.shape();
  const size_t rank = std::max(sa.size(), sb.size());
  Shape out(rank);
  for (size_t i = 0; i < rank; ++i) {
    const int64_t da = i < rank - sa.size() ? 1 : sa[i - (rank - sa.size())];
    const int64_t db = i < rank - sb.size() ? 1 : sb[i - (rank - sb.size())];
    if (da != db && da != 1 && db != 1) {
      throw InvalidArgument(std::string(op) + ": shapes " + ShapeString(sa) + " and " + ShapeString(sb) +
                            " cannot be broadcast");
    }
    out[i] = da == 1 ? db : da;
  }
  return out;
}

// The tensor an operand's elements are read from: the compact source of a broadcast view
// (Tensor::Expand), which broadcasts to the output just as the view does, or the operand itself.
Tensor Readable(const Tensor& t) {
  std::shared_ptr<TensorImpl> source = ExpandSource(*t.impl());
  return source ? Tensor(std::move(source)) : t;
}

// ro[i] = f(ra[i], rb[i]) over one run, where a constant operand repeats its first element.
template <typename T, typename F>
void BinaryRun(const T* ra, bool a_const, const T* rb, bool b_const, T* ro, int64_t run, bool stream, F f) {
#if defined(__AVX2__) && defined(__FMA__)
  if constexpr (std::is_same_v<T, float>) {
    if (stream) {
      const __m256 va = _mm256_set1_ps(ra[0]), vb = _mm256_set1_ps(rb[0]);
      detail::MapStreamed(
          ro, run,
          [&](int64_t i) { return f(a_const ? va : _mm256_loadu_ps(ra + i), b_const ? vb : _mm256_loadu_ps(rb + i)); },
          [&](int64_t i) { return f(a_const ? ra[0] : ra[i], b_const ? rb[0] : rb[i]); });
      return;
    }
  }
#endif
  (void)stream;
  if (a_const && !b_const) {
    const T va = ra[0];
    for (int64_t i = 0; i < run; ++i) ro[i] = f(va, rb[i]);
  } else if (b_const && !a_const) {
    const T vb = rb[0];
    for (int64_t i = 0; i < run; ++i) ro[i] = f(ra[i], vb);
  } else if (a_const && b_const) {
    const T v = f(ra[0], rb[0]);
    for (int64_t i = 0; i < run; ++i) ro[i] = v;
  } else {
    for (int64_t i = 0; i < run; ++i) ro[i] = f(ra[i], rb[i]);
  }
}

template <typename T, typename F>
void BinaryKernel(const Tensor& a_operand, const Tensor& b_operand, Tensor* out, F f) {
  const Tensor a = Readable(a_operand), b = Readable(b_operand);
  const T* pa = a.data<T>();
  const T* pb = b.data<T>();
  T* po = out->data<T>();
  const int n = detail::ToInt(out->numel(), "elementwise");
  const bool stream = static_cast<int64_t>(out->nbytes()) >= detail::kStreamMinBytes;
  if (a.shape() == out->shape() && b.shape() == out->shape()) {
    ParallelFor(0, n, kElementwiseGrain, [&](int s, int e) {
      BinaryRun(pa + s, false, pb + s, false, po + s, e - s, stream, f);
    });
    return;
  }
  // Broadcast: the output is walked in runs (the longest suffix of dims over which each operand
  // is either contiguous or constant), so the inner loop is a plain vectorisable loop and the
  // index arithmetic happens once per run.
  const Shape& os = out->shape();
  const int rank = static_cast<int>(os.size());
  int64_t sa[kMaxDims], sb[kMaxDims];
  BroadcastStrides(a.shape(), os, sa);
  BroadcastStrides(b.shape(), os, sb);
  const bool a_const = sa[rank - 1] == 0, b_const = sb[rank - 1] == 0;
  int64_t run = os[rank - 1];
  int first = rank - 1;  // first dim of the run
  while (first > 0) {
    const int d = first - 1;
    const bool a_ok = a_const ? sa[d] == 0 : sa[d] == run;
    const bool b_ok = b_const ? sb[d] == 0 : sb[d] == run;
    if (!a_ok || !b_ok) break;
    run *= os[d];
    first = d;
  }
  const int64_t runs = out->numel() / std::max<int64_t>(run, 1);
  const int grain = static_cast<int>(std::max<int64_t>(1, kElementwiseGrain / std::max<int64_t>(run, 1)));
  ParallelFor(0, detail::ToInt(runs, "elementwise"), grain, [&](int s, int e) {
    for (int r = s; r < e; ++r) {
      int64_t rem = r, ia = 0, ib = 0;
      for (int d = first - 1; d >= 0; --d) {
        const int64_t index = rem % os[d];
        rem /= os[d];
        ia += index * sa[d];
        ib += index * sb[d];
      }
      const T* ra = pa + ia;
      const T* rb = pb + ib;
      T* ro = po + static_cast<int64_t>(r) * run;
      BinaryRun(ra, a_const, rb, b_const, ro, run, stream, f);
    }
  });
}

enum class BinaryOp { kAdd, kSub, kMul, kDiv };

// reuse_a: the caller handed `a` over; its buffer becomes the output when nothing else can see it
// (see Relu(Tensor&&)). The kernels read each element before they write it, so aliasing is safe.
Tensor Binary(const Tensor& a, const Tensor& b, BinaryOp op, const char* name, bool reuse_a = false) {
  detail::CheckFloatTensor(a, name, "first operand");
  detail::CheckFloatTensor(b, name, "second operand");
  detail::CheckSameDType(a, b, name);
  const Shape out_shape = BroadcastShape(a, b, name);
  // (AnyRequiresGrad's argument list copies the handles: it must be gone before IsSoleOwner.)
  const bool records = AnyRequiresGrad({a, b});
  const bool in_place = reuse_a && !records && a.shape() == out_shape && a.IsSoleOwner();
  Tensor out = in_place ? a : Tensor::Empty(out_shape, a.dtype());
  DispatchFloat(a.dtype(), name, [&](auto zero) {
    using T = decltype(zero);
    switch (op) {
      case BinaryOp::kAdd: BinaryKernel<T>(a, b, &out, AddFn{}); break;
      case BinaryOp::kSub: BinaryKernel<T>(a, b, &out, SubFn{}); break;
      case BinaryOp::kMul: BinaryKernel<T>(a, b, &out, MulFn{}); break;
      case BinaryOp::kDiv: BinaryKernel<T>(a, b, &out, DivFn{}); break;
    }
  });
  const Shape sa = a.shape(), sb = b.shape();
  const bool need_a = a.requires_grad(), need_b = b.requires_grad();
  // Save the operands only where the rule needs them.
  const Tensor sa_t = op == BinaryOp::kMul || op == BinaryOp::kDiv ? a.Detach() : Tensor();
  const Tensor sb_t = op == BinaryOp::kMul || op == BinaryOp::kDiv ? b.Detach() : Tensor();
  RecordOp(name, {a, b}, &out, [=](const Tensor& g) {
    Tensor ga, gb;
    switch (op) {
      case BinaryOp::kAdd:
        if (need_a) ga = SumToShape(g, sa);
        if (need_b) gb = SumToShape(g, sb);
        break;
      case BinaryOp::kSub:
        if (need_a) ga = SumToShape(g, sa);
        if (need_b) gb = SumToShape(Neg(g), sb);
        break;
      case BinaryOp::kMul:
        if (need_a) ga = detail::SumProductToShape(g, sb_t, sa);
        if (need_b) gb = detail::SumProductToShape(g, sa_t, sb);
        break;
      case BinaryOp::kDiv:
        if (need_a) ga = SumToShape(Div(g, sb_t), sa);
        if (need_b) gb = SumToShape(Neg(Div(Mul(g, sa_t), Mul(sb_t, sb_t))), sb);
        break;
    }
    return std::vector<Tensor>{ga, gb};
  });
  return out;
}

// What a unary op's backward rule reads besides the incoming gradient. The tape keeps only that
// tensor alive until the backward sweep reaches the op: saving both x and y would hold one more
// activation per ReLU for a whole training step (a BatchNorm output per conv-BN-ReLU layer).
enum class Saves { kNothing, kInput, kOutput };

// y = f(x); the backward rule is gx = df(g, x, y) elementwise. f and df are generic lambdas
// evaluated in the tensor's own type and written as selects, so the float32 loops vectorise.
// `vec`, when not NoVector, computes the same on 8 floats (vec(x) forward, vec(g, x, y)
// backward); float32 then always runs it, and large outputs are written with streaming stores.
// df must read only what `saves` names: the argument it does not save is another tensor of the
// same size (so every load stays in bounds), not x or y.
// reuse_a: the caller handed `a` over (see Relu(Tensor&&)): float32 output then overwrites it, on
// the vector path and on the scalar loops (a build without AVX2 at compile time, the portable one,
// whose inference had allocated a buffer per activation); in place, the loop runs without
// __restrict (each element is read before it is written).
template <typename F, typename DF, typename V = NoVector>
Tensor Unary(const Tensor& a, const char* name, Saves saves, F f, DF df, [[maybe_unused]] V vec = {},
             bool reuse_a = false) {
  detail::CheckFloatTensor(a, name, "input");
  constexpr bool kVector = !std::is_same_v<V, NoVector> && detail::kHaveStreamingStores;
  const bool records = AnyRequiresGrad({a});  // its argument list must be gone before IsSoleOwner
  const bool in_place = reuse_a && !records && a.dtype() == DType::kF32 && a.IsSoleOwner();
  Tensor out = in_place ? a : Tensor::Empty(a.shape(), a.dtype());
  const int n = detail::ToInt(a.numel(), name);
  // Unused where the build has no AVX2 (the portable build's scalar loops).
  [[maybe_unused]] const bool stream =
      kVector && static_cast<int64_t>(out.nbytes()) >= detail::kStreamMinBytes;
  DispatchFloat(a.dtype(), name, [&](auto zero) {
    using T = decltype(zero);
    const T* x = a.data<T>();
    T* y = out.data<T>();
#if defined(__AVX2__) && defined(__FMA__)
    if constexpr (kVector && std::is_same_v<T, float>) {
      ParallelFor(0, n, kElementwiseGrain, [&, x, y](int s, int e) {
        detail::MapFloats(y + s, e - s, stream, [&](int64_t i) { return vec(_mm256_loadu_ps(x + s + i)); },
                          [&](int64_t i) { return f(x[s + i]); });
      });
      return;
    }
#endif
    if (in_place) {
      ParallelFor(0, n, kElementwiseGrain, [&, y](int s, int e) {
        for (int i = s; i < e; ++i) y[i] = f(y[i]);
      });
      return;
    }
    ParallelFor(0, n, kElementwiseGrain, [&, x, y](int s, int e) {
      const T* __restrict xs = x;
      T* __restrict ys = y;
      for (int i = s; i < e; ++i) ys[i] = f(xs[i]);
    });
  });
  if (!AnyRequiresGrad({a})) return out;
  const Tensor saved = saves == Saves::kInput ? a.Detach() : saves == Saves::kOutput ? out.Detach() : Tensor();
  RecordOp(name, {a}, &out, [=](const Tensor& g) {
    Tensor gx = Tensor::Empty(g.shape(), g.dtype());
    DispatchFloat(g.dtype(), name, [&](auto zero) {
      using T = decltype(zero);
      const T* pg = g.data<T>();
      const T* kept = saved.defined() ? saved.data<T>() : pg;
      const T* x = kept;  // the real x only when saves == kInput
      const T* y = kept;  // the real y only when saves == kOutput
      T* o = gx.data<T>();
#if defined(__AVX2__) && defined(__FMA__)
      if constexpr (kVector && std::is_same_v<T, float>) {
        ParallelFor(0, n, kElementwiseGrain, [&, pg, x, y, o](int s, int e) {
          detail::MapFloats(
              o + s, e - s, stream,
              [&](int64_t i) {
                return vec(_mm256_loadu_ps(pg + s + i), _mm256_loadu_ps(x + s + i), _mm256_loadu_ps(y + s + i));
              },
              [&](int64_t i) { return df(pg[s + i], x[s + i], y[s + i]); });
        });
        return;
      }
#endif
      ParallelFor(0, n, kElementwiseGrain, [&, pg, x, y, o](int s, int e) {
        const T* __restrict gs = pg;
        const T* __restrict xs = x;
        const T* __restrict ys = y;
        T* __restrict os = o;
        for (int i = s; i < e; ++i) os[i] = df(gs[i], xs[i], ys[i]);
      });
    });
    return std::vector<Tensor>{gx};
  });
  return out;
}

}  // namespace

Tensor Add(const Tensor& a, const Tensor& b) { return Binary(a, b, BinaryOp::kAdd, "Add"); }
Tensor Add(Tensor&& a, const Tensor& b) {
  const Tensor owned = std::move(a);  // the caller's handle lets go, so the result can be the only one
  return Binary(owned, b, BinaryOp::kAdd, "Add", true);
}
Tensor Sub(const Tensor& a, const Tensor& b) { return Binary(a, b, BinaryOp::kSub, "Sub"); }
Tensor Mul(const Tensor& a, const Tensor& b) { return Binary(a, b, BinaryOp::kMul, "Mul"); }
Tensor Div(const Tensor& a, const Tensor& b) { return Binary(a, b, BinaryOp::kDiv, "Div"); }


// The lambdas below run in T = float or double, the tensor's own type.
Tensor AddScalar(const Tensor& a, double s) {
  return Unary(a, "AddScalar", Saves::kNothing, [s](auto x) { using T = decltype(x); return x + static_cast<T>(s); },
               [](auto g, auto, auto) { return g; }, detail::AddVec(s));
}
Tensor MulScalar(const Tensor& a, double s) {
  return Unary(a, "MulScalar", Saves::kNothing, [s](auto x) { using T = decltype(x); return x * static_cast<T>(s); },
               [s](auto g, auto, auto) { using T = decltype(g); return g * static_cast<T>(s); }, detail::MulVec(s));
}
Tensor Neg(const Tensor& a) {
  return Unary(a, "Neg", Saves::kNothing, [](auto x) { return -x; }, [](auto g, auto, auto) { return -g; });
}
namespace {
Tensor ReluImpl(const Tensor& a, bool reuse_a) {
  return Unary(a, "Relu", Saves::kOutput, [](auto x) { using T = decltype(x); return x > T(0) ? x : T(0); },
               [](auto g, auto, auto y) { using T = decltype(y); return y > T(0) ? g : T(0); }, detail::ReluVector{},
               reuse_a);
}
}  // namespace
Tensor Relu(const Tensor& a) { return ReluImpl(a, false); }
Tensor Relu(Tensor&& a) {
  const Tensor owned = std::move(a);
  return ReluImpl(owned, true);
}
Tensor LeakyRelu(const Tensor& a, double slope) {
  return Unary(a, "LeakyRelu", Saves::kInput, [slope](auto x) { using T = decltype(x); return x > T(0) ? x : static_cast<T>(slope) * x; },
               [slope](auto g, auto x, auto) { using T = decltype(x); return x > T(0) ? g : static_cast<T>(slope) * g; },
               detail::LeakyVec(slope));
}
Tensor Sigmoid(const Tensor& a) {
  return Unary(a, "Sigmoid", Saves::kOutput,
               [](auto x) {
                 using T = decltype(x);
                 if constexpr (std::is_same_v<T, float>) {  // as SigmoidVector
                   const float e = detail::ExpScalar(-std::fabs(x));
                   const float inverse = 1.0f / (1.0f + e);
                   const float r = x >= 0.0f ? inverse : e * inverse;
                   return std::isnan(x) ? x : r;
                 } else {
                   return x >= T(0) ? T(1) / (T(1) + std::exp(-x)) : std::exp(x) / (T(1) + std::exp(x));
                 }
               },
               [](auto g, auto, auto y) { using T = decltype(y); return g * (y * (T(1) - y)); }, detail::SigmoidVector{});
}
Tensor Exp(const Tensor& a) {
  return Unary(a, "Exp", Saves::kOutput, [](auto x) { return std::exp(x); }, [](auto g, auto, auto y) { return g * y; });
}
Tensor Log(const Tensor& a) {
  return Unary(a, "Log", Saves::kInput, [](auto x) { return std::log(x); }, [](auto g, auto x, auto) { return g / x; });
}
Tensor LogShifted(const Tensor& a, double shift) {
  return Unary(a, "LogShifted", Saves::kInput,
               [shift](auto x) { using T = decltype(x); return std::log(x + static_cast<T>(shift)); },
               [shift](auto g, auto x, auto) { using T = decltype(x); return g / (x + static_cast<T>(shift)); });
}
Tensor Abs(const Tensor& a) {
  return Unary(a, "Abs", Saves::kInput, [](auto x) { return std::fabs(x); },
               [](auto g, auto x, auto) { using T = decltype(x); return x > T(0) ? g : (x < T(0) ? -g : T(0)); });
}
Tensor Square(const Tensor& a) {
  return Unary(a, "Square", Saves::kInput, [](auto x) { return x * x; },
               [](auto g, auto x, auto) { using T = decltype(x); return g * (T(2) * x); });
}
Tensor Sqrt(const Tensor& a) {
  return Unary(a, "Sqrt", Saves::kOutput, [](auto x) { return std::sqrt(x); },
               [](auto g, auto, auto y) { using T = decltype(y); return g * (T(0.5) / y); });
}

}  // namespace stereo::nn
