#include "stereo/nn/grad_check.h"

#include <cmath>
#include <sstream>

#include "op_util.h"
#include "stereo/nn/autograd.h"
#include "stereo/nn/ops.h"

namespace stereo::nn {

bool GradCheckOptions::IsValid(std::string* error) const {
  if (!(step > 0.0) || !(abs_tolerance >= 0.0) || !(rel_tolerance >= 0.0) || !(kink_tolerance > 0.0) ||
      !(max_skipped_fraction >= 0.0 && max_skipped_fraction <= 1.0)) {
    if (error) *error = "GradCheckOptions: step, kink_tolerance > 0, tolerances >= 0, max_skipped_fraction in [0, 1]";
    return false;
  }
  return true;
}

GradCheckResult CheckGradients(const std::function<Tensor(const std::vector<Tensor>&)>& f,
                               const std::vector<Tensor>& inputs, const GradCheckOptions& options) {
  std::string error;
  if (!options.IsValid(&error)) throw InvalidArgument(error);
  for (const Tensor& t : inputs) {
    if (t.defined() && t.dtype() != DType::kF64) {
      throw InvalidArgument("CheckGradients: inputs must be F64, got " + std::string(DTypeName(t.dtype())) + " " +
                            ShapeString(t.shape()));
    }
  }
  // Probe fixed by the output shape and the seed.
  Tensor probe;
  {
    NoGradGuard no_grad;
    const Tensor y = f(inputs);
    if (y.dtype() != DType::kF64) throw InvalidArgument("CheckGradients: f must return an F64 tensor");
    Rng rng(options.seed);
    probe = Tensor::Rand(y.shape(), -1.0, 1.0, &rng, DType::kF64);
  }
  auto loss = [&]() {
    NoGradGuard no_grad;
    return Dot(f(inputs), probe).item();
  };
  for (Tensor t : inputs) {
    if (t.defined()) t.ZeroGrad();
  }
  const Tensor l = Dot(f(inputs), probe);
  l.Backward();

  GradCheckResult result;
  double worst = -1.0;
  const double l0 = loss();
  for (size_t k = 0; k < inputs.size(); ++k) {
    Tensor x = inputs[k];
    if (!x.defined() || !x.requires_grad()) continue;
    const Tensor analytic = x.grad();
    double* px = x.data<double>();
    for (int64_t i = 0; i < x.numel(); ++i) {
      const double saved = px[i];
      px[i] = saved + options.step;
      const double lp = loss();
      px[i] = saved - options.step;
      const double lm = loss();
      px[i] = saved;
      const double forward = (lp - l0) / options.step, backward = (l0 - lm) / options.step;
      const double numeric = (lp - lm) / (2.0 * options.step);
      const double scale = std::max({1.0, std::fabs(forward), std::fabs(backward)});
      if (std::fabs(forward - backward) > options.kink_tolerance * scale) {
        result.skipped++;
        continue;
      }
      const double a = analytic.defined() ? analytic.data<double>()[i] : 0.0;
      const double err = std::fabs(a - numeric);
      result.checked++;
      result.max_abs_error = std::max(result.max_abs_error, err);
      const double excess = err - (options.abs_tolerance + options.rel_tolerance * std::fabs(numeric));
      if (excess > 0.0 && excess > worst) {
        worst = excess;
        std::ostringstream os;
        os << "input " << k << " " << ShapeString(x.shape()) << " element " << i << ": analytic " << a
           << " vs numeric " << numeric;
        result.message = os.str();
      }
    }
  }
  const int64_t total = result.checked + result.skipped;
  const bool too_many_skipped = total > 0 && result.skipped > options.max_skipped_fraction * total;
  if (too_many_skipped && result.message.empty()) {
    result.message = std::to_string(result.skipped) + " of " + std::to_string(total) +
                     " elements at non-smooth points";
  }
  result.ok = worst < 0.0 && !too_many_skipped && result.checked > 0;
  if (result.checked == 0 && result.message.empty()) result.message = "no element was checked";
  return result;
}

}  // namespace stereo::nn
