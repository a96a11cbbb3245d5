// Elementwise arithmetic with broadcasting and activations, each with its backward rule.
#include <cmath>

#include "op_util.h"
#include "stereo/nn/ops.h"

namespace stereo::nn {
namespace {
using detail::DispatchFloat;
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

// Element strides of `shape` when broadcast to `out` (0 along broadcast dims).
void BroadcastStrides(const Shape& shape, const Shape& out, int64_t* strides) {
  const int offset = static_cast<int>(out.size() - shape.size());
  int64_t stride = 1;
  for (int i = static_cast<int>(out.size()) - 1; i >= 0; --i) {
    const int j = i - offset;
    if (j < 0) {
      strides[i] = 0;
      continue;
    }
    strides[i] = shape[j] == 1 ? 0 : stride;
    stride *= shape[j];
  }
}

template <typename T, typename F>
void BinaryKernel(const Tensor& a, const Tensor& b, Tensor* out, F f) {
  const T* pa = a.data<T>();
  const T* pb = b.data<T>();
  T* po = out->data<T>();
  const int n = detail::ToInt(out->numel(), "elementwise");
  if (a.shape() == b.shape()) {
    ParallelFor(0, n, kElementwiseGrain, [&](int s, int e) {
      for (int i = s; i < e; ++i) po[i] = f(pa[i], pb[i]);
    });
    return;
  }
  const Shape& os = out->shape();
  const int rank = static_cast<int>(os.size());
  int64_t sa[kMaxDims], sb[kMaxDims];
  BroadcastStrides(a.shape(), os, sa);
  BroadcastStrides(b.shape(), os, sb);
  ParallelFor(0, n, kElementwiseGrain, [&](int s, int e) {
    int64_t index[kMaxDims];
    int64_t rem = s, ia = 0, ib = 0;
    for (int d = rank - 1; d >= 0; --d) {
      index[d] = rem % os[d];
      rem /= os[d];
      ia += index[d] * sa[d];
      ib += index[d] * sb[d];
    }
    for (int i = s; i < e; ++i) {
      po[i] = f(pa[ia], pb[ib]);
      for (int d = rank - 1; d >= 0; --d) {
        if (++index[d] < os[d]) {
          ia += sa[d];
          ib += sb[d];
          break;
        }
        ia -= sa[d] * (os[d] - 1);
        ib -= sb[d] * (os[d] - 1);
        index[d] = 0;
      }
    }
  });
}

enum class BinaryOp { kAdd, kSub, kMul, kDiv };

Tensor Binary(const Tensor& a, const Tensor& b, BinaryOp op, const char* name) {
  detail::CheckFloatTensor(a, name, "first operand");
  detail::CheckFloatTensor(b, name, "second operand");
  detail::CheckSameDType(a, b, name);
  Tensor out = Tensor::Empty(BroadcastShape(a, b, name), a.dtype());
  DispatchFloat(a.dtype(), name, [&](auto zero) {
    using T = decltype(zero);
    switch (op) {
      case BinaryOp::kAdd: BinaryKernel<T>(a, b, &out, [](T x, T y) { return x + y; }); break;
      case BinaryOp::kSub: BinaryKernel<T>(a, b, &out, [](T x, T y) { return x - y; }); break;
      case BinaryOp::kMul: BinaryKernel<T>(a, b, &out, [](T x, T y) { return x * y; }); break;
      case BinaryOp::kDiv: BinaryKernel<T>(a, b, &out, [](T x, T y) { return x / y; }); break;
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
        if (need_a) ga = SumToShape(Mul(g, sb_t), sa);
        if (need_b) gb = SumToShape(Mul(g, sa_t), sb);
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

// y = f(x); the backward rule is g * df(x, y) elementwise.
template <typename F, typename DF>
Tensor Unary(const Tensor& a, const char* name, F f, DF df) {
  detail::CheckFloatTensor(a, name, "input");
  Tensor out = Tensor::Empty(a.shape(), a.dtype());
  const int n = detail::ToInt(a.numel(), name);
  DispatchFloat(a.dtype(), name, [&](auto zero) {
    using T = decltype(zero);
    const T* x = a.data<T>();
    T* y = out.data<T>();
    ParallelFor(0, n, kElementwiseGrain, [&](int s, int e) {
      for (int i = s; i < e; ++i) y[i] = static_cast<T>(f(static_cast<double>(x[i])));
    });
  });
  if (!AnyRequiresGrad({a})) return out;
  const Tensor x_saved = a.Detach();
  const Tensor y_saved = out.Detach();
  RecordOp(name, {a}, &out, [=](const Tensor& g) {
    Tensor gx = Tensor::Empty(g.shape(), g.dtype());
    DispatchFloat(g.dtype(), name, [&](auto zero) {
      using T = decltype(zero);
      const T* pg = g.data<T>();
      const T* x = x_saved.data<T>();
      const T* y = y_saved.data<T>();
      T* o = gx.data<T>();
      ParallelFor(0, n, kElementwiseGrain, [&](int s, int e) {
        for (int i = s; i < e; ++i) {
          o[i] = static_cast<T>(pg[i] * df(static_cast<double>(x[i]), static_cast<double>(y[i])));
        }
      });
    });
    return std::vector<Tensor>{gx};
  });
  return out;
}

}  // namespace

Tensor Add(const Tensor& a, const Tensor& b) { return Binary(a, b, BinaryOp::kAdd, "Add"); }
Tensor Sub(const Tensor& a, const Tensor& b) { return Binary(a, b, BinaryOp::kSub, "Sub"); }
Tensor Mul(const Tensor& a, const Tensor& b) { return Binary(a, b, BinaryOp::kMul, "Mul"); }
Tensor Div(const Tensor& a, const Tensor& b) { return Binary(a, b, BinaryOp::kDiv, "Div"); }

Tensor AddScalar(const Tensor& a, double s) {
  return Unary(a, "AddScalar", [s](double x) { return x + s; }, [](double, double) { return 1.0; });
}
Tensor MulScalar(const Tensor& a, double s) {
  return Unary(a, "MulScalar", [s](double x) { return x * s; }, [s](double, double) { return s; });
}
Tensor Neg(const Tensor& a) {
  return Unary(a, "Neg", [](double x) { return -x; }, [](double, double) { return -1.0; });
}
Tensor Relu(const Tensor& a) {
  return Unary(a, "Relu", [](double x) { return x > 0.0 ? x : 0.0; },
               [](double x, double) { return x > 0.0 ? 1.0 : 0.0; });
}
Tensor LeakyRelu(const Tensor& a, double slope) {
  return Unary(a, "LeakyRelu", [slope](double x) { return x > 0.0 ? x : slope * x; },
               [slope](double x, double) { return x > 0.0 ? 1.0 : slope; });
}
Tensor Sigmoid(const Tensor& a) {
  return Unary(a, "Sigmoid",
               [](double x) { return x >= 0.0 ? 1.0 / (1.0 + std::exp(-x)) : std::exp(x) / (1.0 + std::exp(x)); },
               [](double, double y) { return y * (1.0 - y); });
}
Tensor Exp(const Tensor& a) {
  return Unary(a, "Exp", [](double x) { return std::exp(x); }, [](double, double y) { return y; });
}
Tensor Log(const Tensor& a) {
  return Unary(a, "Log", [](double x) { return std::log(x); }, [](double x, double) { return 1.0 / x; });
}
Tensor Abs(const Tensor& a) {
  return Unary(a, "Abs", [](double x) { return std::fabs(x); },
               [](double x, double) { return x > 0.0 ? 1.0 : (x < 0.0 ? -1.0 : 0.0); });
}
Tensor Square(const Tensor& a) {
  return Unary(a, "Square", [](double x) { return x * x; }, [](double x, double) { return 2.0 * x; });
}
Tensor Sqrt(const Tensor& a) {
  return Unary(a, "Sqrt", [](double x) { return std::sqrt(x); }, [](double, double y) { return 0.5 / y; });
}

}  // namespace stereo::nn
