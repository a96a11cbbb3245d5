// Finite-difference gradient checker (float64).
//
// The function's output is projected onto a fixed random probe, L = <f(inputs), probe>, so every
// output element influences the checked scalar. For each element x_i of each input that requires
// grad, the analytic dL/dx_i from Backward is compared with the central difference
// (L(x_i + h) - L(x_i - h)) / 2h. An element is skipped (not counted as an error) when the two
// one-sided differences disagree by more than `kink_tolerance` relative to their size: the
// function is not smooth there (ReLU kink, max tie, clamp boundary) and no derivative exists.
#pragma once

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "stereo/nn/tensor.h"

namespace stereo::nn {

struct GradCheckOptions {
  double step = 1e-6;              // central-difference step h (float64 inputs)
  double abs_tolerance = 1e-6;     // |analytic - numeric| <= abs + rel * |numeric| passes
  double rel_tolerance = 1e-5;
  double kink_tolerance = 1e-3;    // one-sided slopes differing more than this (relative) = kink
  double max_skipped_fraction = 0.25;  // more skipped elements than this fails the check
  uint64_t seed = 7;               // for the probe
  bool IsValid(std::string* error) const;
};

struct GradCheckResult {
  bool ok = false;
  int64_t checked = 0;       // elements compared
  int64_t skipped = 0;       // elements at non-smooth points
  double max_abs_error = 0.0;
  std::string message;       // the worst mismatch: input, flat index, analytic vs numeric
};

// `inputs` must be F64 leaves; those with requires_grad() are checked. `f` maps the inputs to any
// float64 tensor. Throws InvalidArgument on F32 inputs or invalid options.
GradCheckResult CheckGradients(const std::function<Tensor(const std::vector<Tensor>&)>& f,
                               const std::vector<Tensor>& inputs, const GradCheckOptions& options = {});

}  // namespace stereo::nn
