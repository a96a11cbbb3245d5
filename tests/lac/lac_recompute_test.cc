// Gradient checkpointing in LaC-GwcNet's training step (LacGwcNet::set_recompute): the loss, every
// parameter gradient and the BatchNorm running statistics are bit-identical with and without it,
// for every refinement, and the step's peak of live buffers falls.
#include <gtest/gtest.h>

#include <cstring>
#include <string>

#include "stereo/base/buffer_allocator.h"
#include "stereo/nn/models/lac_gwcnet.h"
#include "stereo/nn/models/lac_loss.h"

namespace stereo::nn::models {
namespace {

struct Step {
  float loss = 0;
  std::vector<std::pair<std::string, Tensor>> grads, buffers;
  int64_t peak_live_bytes = 0;
};

Step TrainingStep(RefineMode refine, bool recompute, int64_t w, int64_t h) {
  LacGwcNetOptions options;
  options.max_disparity = 48;
  options.refine = refine;
  Rng rng(7);
  LacGwcNet net(options, &rng);
  net.Train();
  net.set_keep_volumes(false);
  net.set_recompute(recompute);
  Rng data(11);
  const Tensor left = Tensor::Randn({1, 3, h, w}, &data), right = Tensor::Randn({1, 3, h, w}, &data);
  const Tensor gt = Tensor::Rand({1, h, w}, 1.0, 40.0, &data);
  ResetBufferPeaks();
  const int64_t base = GetBufferUsage().live_bytes;
  Step step;
  {
    LacLoss loss = ComputeLacLoss(net.Run(left, right), gt, net.options());
    step.loss = loss.total.data<float>()[0];
    loss.total.Backward();
  }
  step.peak_live_bytes = GetBufferUsage().peak_live_bytes - base;
  for (const auto& [name, p] : net.NamedParameters()) step.grads.emplace_back(name, p.grad());
  for (const auto& [name, b] : net.NamedBuffers()) step.buffers.emplace_back(name, b);
  return step;
}

void ExpectSameBits(const std::vector<std::pair<std::string, Tensor>>& a,
                    const std::vector<std::pair<std::string, Tensor>>& b, const char* what) {
  ASSERT_EQ(a.size(), b.size());
  for (size_t i = 0; i < a.size(); ++i) {
    ASSERT_EQ(a[i].first, b[i].first);
    ASSERT_EQ(a[i].second.defined(), b[i].second.defined()) << what << " " << a[i].first;
    if (!a[i].second.defined()) continue;
    ASSERT_EQ(std::memcmp(a[i].second.raw(), b[i].second.raw(), a[i].second.nbytes()), 0)
        << what << " " << a[i].first << " differs with recompute";
  }
}

TEST(LacRecompute, TrainingStepIsBitIdenticalForEveryRefinement) {
  for (RefineMode refine : {RefineMode::kCsr, RefineMode::kDsr, RefineMode::kNone}) {
    const Step plain = TrainingStep(refine, false, 64, 32), recomputed = TrainingStep(refine, true, 64, 32);
    EXPECT_EQ(std::memcmp(&plain.loss, &recomputed.loss, sizeof(float)), 0) << plain.loss << " vs " << recomputed.loss;
    ExpectSameBits(plain.grads, recomputed.grads, "gradient of");
    ExpectSameBits(plain.buffers, recomputed.buffers, "BN buffer");
    int with_grad = 0;
    for (const auto& [name, g] : recomputed.grads) with_grad += g.defined();
    EXPECT_GT(with_grad, 100);  // the replays reached the parameters
  }
}

TEST(LacRecompute, PeakOfLiveBuffersFalls) {
  const Step plain = TrainingStep(RefineMode::kCsr, false, 192, 96);
  const Step recomputed = TrainingStep(RefineMode::kCsr, true, 192, 96);
  const double ratio = static_cast<double>(recomputed.peak_live_bytes) / static_cast<double>(plain.peak_live_bytes);
  RecordProperty("peak_ratio", std::to_string(ratio));
  EXPECT_LT(ratio, 0.7) << "peak " << recomputed.peak_live_bytes << " B with recompute vs " << plain.peak_live_bytes;
}

}  // namespace
}  // namespace stereo::nn::models
