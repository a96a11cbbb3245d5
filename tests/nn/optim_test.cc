#include <cmath>
#include <cstdio>

#include <gtest/gtest.h>

#include "stereo/base/error.h"
#include "stereo/base/parallel.h"
#include "stereo/nn/autograd.h"
#include "stereo/nn/layers.h"
#include "stereo/nn/ops.h"
#include "stereo/nn/optim.h"

namespace stereo::nn {
namespace {

// One parameter w with loss sum(w * c) so that grad = c exactly.
struct Toy {
  Tensor w = Tensor::FromVector(std::vector<double>{1.0, -2.0}, {2}).set_requires_grad(true);
  Tensor c = Tensor::FromVector(std::vector<double>{0.5, -3.0}, {2});
  void Backward() { Sum(Mul(w, c)).Backward(); }
};

TEST(Optim, AdamMatchesHandComputedSteps) {
  Toy toy;
  AdamOptions o;
  o.lr = 0.1;
  o.weight_decay = 0.01;
  Adam adam({{{toy.w}}}, o);
  double w = 1.0, m = 0.0, v = 0.0;
  for (int t = 1; t <= 3; ++t) {
    adam.ZeroGrad();
    toy.Backward();
    adam.Step();
    const double g = 0.5 + 0.01 * w;
    m = 0.9 * m + 0.1 * g;
    v = 0.999 * v + 0.001 * g * g;
    w -= 0.1 / (1 - std::pow(0.9, t)) * m / (std::sqrt(v) / std::sqrt(1 - std::pow(0.999, t)) + 1e-8);
    EXPECT_NEAR(toy.w.Get(0), w, 1e-12) << "step " << t;
  }
}

TEST(Optim, SgdMomentumAndGradScaleAndLrScale) {
  Toy a, b;
  SgdOptions o;
  o.lr = 0.5;
  o.momentum = 0.9;
  ParamGroup scaled{{b.w}, 2.0, 0.01};  // lr x2, gradients x0.01 (LaC's offset convs)
  Sgd sgd({{{a.w}}, scaled}, o);
  for (int t = 0; t < 2; ++t) {
    sgd.ZeroGrad();
    a.Backward();
    b.Backward();
    sgd.Step();
  }
  // buffer: g, then 0.9 g + g; w = w0 - lr (g + 1.9 g)
  EXPECT_NEAR(a.w.Get(1), -2.0 - 0.5 * 2.9 * -3.0, 1e-12);
  EXPECT_NEAR(b.w.Get(1), -2.0 - 1.0 * 2.9 * -0.03, 1e-12);
  EXPECT_THROW(Sgd({{{Tensor::Ones({1})}}}, o), InvalidArgument);  // not trainable
  SgdOptions bad;
  bad.lr = -1;
  EXPECT_THROW(Sgd({{{a.w}}}, bad), InvalidArgument);
}

TEST(Optim, LrSchedules) {
  StepLr step(1.0, 3, 0.5);
  EXPECT_DOUBLE_EQ(step.LrAt(2), 1.0);
  EXPECT_DOUBLE_EQ(step.LrAt(3), 0.5);
  EXPECT_DOUBLE_EQ(step.LrAt(7), 0.25);
  MultiStepLr multi(0.001, {10, 12, 14}, 0.5);
  EXPECT_DOUBLE_EQ(multi.LrAt(9), 0.001);
  EXPECT_DOUBLE_EQ(multi.LrAt(12), 0.00025);
  EXPECT_DOUBLE_EQ(multi.LrAt(20), 0.000125);
  EXPECT_THROW(MultiStepLr(0.1, {5, 3}, 0.5), InvalidArgument);
}

// A tiny conv net: predict a 3x3 box blur of the input (a learnable linear map).
class TinyNet : public Module {
 public:
  explicit TinyNet(Rng* rng) {
    Conv2dOptions c1;
    c1.in_channels = 1;
    c1.out_channels = 4;
    c1.padding = {1, 1};
    conv1_ = RegisterModule("conv1", std::make_shared<layers::Conv2d>(c1, rng));
    BatchNormOptions b;
    b.num_features = 4;
    bn_ = RegisterModule("bn", std::make_shared<layers::BatchNorm2d>(b));
    Conv2dOptions c2;
    c2.in_channels = 4;
    c2.out_channels = 1;
    c2.padding = {1, 1};
    conv2_ = RegisterModule("conv2", std::make_shared<layers::Conv2d>(c2, rng));
  }
  Tensor Forward(const Tensor& x) override { return conv2_->Forward(LeakyRelu(bn_->Forward(conv1_->Forward(x)), 0.1)); }

