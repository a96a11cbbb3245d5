// cbca's public entry points (cbca.h): options, checks, the buffers a stage keeps, and the choice
// between the two forms of the aggregation: the short-arm fixed-point planes (cbca_planes.h,
// l1 <= kPlanesMaxArm) and the long-arm double prefix sums (cbca_long_arms.h).
#include "stereo/aggregation/cbca.h"

#include <algorithm>
#include <cfloat>
#include <cstdint>
#include <memory>
#include <string>

#include "cbca_long_arms.h"
#include "cbca_planes.h"
#include "stereo/base/error.h"
#include "stereo/base/parallel.h"
#include "volume_access.h"

namespace stereo::aggregation {

bool CbcaOptions::IsValid(std::string* error) const {
  return Schema().Check(*this, error) && arms().IsValid(error);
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

constexpr int kRowGrain = 4;  // rows per ParallelFor chunk of the float copy

void CheckSizes(const CostVolume& volume, const Image& left, const Image& right,
                const CbcaOptions& options) {
  ThrowIfInvalid(options, "cbca");
  if (volume.empty()) throw InvalidArgument("cbca: the input cost volume is empty");
  const int w = volume.width(), h = volume.height();
  if (left.width() != w || left.height() != h ||
      (options.use_right && (right.width() != w || right.height() != h))) {
    throw InvalidArgument("cbca: the images must have the volume's size " + std::to_string(w) +
                          "x" + std::to_string(h));
  }
}

}  // namespace

// Everything CbcaInPlace allocates, kept by a stage between frames: the cross arms and either
// form's buffers (fresh pages cost a zeroing fault on first touch, ~16 us per 4 KiB page on the
// shared build machine).
struct CbcaBuffers {
  CrossArms left_arms, right_arms;
  cbca_internal::LongArmBuffers long_arms;  // the long-arm form's count volume and arms
  cbca_planes::PlaneBuffers planes;         // the short-arm form's planes and arm words
};

namespace {

void CbcaInPlace(const Context& context, const Image& left, const Image& right,
                 const CbcaOptions& options, CostVolume* volume, CbcaBuffers* buffers) {
  CheckSizes(*volume, left, right, options);
  if (volume->type() != CostType::kF32) {
    throw InvalidArgument(std::string("cbca: in-place aggregation needs a float32 volume, got ") +
                          CostTypeName(volume->type()));
  }
  CrossArms& la = buffers->left_arms;
  CrossArms& ra = buffers->right_arms;
  ComputeCrossArms(left, options.arms(), &la);
  if (options.use_right) ComputeCrossArms(right, options.arms(), &ra);
  const CrossArms* right_arms = options.use_right ? &ra : nullptr;
  if (options.l1 <= cbca_planes::kPlanesMaxArm) {
    cbca_planes::AggregateShortArms(context, la, right_arms, options, volume, &buffers->planes);
  } else {
    cbca_internal::AggregateLongArms(context, la, right_arms, options, volume, &buffers->long_arms);
  }
}

}  // namespace

void AggregateCbcaInPlace(const Context& context, const Image& left, const Image& right,
                          const CbcaOptions& options, CostVolume* volume) {
  CbcaBuffers buffers;
  CbcaInPlace(context, left, right, options, volume, &buffers);
}

void AggregateCbca(const Context& context, const CostVolume& in, const Image& left,
                   const Image& right, const CbcaOptions& options, CostVolume* out) {
  if (out == &in) throw InvalidArgument("cbca: the output volume must not be the input volume");
  CheckSizes(in, left, right, options);
  const int w = in.width(), h = in.height(), nd = in.num_disparities();
  CheckMemoryBudget(context, in.num_elements() * sizeof(float),
                    "cbca output " + std::to_string(w) + "x" + std::to_string(h) + "x" +
                        std::to_string(nd) + " float32");
  out->Reset(w, h, in.min_disparity(), nd, CostType::kF32, in.polarity());
  float* dst = out->data<float>();
  internal::DispatchType(in, [&](auto tag) {
    using T = decltype(tag);
    const T* src = in.data<T>();
    const T worst = static_cast<T>(in.WorstValue());
    const size_t n = in.num_elements();
    // Non-computable cells become FLT_MAX, which the passes weigh 0 like every non-finite value.
    ParallelFor(0, h, kRowGrain, [&](int y0, int y1) {
      const size_t b = static_cast<size_t>(y0) * w * nd, e = std::min(n, static_cast<size_t>(y1) * w * nd);
      for (size_t i = b; i < e; ++i) {
        dst[i] = internal::Computable(src[i], worst) ? static_cast<float>(src[i]) : FLT_MAX;
      }
    });
  });
  CbcaBuffers buffers;
  CbcaInPlace(context, left, right, options, out, &buffers);
}

CbcaStage::CbcaStage(const CbcaOptions& options) : options_(options) {}
CbcaStage::~CbcaStage() = default;

void CbcaStage::Run(const Context& context, StereoFrame* frame) const {
  std::lock_guard<std::mutex> lock(mutex_);
  if (!buffers_) buffers_ = std::make_unique<CbcaBuffers>();
  if (frame->cost.type() == CostType::kF32) {
    CbcaInPlace(context, frame->left, frame->right, options_, &frame->cost, buffers_.get());
    return;
  }
  AggregateCbca(context, frame->cost, frame->left, frame->right, options_, &scratch_);
  std::swap(frame->cost, scratch_);
}

}  // namespace stereo::aggregation
