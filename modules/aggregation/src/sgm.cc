// SGM entry point: validates, builds the integer problem (sgm_internal.h), picks the narrowest
// exact path-cost width (8-bit AVX2, 16-bit AVX2, scalar 16/32-bit) and runs two sweeps
// (top-left -> bottom-right with the "forward" half of the directions, then the mirrored sweep
// with the other half) concurrently on two workers. Both add their direction sums into the
// output; integer addition makes the result independent of which sweep comes first.
#include "stereo/aggregation/sgm.h"

#include <algorithm>
#include <cmath>
#include <cstdint>

#include "sgm_internal.h"
#include "stereo/base/error.h"
#include "stereo/core/simd.h"

namespace stereo::aggregation {

bool SgmOptions::IsValid(std::string* error) const {
  if (!Schema().Check(*this, error)) return false;
  if (!(p2 >= p1)) {
    *error = "p2 must be >= p1 (" + std::to_string(p1) + "), got " + std::to_string(p2);
    return false;
  }
  return true;
}

namespace sgm_internal {

void BuildProblem(const SgmOptions& options, int width, int height, int nd, float unit,
                  const Image& left, Problem* p) {
  ThrowIfInvalid(options, "sgm");
  p->width = width;
  p->height = height;
  p->nd = nd;
  p->ndp = (nd + 15) / 16 * 16;
  p->stride = p->ndp + 2 * kPad;
  p->dirs = ForwardDirections(options.num_paths);
  p->scale = options.float_scale;
  const double p1 = std::nearbyint(static_cast<double>(options.p1) * unit);
  const double p2 = std::nearbyint(static_cast<double>(options.p2) * unit);
  if (p2 > kMaxPenalty) {
    throw InvalidArgument("sgm: p2 = " + std::to_string(options.p2) + " gives " +
                          std::to_string(p2) + " integer cost units; at most " +
                          std::to_string(kMaxPenalty) + " are supported (lower p2 or float_scale)");
  }
  p->p1 = static_cast<uint32_t>(p1);
  p->p2 = static_cast<uint32_t>(p2);
  p->adaptive = options.adaptive_p2;
  if (!p->adaptive) return;
  if (left.empty() || left.width() != width || left.height() != height) {
    throw InvalidArgument("sgm: adaptive_p2 needs the left image of the volume's size " +
                          std::to_string(width) + "x" + std::to_string(height));
  }
  for (int g = 0; g < 256; ++g) p->p2_table[g] = std::max(p->p1, p->p2 / static_cast<uint32_t>(g + 1));
  cv::Mat gray = left.Gray();
  p->gray.resize(static_cast<size_t>(width) * height);
  for (int y = 0; y < height; ++y) {
    const float* row = gray.ptr<float>(y);
    for (int x = 0; x < width; ++x) {
      p->gray[static_cast<size_t>(y) * width + x] =
          static_cast<uint8_t>(std::clamp(std::nearbyint(row[x]), 0.0f, 255.0f));
    }
  }
}

const char* AggregateSgmWith(const Context& context, const CostVolume& in, const Image& left,
                             const SgmOptions& options, SweepChoice choice, CostVolume* out) {
  ThrowIfInvalid(options, "sgm");
  if (in.empty()) throw InvalidArgument("sgm: the input cost volume is empty");
  if (in.polarity() != Polarity::kCost) {
    throw InvalidArgument("sgm: needs a cost volume (lower is better), got a similarity volume; "
                          "SGM's penalties are only meaningful for costs");
  }
  if (out == &in) throw InvalidArgument("sgm: the output volume must not be the input volume");
  Problem p;
  const float unit = in.type() == CostType::kF32 ? options.float_scale : 1.0f;
  BuildProblem(options, in.width(), in.height(), in.num_disparities(), unit, left, &p);
  p.in = &in;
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
  ProgressCounter progress(context, 2 * static_cast<int64_t>(p.height));  // rows of both sweeps
  p.progress = &progress;
  // The AVX2 sweeps only where STEREO_SIMD and the CPU allow them (simd.h).
  if (static_cast<int>(ActiveSimd()) < static_cast<int>(SimdLevel::kAvx2)) choice = SweepChoice::kScalar;
  const char* ran = "scalar";
  if (choice == SweepChoice::kAuto && RunFusedSweeps8(p, out)) {
    ran = "path8";
  } else if (path16 && choice != SweepChoice::kScalar && RunFusedSweeps16(p, out)) {
    ran = "path16";
  } else {
    RunScalarSweeps(p, path16, out);
  }
  progress.Finish();
  return ran;
}

}  // namespace sgm_internal

void AggregateSgm(const Context& context, const CostVolume& in, const Image& left,
                  const SgmOptions& options, CostVolume* out) {
  sgm_internal::AggregateSgmWith(context, in, left, options, sgm_internal::SweepChoice::kAuto, out);
}

void SgmStage::Run(const Context& context, StereoFrame* frame) const {
  // A new volume (its buffer recycled from earlier frames, see cost_volume.h); the input's
  // buffer goes back for the next frame's cost stage. (Keeping the input as this stage's scratch
  // would pin a third buffer, since input and output differ in type and size.)
  CostVolume out;
  AggregateSgm(context, frame->cost, frame->left, options_, &out);
  frame->cost = std::move(out);
}

}  // namespace stereo::aggregation