 private:
  std::shared_ptr<layers::Conv2d> conv1_, conv2_;
  std::shared_ptr<layers::BatchNorm2d> bn_;
};

struct Batch {
  Tensor x, y, mask;
};

Batch MakeBatch(Rng* rng) {
  Batch b;
  b.x = Tensor::Randn({4, 1, 9, 11}, rng);
  b.y = Tensor::Zeros({4, 1, 9, 11});
  for (int n = 0; n < 4; ++n)
    for (int i = 0; i < 9; ++i)
      for (int j = 0; j < 11; ++j) {
        double s = 0.0;
        for (int di = -1; di <= 1; ++di)
          for (int dj = -1; dj <= 1; ++dj) {
            const int ii = i + di, jj = j + dj;
            if (ii >= 0 && ii < 9 && jj >= 0 && jj < 11) s += b.x.Get((n * 9 + ii) * 11 + jj);
          }
        b.y.data<float>()[(n * 9 + i) * 11 + j] = static_cast<float>(s / 9.0);
      }
  b.mask = Tensor::Ones({4, 1, 9, 11});
  return b;
}

double TrainSteps(TinyNet* net, Adam* adam, Rng* rng, int steps) {
  double loss = 0.0;
  for (int s = 0; s < steps; ++s) {
    const Batch b = MakeBatch(rng);
    adam->ZeroGrad();
    Tensor l = MaskedSmoothL1(net->Forward(b.x), b.y, b.mask);
    l.Backward();
    adam->Step();
    loss = l.item();
  }
  return loss;
}

TEST(Training, SmallConvNetLearnsABoxBlur) {
  SetNumThreads(1);
  Rng rng(42);
  TinyNet net(&rng);
  AdamOptions o;
  o.lr = 0.01;
  Adam adam({{net.Parameters()}}, o);
  Rng data(7);
  const Batch probe = MakeBatch(&data);
  auto eval_loss = [&]() {
    net.Eval();
    NoGradGuard g;
    const double l = MaskedSmoothL1(net.Forward(probe.x), probe.y, probe.mask).item();
    net.Train();
    return l;
  };
  const double before = eval_loss();
  TrainSteps(&net, &adam, &data, 300);
  const double after = eval_loss();
  RecordProperty("loss_before", std::to_string(before));
  RecordProperty("loss_after", std::to_string(after));
  EXPECT_LT(after, before / 10.0) << "before " << before << " after " << after;
}

TEST(Training, CheckpointResumeIsBitIdentical) {
  SetNumThreads(1);
  auto make = [](uint64_t seed, std::unique_ptr<TinyNet>* net, std::unique_ptr<Adam>* adam) {
    Rng rng(seed);
    *net = std::make_unique<TinyNet>(&rng);
    *adam = std::make_unique<Adam>(std::vector<ParamGroup>{{(*net)->Parameters()}}, AdamOptions{});
  };
  std::unique_ptr<TinyNet> a, b;
  std::unique_ptr<Adam> oa, ob;
  make(1, &a, &oa);
  Rng data_a(3);
  TrainSteps(a.get(), oa.get(), &data_a, 3);
  const std::string path = ::testing::TempDir() + "/nn_ckpt.safetensors";
  SaveCheckpoint(path, *a, *oa, {{"epoch", "3"}});
  Rng data_b = data_a;  // same data stream from here on
  TrainSteps(a.get(), oa.get(), &data_a, 2);

  make(99, &b, &ob);  // different init, overwritten by the checkpoint
  const Metadata meta = LoadCheckpoint(path, b.get(), ob.get());
  EXPECT_EQ(meta.at("epoch"), "3");
  EXPECT_EQ(ob->step_count(), 3);
  TrainSteps(b.get(), ob.get(), &data_b, 2);
  const auto sa = a->StateDict(), sb = b->StateDict();
  ASSERT_EQ(sa.size(), sb.size());
  for (size_t i = 0; i < sa.size(); ++i) EXPECT_EQ(sa[i].second.ToDoubleVector(), sb[i].second.ToDoubleVector()) << sa[i].first;
  std::remove(path.c_str());
}

}  // namespace
}  // namespace stereo::nn
